//! The HTTP API end to end on loopback, with a tiny atlas: a job from submission through its
//! event stream to its files; refusals naming the field; the queue's 429; cancellation by
//! request, by time limit and by abandoned watchers; unknown ids; expiry; shutdown.

mod common;

use std::time::{Duration, Instant};

use common::{EventStream, TestServer, config, heart};
use linksmith_server::Config;
use serde_json::{Value, json};

fn submit(server: &TestServer, body: &Value) -> String {
    let response = server.post("/api/jobs", body);
    assert_eq!(response.status, 201, "{}", response.text());
    let id = response.json()["id"].as_str().unwrap().to_string();
    assert_eq!(
        response.header("location"),
        Some(format!("/api/jobs/{id}").as_str())
    );
    id
}

fn is(status: &'static str) -> impl Fn(&Value) -> bool {
    move |s| s["status"] == status
}

#[test]
fn a_job_streams_its_progress_and_serves_its_files() {
    let server = TestServer::start(config());
    let page = server.get("/");
    assert_eq!(page.status, 200);
    let page = page.text();
    assert!(page.contains("id=\"canvas\""));
    // Tests and scripts find elements by id: each must be unique.
    let mut ids: Vec<&str> = page
        .split("id=\"")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    let count = ids.len();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), count, "duplicate ids in the page");
    let presets = server.get("/api/presets").json();
    assert_eq!(presets["default"], "tiny");
    assert_eq!(presets["presets"][1]["name"], "slow");

    let id = submit(
        &server,
        &json!({"points": heart(&server), "name": "heart", "solutions": 2, "front": true}),
    );
    let events = EventStream::open(server.addr, &format!("/api/jobs/{id}/events"));
    assert_eq!(events.status, 200);
    let events = events.collect();
    let kinds: Vec<&str> = events.iter().map(|e| e["type"].as_str().unwrap()).collect();
    assert_eq!(kinds[0], "status");
    assert_eq!(events.last().unwrap()["status"], "done", "{events:?}");
    let times: Vec<f64> = events.iter().map(|e| e["t"].as_f64().unwrap()).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    let stages: Vec<&str> = events
        .iter()
        .filter(|e| e["type"] == "stage")
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    for stage in ["retrieval", "stage 1", "stage 2", "check"] {
        assert!(stages.contains(&stage), "{stages:?}");
    }
    let candidates = events.iter().find(|e| e["type"] == "candidates").unwrap();
    assert!(!candidates["candidates"].as_array().unwrap().is_empty());
    assert_eq!(candidates["target"].as_array().unwrap().len(), 200);
    assert!(
        events
            .iter()
            .any(|e| e["type"] == "value" && e["name"] == "best objective")
    );
    assert!(events.iter().any(|e| e["type"] == "verified"));
    // The anytime results: verified solutions with their traced paths, while refining.
    let best = events
        .iter()
        .find(|e| e["type"] == "best")
        .expect("a best event");
    assert!(best["solution"]["cd"].as_f64().unwrap() > 0.0);
    assert!(best["traced"].as_array().unwrap().len() > 10);

    // A late watcher gets the same events from the start; a reconnecting one only the rest.
    let replay = EventStream::open(server.addr, &format!("/api/jobs/{id}/events")).collect();
    assert_eq!(replay, events);
    let rest = EventStream::open_after(
        server.addr,
        &format!("/api/jobs/{id}/events"),
        Some(events.len() - 3),
    )
    .collect();
    assert_eq!(rest, events[events.len() - 2..]);

    let status = server.get(&format!("/api/jobs/{id}")).json();
    assert_eq!(status["status"], "done");
    let result = &status["result"];
    assert_eq!(result["schema"], 1);
    assert_eq!(result["target"], "heart");
    let solutions = result["solutions"].as_array().unwrap();
    assert!(!solutions.is_empty() && solutions.len() <= 2);
    assert!(solutions[0]["cd"].as_f64().unwrap() > 0.0);
    assert!(result["front"].is_array());
    assert_eq!(
        result["options"]["stage2_iterations"], 20,
        "the tiny preset"
    );
    // Refinement stops at 80 % of the job time limit (300 s by default).
    assert_eq!(result["options"]["time_limit_s"], 240.0);
    let files: Vec<&str> = status["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for name in [
        "result.json",
        "report.html",
        "solution-1.json",
        "solution-1.gif",
    ] {
        assert!(files.contains(&name), "{files:?}");
    }

    let file = |name: &str| {
        let response = server.get(&format!("/api/jobs/{id}/files/{name}"));
        assert_eq!(response.status, 200, "{name}: {}", response.text());
        response
    };
    let mechanism = file("solution-1.json");
    assert_eq!(mechanism.header("content-type"), Some("application/json"));
    let mechanism = mechanism.json();
    assert_eq!(
        mechanism["positions"],
        solutions[0]["mechanism"]["positions"]
    );
    let svg = file("solution-1.svg");
    assert_eq!(svg.header("content-type"), Some("image/svg+xml"));
    let svg = svg.text();
    assert!(
        svg.starts_with("<svg") || svg.starts_with("<?xml"),
        "{}",
        &svg[..80]
    );
    assert!(svg.contains("<animate"));
    assert_eq!(&file("solution-1.gif").body[..6], b"GIF89a");
    assert_eq!(&file("solution-1-build.zip").body[..4], b"PK\x03\x04");
    assert!(file("solution-1-build/layers.txt").text().contains("layer"));
    assert!(file("report.html").text().contains("<html"));
    assert_eq!(file("result.json").json(), *result);
    let front = result["front"].as_array().unwrap();
    if let Some(entry) = front.first() {
        let joints = entry["joints"].as_u64().unwrap();
        let name = format!("front-{joints}-joints.json");
        assert_eq!(
            file(&name).json()["positions"],
            entry["mechanism"]["positions"]
        );
    }
    for missing in [
        "solution-9.json",
        "solution-1.png",
        "solution-1-build/nothing.txt",
        "../etc/passwd",
    ] {
        let response = server.get(&format!("/api/jobs/{id}/files/{missing}"));
        assert_eq!(response.status, 404, "{missing}");
        assert!(response.json()["error"].is_string());
    }

    // DELETE of a finished job forgets it.
    let deleted = server.delete(&format!("/api/jobs/{id}"));
    assert_eq!(deleted.status, 200);
    assert_eq!(deleted.json()["deleted"], true);
    assert_eq!(server.get(&format!("/api/jobs/{id}")).status, 404);
}

