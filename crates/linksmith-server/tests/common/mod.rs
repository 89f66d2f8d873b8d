//! Helpers shared by the server's tests, the browser test and the load test: a tiny atlas
//! generated once per binary, small synthesis options, a server on a free loopback port,
//! and a minimal blocking HTTP/1.1 client (with chunked bodies and server-sent events),
//! so that the tests need no HTTP client crate.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use linksmith_app::retrievers::{Mode, Retrievers};
use linksmith_atlas::{Atlas, GenerateOptions, generate};
use linksmith_server::{Config, Preset, Server};
use linksmith_synth::SynthesisOptions;
use serde_json::Value;

/// A 1500-mechanism atlas of five to eight joints, generated once per test binary.
pub fn atlas_dir() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("atlas");
        let options = GenerateOptions {
            count: 1500,
            seed: 5,
            joints: 5..=8,
            chunks_per_shard: 2,
            ..Default::default()
        };
        generate(&path, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
        (dir, path)
    })
    .1
}

/// Options that finish in a second or two on the tiny atlas.
pub fn tiny() -> SynthesisOptions {
    SynthesisOptions {
        retrieve: 40,
        rerank: 12,
        stage1_iterations: 4,
        keep: 4,
        stage2_iterations: 20,
        solutions: 2,
        max_extent: None,
        min_transmission_deg: 0.0,
        ..Default::default()
    }
}

/// Options that keep a worker busy for a minute or more (to be cancelled), while each
/// candidate's refinement stays short so that cancelling is quick.
pub fn slow() -> SynthesisOptions {
    SynthesisOptions {
        retrieve: 1500,
        rerank: 300,
        keep: 300,
        stage2_iterations: 200,
        ..tiny()
    }
}

/// The test presets: "tiny" (the default) and "slow".
pub fn presets() -> Vec<Preset> {
    vec![
        Preset {
            name: "tiny".into(),
            help: "a second or two on the test atlas".into(),
            options: tiny(),
        },
        Preset {
            name: "slow".into(),
            help: "long enough to cancel".into(),
            options: slow(),
        },
    ]
}

/// The test configuration: the test presets, quick ticks and keep-alives.
pub fn config() -> Config {
    Config {
        presets: presets(),
        tick: Duration::from_millis(100),
        keep_alive: Duration::from_millis(300),
        ..Config::default()
    }
}

/// A server on a free loopback port, stopped when dropped.
pub struct TestServer {
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl TestServer {
    pub fn start(config: Config) -> TestServer {
        let atlas = Atlas::open(atlas_dir()).unwrap();
        let server = Server::new(
            atlas,
            Retrievers::new(Mode::Auto, None, None, false),
            config,
        )
        .expect("the test configuration is valid");
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            linksmith_server::run(
                "127.0.0.1:0".parse().unwrap(),
                server,
                move || flag.load(Ordering::SeqCst),
                |addr| tx.send(addr).unwrap(),
            )
            .unwrap()
        });
        let addr = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the server listens");
        TestServer {
            addr,
            stop,
            thread: Some(thread),
        }
    }

    pub fn get(&self, path: &str) -> Response {
        request(self.addr, "GET", path, None)
    }

    pub fn post(&self, path: &str, body: &Value) -> Response {
        request(self.addr, "POST", path, Some(body.to_string().as_bytes()))
    }

    pub fn delete(&self, path: &str) -> Response {
        request(self.addr, "DELETE", path, None)
    }

    /// Polls the job until `done(status)` or `timeout`, returning the last status.
    pub fn wait_for(&self, id: &str, timeout: Duration, done: impl Fn(&Value) -> bool) -> Value {
        let started = Instant::now();
        loop {
            let status = self.get(&format!("/api/jobs/{id}")).json();
            if done(&status) {
                return status;
            }
            assert!(
                started.elapsed() < timeout,
                "job {id} still {} after {timeout:?}: {status}",
                status["status"]
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Stops the server and waits for it (workers included).
    pub fn stop(mut self) -> Duration {
        let started = Instant::now();
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            thread.join().unwrap();
        }
        started.elapsed()
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The points of the bundled heart, as the examples endpoint gives them.
pub fn heart(server: &TestServer) -> Value {
    let examples = server.get("/api/examples").json();
    examples
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == "heart")
        .expect("the heart is bundled")["points"]
        .clone()
}

/// An answer.
#[derive(Debug)]
pub struct Response {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Response {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}), status {}: {}", self.status, self.text()))
    }
}

/// One request on a fresh connection (`Connection: close`); panics on I/O errors.
pub fn request(addr: SocketAddr, method: &str, path: &str, body: Option<&[u8]>) -> Response {
    try_request(addr, method, path, body)
        .unwrap_or_else(|e| panic!("{method} {path} on {addr}: {e}"))
}

