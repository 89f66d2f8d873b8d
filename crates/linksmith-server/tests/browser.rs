//! The page in a real browser: headless Chromium driven over WebDriver (`chromedriver`,
//! spoken to with the tests' own small HTTP client). One test draws a curve with pointer
//! events, starts synthesis and checks that an animated solution and working download links
//! appear; another uploads an SVG file.
//!
//! Without Chromium and chromedriver (Debian: `apt-get install chromium chromium-driver`)
//! the tests say so loudly and pass, except under CI (`CI` set), where they fail.
//! `LINKSMITH_SCREENSHOTS=DIR` also saves `web-before/during/after.png` there; the ignored
//! test `screenshots_of_a_real_run` takes them from a running `linksmith serve`
//! (`LINKSMITH_URL`, default `http://127.0.0.1:8080`), as in `docs/img/`.

mod common;

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{TestServer, config, request};
use serde_json::{Value, json};

/// W3C WebDriver's key for element references.
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

/// One browser at a time: two Chromiums and two syntheses would crowd two cores.
static BROWSER: Mutex<()> = Mutex::new(());

fn find(env: &str, candidates: &[&str]) -> Option<PathBuf> {
    if let Some(path) = std::env::var_os(env) {
        return Some(PathBuf::from(path));
    }
    candidates
        .iter()
        .map(PathBuf::from)
        .find(|p| p.is_file())
        .or_else(|| {
            let name = Path::new(candidates[0]).file_name()?;
            std::env::split_paths(&std::env::var_os("PATH")?)
                .map(|dir| dir.join(name))
                .find(|p| p.is_file())
        })
}

/// Chromium and chromedriver, or `None` after saying why (a failure under CI).
fn browser() -> Option<(PathBuf, PathBuf)> {
    let chromium = find(
        "CHROME",
        &[
            "/usr/bin/chromium",
            "/usr/bin/chromium-browser",
            "/usr/bin/google-chrome",
        ],
    );
    let driver = find(
        "CHROMEDRIVER",
        &["/usr/bin/chromedriver", "/usr/lib/chromium/chromedriver"],
    );
    match (chromium, driver) {
        (Some(chromium), Some(driver)) => Some((chromium, driver)),
        _ => {
            let message = "BROWSER TEST NOT RUN: no chromium and chromedriver found \
                 (apt-get install -y chromium chromium-driver, or set CHROME and CHROMEDRIVER)";
            if std::env::var_os("CI").is_some() {
                panic!("{message}; CI is set, so this is a failure");
            }
            eprintln!("\n!!!!!!!!\n!!! {message}\n!!!!!!!!\n");
            None
        }
    }
}

/// A chromedriver process and one session in headless Chromium; both end when dropped.
struct Browser {
    driver: Child,
    addr: SocketAddr,
    session: String,
    _profile: tempfile::TempDir,
}