#[test]
fn bad_input_is_refused_naming_the_field() {
    let server = TestServer::start(config());
    let points = heart(&server);
    for (body, field) in [
        (json!({"points": [[0, 0], [1, 1]]}), "points"),
        (json!({"points": [[0, 0], [1, "a"], [2, 2]]}), "points"),
        (json!({"points": [[0, 0], [1, 1e200], [2, 2]]}), "points"),
        (json!({"closed": true}), "points"),
        (json!({"points": points, "max_joints": 3}), "max_joints"),
        (
            json!({"points": points, "min_transmission": 95}),
            "min_transmission",
        ),
        (json!({"points": points, "max_extent": 0.5}), "max_extent"),
        (
            json!({"points": points, "preset": "thorough-ish"}),
            "preset",
        ),
        (json!({"points": points, "solutions": 0}), "solutions"),
        (json!({"points": points, "front": "yes"}), "front"),
        (json!({"points": points, "speed": 11}), "speed"),
    ] {
        let response = server.post("/api/jobs", &body);
        assert_eq!(response.status, 400, "{body}: {}", response.text());
        let error = response.json();
        assert_eq!(error["field"], field, "{body}: {error}");
        assert!(error["error"].as_str().unwrap().contains(field), "{error}");
    }
    let not_json = common::request(server.addr, "POST", "/api/jobs", Some(b"{points"));
    assert_eq!(not_json.status, 400);
    assert!(not_json.json()["error"].as_str().unwrap().contains("JSON"));
    // Over the body limit: refused before it is read as JSON.
    let huge = vec![b' '; 1 << 21];
    let response = common::request(server.addr, "POST", "/api/jobs", Some(&huge));
    assert_eq!(response.status, 413, "{}", response.text());

    let parsed = server.post(
        "/api/parse",
        &json!({"name": "tri.svg", "text": "<svg xmlns='http://www.w3.org/2000/svg'><path d='M0 0 L10 0 L5 8 Z'/></svg>"}),
    );
    assert_eq!(parsed.status, 200, "{}", parsed.text());
    assert!(parsed.json()["closed"].as_bool().unwrap());
    let broken = server.post(
        "/api/parse",
        &json!({"name": "x.svg", "text": "<svg><path d='M 0 0 L'"}),
    );
    assert_eq!(broken.status, 400);
    assert_eq!(broken.json()["field"], "text");
    assert_eq!(server.get("/api/nothing").status, 404);
}