/// [`request`], returning I/O errors.
pub fn try_request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
) -> std::io::Result<Response> {
    let mut stream = TcpStream::connect(addr)?;
    stream.set_read_timeout(Some(Duration::from_secs(120)))?;
    write_request(&mut stream, addr, method, path, body, &[])?;
    let mut reader = BufReader::new(stream);
    let (status, headers) = read_head(&mut reader)?;
    let chunked = headers.iter().any(|(k, v)| {
        k.eq_ignore_ascii_case("transfer-encoding") && v.eq_ignore_ascii_case("chunked")
    });
    let length = headers
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case("content-length"))
        .and_then(|(_, v)| v.parse::<usize>().ok());
    let mut body = Vec::new();
    if chunked {
        while let Some(chunk) = read_chunk(&mut reader)? {
            body.extend(chunk);
        }
    } else if let Some(length) = length {
        body.resize(length, 0);
        reader.read_exact(&mut body)?;
    } else {
        reader.read_to_end(&mut body)?;
    }
    Ok(Response {
        status,
        headers,
        body,
    })
}

fn write_request(
    stream: &mut TcpStream,
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
    extra: &[(&str, &str)],
) -> std::io::Result<()> {
    let body = body.unwrap_or_default();
    let mut head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    if !body.is_empty() {
        head.push_str("Content-Type: application/json\r\n");
    }
    for (k, v) in extra {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    stream.write_all(head.as_bytes())?;
    stream.write_all(body)?;
    stream.flush()
}

fn read_head(reader: &mut impl BufRead) -> std::io::Result<(u16, Vec<(String, String)>)> {
    let bad = |what: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, what.to_string());
    let mut line = String::new();
    reader.read_line(&mut line)?;
    let status = line
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| bad(&format!("bad status line {line:?}")))?;
    let mut headers = Vec::new();
    loop {
        line.clear();
        if reader.read_line(&mut line)? == 0 {
            return Err(bad("the connection closed inside the headers"));
        }
        let line = line.trim_end();
        if line.is_empty() {
            return Ok((status, headers));
        }
        if let Some((k, v)) = line.split_once(':') {
            headers.push((k.trim().to_string(), v.trim().to_string()));
        }
    }
}

/// One chunk of a chunked body; `None` after the last.
fn read_chunk(reader: &mut impl BufRead) -> std::io::Result<Option<Vec<u8>>> {
    let mut line = String::new();
    if reader.read_line(&mut line)? == 0 {
        return Ok(None);
    }
    let size = usize::from_str_radix(line.trim().split(';').next().unwrap_or(""), 16)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "bad chunk size"))?;
    if size == 0 {
        return Ok(None);
    }
    let mut chunk = vec![0; size + 2];
    reader.read_exact(&mut chunk)?;
    chunk.truncate(size);
    Ok(Some(chunk))
}

/// A server-sent event stream, read event by event.
pub struct EventStream {
    reader: BufReader<TcpStream>,
    pending: String,
    pub status: u16,
}

impl EventStream {
    pub fn open(addr: SocketAddr, path: &str) -> EventStream {
        Self::open_after(addr, path, None)
    }

    /// Opens the stream as a reconnecting EventSource does, after event `last` if given.
    pub fn open_after(addr: SocketAddr, path: &str, last: Option<usize>) -> EventStream {
        let mut stream = TcpStream::connect(addr).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(120)))
            .unwrap();
        let last = last.map(|n| n.to_string());
        let extra: Vec<(&str, &str)> = last
            .as_deref()
            .map(|id| vec![("Last-Event-ID", id)])
            .unwrap_or_default();
        write_request(&mut stream, addr, "GET", path, None, &extra).unwrap();
        let mut reader = BufReader::new(stream);
        let (status, _) = read_head(&mut reader).unwrap();
        EventStream {
            reader,
            pending: String::new(),
            status,
        }
    }

    /// The next event's data as JSON (keep-alive comments skipped); `None` at the end.
    pub fn next_event(&mut self) -> Option<Value> {
        loop {
            if let Some(end) = self.pending.find("\n\n") {
                let block: String = self.pending.drain(..end + 2).collect();
                let data: Vec<&str> = block
                    .lines()
                    .filter_map(|l| l.strip_prefix("data:"))
                    .map(|d| d.strip_prefix(' ').unwrap_or(d))
                    .collect();
                if data.is_empty() {
                    continue;
                }
                return Some(serde_json::from_str(&data.join("\n")).unwrap());
            }
            match read_chunk(&mut self.reader) {
                Ok(Some(chunk)) => self.pending.push_str(&String::from_utf8_lossy(&chunk)),
                Ok(None) => return None,
                Err(e) => panic!("reading the event stream: {e}"),
            }
        }
    }

    /// Every event to the end of the stream.
    pub fn collect(mut self) -> Vec<Value> {
        let mut events = Vec::new();
        while let Some(event) = self.next_event() {
            events.push(event);
        }
        events
    }
}