impl Browser {
    fn start(chromium: &Path, driver: &Path) -> Browser {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new(driver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
        let started = Instant::now();
        while common::try_request(addr, "GET", "/status", None)
            .map(|r| r.json()["value"]["ready"] != true)
            .unwrap_or(true)
        {
            assert!(
                started.elapsed() < Duration::from_secs(20),
                "chromedriver is not ready"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = tempfile::tempdir().unwrap();
        let capabilities = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium,
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                         "--window-size=1280,1100", format!("--user-data-dir={}", profile.path().display())],
            },
        }}});
        let mut browser = Browser {
            driver: child,
            addr,
            session: String::new(),
            _profile: profile,
        };
        let created = browser.call("POST", "/session", Some(capabilities));
        browser.session = created["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {created}"))
            .to_string();
        browser
    }

    /// One WebDriver command; its `value`.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let body = body.map(|b| b.to_string());
        let response = request(self.addr, method, path, body.as_deref().map(str::as_bytes));
        let value = response.json()["value"].clone();
        assert_eq!(response.status, 200, "{method} {path}: {value}");
        value
    }

    fn session(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        self.call(method, &format!("/session/{}{path}", self.session), body)
    }

    fn goto(&self, url: &str) {
        self.session("POST", "/url", Some(json!({ "url": url })));
    }

    fn element(&self, css: &str) -> String {
        let found = self.session(
            "POST",
            "/element",
            Some(json!({"using": "css selector", "value": css})),
        );
        found[ELEMENT].as_str().unwrap().to_string()
    }

    fn run(&self, script: &str) -> Value {
        self.session(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    fn run_async(&self, script: &str) -> Value {
        self.session(
            "POST",
            "/execute/async",
            Some(json!({"script": script, "args": []})),
        )
    }

    fn click(&self, css: &str) {
        let element = self.element(css);
        self.session(
            "POST",
            &format!("/element/{element}/click"),
            Some(json!({})),
        );
    }

    /// Polls `script` until it returns something truthy.
    fn wait(&self, what: &str, timeout: Duration, script: &str) -> Value {
        let started = Instant::now();
        loop {
            let value = self.run(script);
            if !matches!(value, Value::Null | Value::Bool(false))
                && value != json!(0)
                && value != json!("")
            {
                return value;
            }
            if started.elapsed() > timeout {
                let status = self.run("return document.getElementById('status').textContent + ' / ' + document.getElementById('error').textContent");
                panic!("timed out waiting for {what} (page: {status})");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Draws a closed loop on the canvas with the mouse, as pointer events.
    fn draw_loop(&self) {
        let canvas = self.element("#canvas");
        let origin = json!({ ELEMENT: canvas });
        let mut actions = Vec::new();
        let point = |k: usize| {
            // A lopsided loop (not a circle: atlas curves that are circles were left out).
            let t = std::f64::consts::TAU * k as f64 / 60.0;
            let r = 110.0 + 35.0 * (2.0 * t).cos();
            (
                (r * t.cos()).round() as i64,
                (-0.75 * r * t.sin()).round() as i64,
            )
        };
        let (x, y) = point(0);
        actions
            .push(json!({"type": "pointerMove", "duration": 0, "origin": origin, "x": x, "y": y}));
        actions.push(json!({"type": "pointerDown", "button": 0}));
        for k in 1..=60 {
            let (x, y) = point(k);
            actions.push(
                json!({"type": "pointerMove", "duration": 10, "origin": origin, "x": x, "y": y}),
            );
        }
        actions.push(json!({"type": "pointerUp", "button": 0}));
        self.session(
            "POST",
            "/actions",
            Some(json!({"actions": [{"type": "pointer", "id": "mouse",
                "parameters": {"pointerType": "mouse"}, "actions": actions}]})),
        );
    }

    /// Makes the window as tall as the page, so a screenshot shows all of it.
    fn fit_window(&self) {
        let height = self.run("return document.documentElement.scrollHeight");
        let height = height.as_f64().unwrap_or(1000.0).clamp(600.0, 4000.0) + 120.0;
        self.session(
            "POST",
            "/window/rect",
            Some(json!({"width": 1280, "height": height as i64})),
        );
    }

    fn screenshot(&self, path: &Path) {
        let encoded = self.session("GET", "/screenshot", None);
        let bytes = base64(encoded.as_str().unwrap());
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::write(path, bytes).unwrap();
        eprintln!("wrote {}", path.display());
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = common::try_request(
                self.addr,
                "DELETE",
                &format!("/session/{}", self.session),
                None,
            );
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

fn base64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let clean: Vec<u8> = text.bytes().filter(|c| *c != b'=' && *c != b'\n').collect();
    let mut out = Vec::with_capacity(clean.len() * 3 / 4);
    for group in clean.chunks(4) {
        let n = group
            .iter()
            .enumerate()
            .fold(0u32, |n, (k, c)| n | u32::from(value(*c)) << (18 - 6 * k));
        out.extend(&n.to_be_bytes()[1..group.len()]);
    }
    out
}

fn screenshot_dir() -> Option<PathBuf> {
    std::env::var_os("LINKSMITH_SCREENSHOTS").map(PathBuf::from)
}

/// Waits for the job to end, then checks the first solution's animation and downloads.
fn check_result(browser: &Browser, server: SocketAddr) {
    let status = browser.wait(
        "the job to end",
        Duration::from_secs(120),
        "const s = document.getElementById('status').dataset.status; \
         return ['done', 'failed', 'cancelled'].includes(s) ? s : null",
    );
    assert_eq!(
        status,
        "done",
        "{}",
        browser.run("return document.getElementById('error').textContent")
    );
    // The animated SVG shows (loaded, with a size), with its figures beside it.
    let width = browser.wait(
        "the animated solution",
        Duration::from_secs(60),
        "const i = document.getElementById('solution-1-animation'); \
         return i && i.complete && i.naturalWidth",
    );
    assert!(width.as_f64().unwrap() > 100.0);
    let src =
        browser.run("return document.getElementById('solution-1-animation').getAttribute('src')");
    assert!(src.as_str().unwrap().ends_with("/files/solution-1.svg"));
    let svg = request(server, "GET", src.as_str().unwrap(), None);
    assert!(svg.text().contains("<animate"));
    // Shown: the card is in the solutions list and takes room on the page.
    let card = browser.run(
        "const c = document.querySelector('#solutions > #solution-1'); \
         return c && c.getBoundingClientRect().height",
    );
    assert!(
        card.as_f64().unwrap_or(0.0) > 200.0,
        "solution card height {card}"
    );
    let table = browser.run("return document.querySelector('#solution-1 table').textContent");
    assert!(table.as_str().unwrap().contains("Chamfer"));
    // Downloads work from the page (fetched by the browser) and are what they say.
    for (id, check) in [
        ("download-1-json", "JSON"),
        ("download-1-gif", "GIF"),
        ("download-1-build", "ZIP"),
        ("report-link", "HTML"),
    ] {
        let script = format!(
            "const done = arguments[arguments.length - 1]; \
             const a = document.getElementById('{id}'); \
             fetch(a.href).then(r => r.arrayBuffer().then(b => done([r.status, a.getAttribute('href'), \
               Array.from(new Uint8Array(b.slice(0, 4)))]))).catch(e => done(String(e)))"
        );
        let fetched = browser.run_async(&script);
        assert_eq!(fetched[0], 200, "{id}: {fetched}");
        let head: Vec<u8> = fetched[2]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_u64().unwrap() as u8)
            .collect();
        match check {
            "JSON" => {
                let body = request(server, "GET", fetched[1].as_str().unwrap(), None);
                assert!(body.json()["positions"].is_array());
            }
            "GIF" => assert_eq!(&head, b"GIF8"),
            "ZIP" => assert_eq!(&head, b"PK\x03\x04"),
            _ => assert_eq!(&head[..1], b"<"),
        }
    }
}

#[test]
fn drawing_a_curve_gives_an_animated_linkage_and_downloads() {
    let Some((chromium, driver)) = browser() else {
        return;
    };
    let _one = BROWSER.lock().unwrap_or_else(|e| e.into_inner());
    let server = TestServer::start(config());
    let browser = Browser::start(&chromium, &driver);
    browser.goto(&format!("http://{}/", server.addr));
    browser.wait(
        "the presets",
        Duration::from_secs(20),
        "return document.getElementById('preset').options.length",
    );
    assert_eq!(
        browser.run("return document.getElementById('start').disabled"),
        true
    );
    browser.draw_loop();
    let count = browser.run("return parseInt(document.getElementById('point-count').textContent)");
    assert!(count.as_u64().unwrap() >= 30, "{count} points drawn");
    assert_eq!(
        browser.run("return document.getElementById('closed').checked"),
        true,
        "a loop is detected as closed"
    );
    // Undo removes the stroke; draw it again.
    browser.click("#undo");
    assert_eq!(
        browser.run("return document.getElementById('point-count').textContent"),
        "0 points"
    );
    browser.draw_loop();
    let shots = screenshot_dir();
    if let Some(dir) = &shots {
        browser.screenshot(&dir.join("web-before.png"));
    }
    browser.click("#start");
    // The live view: candidates with the target over each, the objective plot.
    browser.wait(
        "the retrieved candidates",
        Duration::from_secs(60),
        "return document.querySelectorAll('#candidates figure polyline').length",
    );
    if let Some(dir) = &shots {
        browser.screenshot(&dir.join("web-during.png"));
    }
    check_result(&browser, server.addr);
    assert!(
        browser
            .run("return document.querySelectorAll('#objective .objective-line').length")
            .as_u64()
            .unwrap()
            >= 1
    );
    if let Some(dir) = &shots {
        browser.fit_window();
        browser.screenshot(&dir.join("web-after.png"));
    }
    // At phone width the page is one column and nothing scrolls sideways.
    browser.session(
        "POST",
        "/window/rect",
        Some(json!({"width": 400, "height": 900})),
    );
    let layout = browser.run(
        "return [window.innerWidth, document.documentElement.scrollWidth, \
                 document.getElementById('canvas').getBoundingClientRect().width, \
                 document.getElementById('live-panel').getBoundingClientRect().top \
                   > document.getElementById('start').getBoundingClientRect().top]",
    );
    let width = layout[0].as_f64().unwrap();
    assert!(width <= 500.0, "the window did not narrow: {layout}");
    assert!(
        layout[1].as_f64().unwrap() <= width + 1.0,
        "sideways scrolling: {layout}"
    );
    assert!(layout[2].as_f64().unwrap() <= width, "{layout}");
    assert_eq!(
        layout[3], true,
        "the live view goes below the form: {layout}"
    );
    if let Some(dir) = &shots {
        browser.screenshot(&dir.join("web-phone.png"));
    }
    // The job the page made is the server's.
    let id = browser.run("return location.hash.split('=')[1]");
    let status = server
        .get(&format!("/api/jobs/{}", id.as_str().unwrap()))
        .json();
    assert_eq!(status["status"], "done");
    assert_eq!(status["name"], "drawing");
}

#[test]
fn an_uploaded_svg_is_designed_for() {
    let Some((chromium, driver)) = browser() else {
        return;
    };
    let _one = BROWSER.lock().unwrap_or_else(|e| e.into_inner());
    let server = TestServer::start(config());
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bean.svg");
    std::fs::write(
        &file,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="80mm" height="60mm" viewBox="0 0 80 60">
             <path id="outline" d="M 10 30 C 10 5, 45 5, 50 20 C 55 30, 70 20, 70 35 C 70 55, 10 55, 10 30 Z"/>
           </svg>"#,
    )
    .unwrap();
    let browser = Browser::start(&chromium, &driver);
    browser.goto(&format!("http://{}/", server.addr));
    browser.wait(
        "the presets",
        Duration::from_secs(20),
        "return document.getElementById('preset').options.length",
    );
    let input = browser.element("#upload");
    browser.session(
        "POST",
        &format!("/element/{input}/value"),
        Some(json!({"text": file.display().to_string()})),
    );
    let count = browser.wait(
        "the uploaded curve",
        Duration::from_secs(20),
        "return parseInt(document.getElementById('point-count').textContent)",
    );
    assert!(count.as_u64().unwrap() >= 50, "{count}");
    assert_eq!(
        browser.run("return document.getElementById('closed').checked"),
        true
    );
    browser.click("#start");
    check_result(&browser, server.addr);
    // The document's millimetres reach the mechanism.
    let id = browser.run("return location.hash.split('=')[1]");
    let status = server
        .get(&format!("/api/jobs/{}", id.as_str().unwrap()))
        .json();
    assert_eq!(status["name"], "bean");
    assert_eq!(status["result"]["solutions"][0]["mechanism"]["units"], "mm");
}

/// Regenerates `docs/img/web-*.png` from a real server:
/// `linksmith serve` in one terminal, then
/// `LINKSMITH_SCREENSHOTS=docs/img cargo test -p linksmith-server --test browser -- --ignored`.
#[test]
#[ignore = "needs a running `linksmith serve`"]
fn screenshots_of_a_real_run() {
    let Some((chromium, driver)) = browser() else {
        return;
    };
    let url = std::env::var("LINKSMITH_URL").unwrap_or_else(|_| "http://127.0.0.1:8080".into());
    let dir = screenshot_dir().unwrap_or_else(|| PathBuf::from("."));
    let browser = Browser::start(&chromium, &driver);
    browser.goto(&format!("{url}/"));
    browser.wait(
        "the examples",
        Duration::from_secs(20),
        "return document.getElementById('examples').options.length > 1",
    );
    browser.run(
        "const s = document.getElementById('examples'); s.value = 'heart'; \
         s.dispatchEvent(new Event('change')); document.getElementById('front').checked = true;",
    );
    browser.screenshot(&dir.join("web-before.png"));
    browser.click("#start");
    browser.wait(
        "stage 2 with the objective falling",
        Duration::from_secs(300),
        "return document.getElementById('stage').textContent.startsWith('stage 2') && \
                document.querySelectorAll('#objective polyline').length >= 2",
    );
    std::thread::sleep(Duration::from_secs(3));
    browser.screenshot(&dir.join("web-during.png"));
    browser.wait(
        "the solutions",
        Duration::from_secs(600),
        "const i = document.getElementById('solution-1-animation'); \
         return i && i.complete && i.naturalWidth",
    );
    std::thread::sleep(Duration::from_secs(2));
    browser.fit_window();
    std::thread::sleep(Duration::from_millis(500));
    browser.screenshot(&dir.join("web-after.png"));
}