#[test]
fn a_full_queue_answers_429_and_delete_cancels() {
    let server = TestServer::start(Config {
        workers: 1,
        queue: 1,
        ..config()
    });
    let slow = json!({"points": heart(&server), "preset": "slow"});
    let running = submit(&server, &slow);
    server.wait_for(&running, Duration::from_secs(30), is("running"));
    let queued = submit(&server, &slow);
    let status = server.get(&format!("/api/jobs/{queued}")).json();
    assert_eq!(
        (status["status"].as_str(), status["queue_position"].as_u64()),
        (Some("queued"), Some(0))
    );
    let refused = server.post("/api/jobs", &slow);
    assert_eq!(refused.status, 429, "{}", refused.text());
    let retry_after: u64 = refused.header("retry-after").unwrap().parse().unwrap();
    assert!((1..=600).contains(&retry_after));
    assert!(refused.json()["error"].as_str().unwrap().contains("queue"));

    // A queued job is cancelled at once, a running one at its next check.
    let cancelled = server.delete(&format!("/api/jobs/{queued}"));
    assert_eq!(cancelled.status, 202);
    assert_eq!(cancelled.json()["status"], "cancelled");
    let started = Instant::now();
    assert_eq!(server.delete(&format!("/api/jobs/{running}")).status, 202);
    let status = server.wait_for(&running, Duration::from_secs(20), is("cancelled"));
    assert!(status["error"].as_str().unwrap().contains("by request"));
    eprintln!("a running job stopped {:?} after DELETE", started.elapsed());
    // Its stream ends with the cancellation.
    let events = EventStream::open(server.addr, &format!("/api/jobs/{running}/events")).collect();
    assert_eq!(events.last().unwrap()["status"], "cancelled");
    assert_eq!(
        server
            .get(&format!("/api/jobs/{running}/files/solution-1.json"))
            .status,
        409
    );
    // The queue has room again.
    let next = submit(&server, &json!({"points": heart(&server)}));
    server.wait_for(&next, Duration::from_secs(60), is("done"));
}

#[test]
fn unknown_ids_are_404() {
    let server = TestServer::start(config());
    for (method, path) in [
        ("GET", "/api/jobs/0123456789abcdef"),
        ("DELETE", "/api/jobs/0123456789abcdef"),
        ("GET", "/api/jobs/0123456789abcdef/events"),
        ("GET", "/api/jobs/0123456789abcdef/files/result.json"),
    ] {
        let response = common::request(server.addr, method, path, None);
        assert_eq!(response.status, 404, "{method} {path}");
        assert!(
            response.json()["error"]
                .as_str()
                .unwrap()
                .contains("no job")
        );
    }
}

#[test]
fn a_job_stops_when_its_last_watcher_leaves_or_its_time_runs_out() {
    let server = TestServer::start(Config {
        workers: 2,
        watcher_grace: Duration::from_millis(700),
        ..config()
    });
    let slow = json!({"points": heart(&server), "preset": "slow"});
    let left = submit(&server, &slow);
    let polled = submit(&server, &slow);
    for id in [&left, &polled] {
        // Watch until it runs, then hang up.
        let mut events = EventStream::open(server.addr, &format!("/api/jobs/{id}/events"));
        while let Some(event) = events.next_event() {
            if event["status"] == "running" {
                break;
            }
        }
    }
    // Nobody asks about `left`; `polled` is still being polled (a page without streams).
    let started = Instant::now();
    loop {
        let status = server.get(&format!("/api/jobs/{polled}")).json();
        assert_eq!(status["status"], "running", "{status}");
        assert!(status.get("cancelling").is_none(), "{status}");
        if started.elapsed() > Duration::from_secs(3) {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    // The grace (0.7 s) is long past: `left` is cancelled, or being cancelled where a busy
    // machine takes a moment to reach the worker's next cancellation check (polling it from
    // here on cannot save it).
    let status = server.get(&format!("/api/jobs/{left}")).json();
    if status["status"] == "running" {
        let reason = status["cancelling"].as_str().unwrap_or_default();
        assert!(reason.contains("watcher"), "{status}");
    }
    // Cancel `polled` now, while it is still watched (waiting on `left` below may take
    // longer than its grace).
    assert_eq!(server.delete(&format!("/api/jobs/{polled}")).status, 202);
    let status = server.wait_for(&left, Duration::from_secs(20), |s| s["status"] != "running");
    assert_eq!(status["status"], "cancelled", "{status}");
    assert!(status["error"].as_str().unwrap().contains("watcher"));
    let status = server.wait_for(&polled, Duration::from_secs(20), is("cancelled"));
    assert!(
        status["error"].as_str().unwrap().contains("by request"),
        "{status}"
    );

    let limited = TestServer::start(Config {
        job_time_limit: Duration::from_secs(1),
        ..config()
    });
    let id = submit(&limited, &slow);
    let status = limited.wait_for(&id, Duration::from_secs(20), |s| {
        s["status"] != "queued" && s["status"] != "running"
    });
    // Refinement stops at 80 % of the job's limit, so the job returns the best verified
    // solutions found by then; where a busy machine needs more than the last fifth for the
    // final check, the limit cancels it instead.
    match status["status"].as_str() {
        Some("done") => {
            let result = &status["result"];
            assert_eq!(result["options"]["time_limit_s"], 0.8, "{status}");
            assert!(!result["solutions"].as_array().unwrap().is_empty());
        }
        Some("cancelled") => assert!(
            status["error"].as_str().unwrap().contains("time limit"),
            "{status}"
        ),
        _ => panic!("{status}"),
    }
}

#[test]
fn finished_jobs_are_forgotten_and_shutdown_cancels_running_ones() {
    let server = TestServer::start(Config {
        max_finished: 1,
        ..config()
    });
    let body = json!({"points": heart(&server)});
    let first = submit(&server, &body);
    server.wait_for(&first, Duration::from_secs(60), is("done"));
    let second = submit(&server, &body);
    server.wait_for(&second, Duration::from_secs(60), is("done"));
    std::thread::sleep(Duration::from_millis(400));
    assert_eq!(server.get(&format!("/api/jobs/{first}")).status, 404);
    assert_eq!(server.get(&format!("/api/jobs/{second}")).status, 200);

    // Stopping the server cancels the running job, ends its stream, and returns.
    let slow = submit(
        &server,
        &json!({"points": heart(&server), "preset": "slow"}),
    );
    server.wait_for(&slow, Duration::from_secs(30), is("running"));
    let addr = server.addr;
    let watcher = std::thread::spawn(move || {
        EventStream::open(addr, &format!("/api/jobs/{slow}/events")).collect()
    });
    std::thread::sleep(Duration::from_millis(300));
    let took = server.stop();
    assert!(took < Duration::from_secs(20), "{took:?}");
    let events = watcher.join().unwrap();
    let last = events.last().unwrap();
    assert_eq!(last["status"], "cancelled");
    assert!(last["error"].as_str().unwrap().contains("shutting down"));
}
