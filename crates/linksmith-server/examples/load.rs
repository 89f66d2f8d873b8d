//! Load test of `linksmith serve` (a benchmark, not a test: it prints figures).
//!
//! Starts the real binary (`--workers 2 --queue 16` by default) on a free loopback port,
//! fires 50 job submissions at once, then 200 status fetches at once while the jobs run,
//! waits for every accepted job, fetches the 200 results (full JSON) at once, and prints
//! latency percentiles, the counts (finished, refused with 429, lost: must be 0) and the
//! server's peak resident memory (VmHWM).
//!
//! ```sh
//! cargo build --release --bin linksmith
//! cargo run --release -p linksmith-server --example load -- --bin target/release/linksmith
//! ```
//!
//! Options: `--atlas DIR` (default: a 3000-mechanism atlas generated for the run),
//! `--preset NAME` (default `reference`), `--jobs N` (50), `--fetches N` (200),
//! `--workers N` (2), `--queue N` (16).

#[path = "../tests/common/mod.rs"]
mod common;

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

struct Options {
    bin: PathBuf,
    atlas: Option<PathBuf>,
    preset: String,
    jobs: usize,
    fetches: usize,
    workers: usize,
    queue: usize,
}

fn options() -> Options {
    let mut options = Options {
        bin: PathBuf::from("target/release/linksmith"),
        atlas: None,
        preset: "reference".into(),
        jobs: 50,
        fetches: 200,
        workers: 2,
        queue: 16,
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    for pair in args.chunks(2) {
        let value = pair.get(1).cloned().unwrap_or_default();
        let count = || value.parse::<usize>().expect("a whole number");
        match pair[0].as_str() {
            "--bin" => options.bin = value.clone().into(),
            "--atlas" => options.atlas = Some(value.clone().into()),
            "--preset" => options.preset = value.clone(),
            "--jobs" => options.jobs = count(),
            "--fetches" => options.fetches = count(),
            "--workers" => options.workers = count(),
            "--queue" => options.queue = count(),
            other => panic!("unknown option {other}"),
        }
    }
    options
}

/// Runs `f(k)` for `k` in `0..n` on `n` threads released together; results and seconds.
fn at_once<T: Send + 'static>(
    n: usize,
    f: impl Fn(usize) -> T + Send + Sync + 'static,
) -> Vec<(T, f64)> {
    let barrier = Arc::new(Barrier::new(n));
    let f = Arc::new(f);
    let threads: Vec<_> = (0..n)
        .map(|k| {
            let (barrier, f) = (barrier.clone(), f.clone());
            std::thread::spawn(move || {
                barrier.wait();
                let started = Instant::now();
                let value = f(k);
                (value, started.elapsed().as_secs_f64())
            })
        })
        .collect();
    threads.into_iter().map(|t| t.join().unwrap()).collect()
}

fn percentiles(label: &str, mut seconds: Vec<f64>) {
    seconds.sort_by(f64::total_cmp);
    let at = |q: f64| {
        seconds[((seconds.len() as f64 * q).ceil() as usize).clamp(1, seconds.len()) - 1] * 1000.0
    };
    println!(
        "{label:<28} n={:<4} p50 {:>8.1} ms   p90 {:>8.1} ms   p99 {:>8.1} ms   max {:>8.1} ms",
        seconds.len(),
        at(0.5),
        at(0.9),
        at(0.99),
        at(1.0)
    );
}

fn peak_rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn main() {
    let options = options();
    let scratch = tempfile::tempdir().unwrap();
    let atlas = match &options.atlas {
        Some(dir) => dir.clone(),
        None => {
            let dir = scratch.path().join("atlas");
            let status = Command::new(&options.bin)
                .args([
                    "atlas", "generate", "--count", "3000", "--joints", "5..10", "--out",
                ])
                .arg(&dir)
                .stderr(Stdio::null())
                .status()
                .expect("the linksmith binary runs");
            assert!(status.success(), "atlas generation failed");
            dir
        }
    };
    let mut child = Command::new(&options.bin)
        .args(["serve", "--addr", "127.0.0.1:0", "--atlas"])
        .arg(&atlas)
        .args(["--workers", &options.workers.to_string()])
        .args(["--queue", &options.queue.to_string()])
        .stderr(Stdio::piped())
        .spawn()
        .expect("linksmith serve starts");
    let pid = child.id();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let addr: SocketAddr = loop {
        let mut line = String::new();
        assert!(
            stderr.read_line(&mut line).unwrap() > 0,
            "the server ended before listening"
        );
        if let Some(rest) = line.trim().strip_prefix("listening on http://") {
            break rest.split('/').next().unwrap().parse().unwrap();
        }
    };
    // Keep draining the server's stderr so it never blocks on a full pipe.
    std::thread::spawn(move || for _ in stderr.lines() {});
    println!(
        "server pid {pid} on {addr}: --workers {} --queue {}, atlas {}, preset {}",
        options.workers,
        options.queue,
        atlas.display(),
        options.preset
    );

    let heart = common::request(addr, "GET", "/api/examples", None).json()[0]["points"].clone();
    let body = json!({"points": heart, "preset": options.preset, "solutions": 2}).to_string();
    let started = Instant::now();
    let submissions = at_once(options.jobs, move |_| {
        let response = common::request(addr, "POST", "/api/jobs", Some(body.as_bytes()));
        let id =
            (response.status == 201).then(|| response.json()["id"].as_str().unwrap().to_string());
        (
            response.status,
            id,
            response.header("retry-after").map(str::to_string),
        )
    });
    let accepted: Vec<String> = submissions
        .iter()
        .filter_map(|((_, id, _), _)| id.clone())
        .collect();
    let refused = submissions
        .iter()
        .filter(|((s, _, _), _)| *s == 429)
        .count();
    let retry_after_present = submissions
        .iter()
        .filter(|((s, _, r), _)| *s == 429 && r.is_some())
        .count();
    let other = submissions.len() - accepted.len() - refused;
    percentiles(
        "submit (POST /api/jobs)",
        submissions.iter().map(|(_, t)| *t).collect(),
    );

    let ids = Arc::new(accepted.clone());
    let fetches = at_once(options.fetches, {
        let ids = ids.clone();
        move |k| {
            common::request(
                addr,
                "GET",
                &format!("/api/jobs/{}", ids[k % ids.len()]),
                None,
            )
            .status
        }
    });
    let fetch_failures = fetches.iter().filter(|(s, _)| *s != 200).count();
    percentiles(
        "status while running",
        fetches.iter().map(|(_, t)| *t).collect(),
    );

    // Every accepted job must end (done, or failed with a message); none may vanish.
    let mut finished = 0;
    let mut failed = Vec::new();
    let mut lost = 0;
    for id in &accepted {
        let deadline = Instant::now() + Duration::from_secs(1800);
        loop {
            let response = common::request(addr, "GET", &format!("/api/jobs/{id}"), None);
            if response.status != 200 {
                lost += 1;
                break;
            }
            let status: Value = response.json();
            match status["status"].as_str() {
                Some("done") => {
                    finished += 1;
                    break;
                }
                Some("failed") | Some("cancelled") => {
                    failed.push(format!("{id}: {}", status["error"]));
                    break;
                }
                _ if Instant::now() > deadline => {
                    lost += 1;
                    break;
                }
                _ => std::thread::sleep(Duration::from_millis(500)),
            }
        }
    }
    let all_done_s = started.elapsed().as_secs_f64();
    let results = at_once(options.fetches, {
        let ids = ids.clone();
        move |k| {
            let response = common::request(
                addr,
                "GET",
                &format!("/api/jobs/{}", ids[k % ids.len()]),
                None,
            );
            (response.status, response.body.len())
        }
    });
    let result_failures = results.iter().filter(|((s, _), _)| *s != 200).count();
    let result_bytes = results.iter().map(|((_, b), _)| *b).max().unwrap_or(0);
    percentiles(
        "result (done, full JSON)",
        results.iter().map(|(_, t)| *t).collect(),
    );
    let peak = peak_rss_kib(pid);

    // Ctrl-C, as a user would stop it: it must exit cleanly.
    let _ = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status();
    let stopped = Instant::now();
    let exit = child.wait().unwrap();

    println!(
        "submitted {}: accepted {}, refused with 429 {refused} (Retry-After on {retry_after_present}), other {other}",
        options.jobs,
        accepted.len()
    );
    println!(
        "accepted jobs: finished {finished}, failed or cancelled {}, lost {lost}",
        failed.len()
    );
    for failure in &failed {
        println!("  {failure}");
    }
    println!(
        "fetch errors: status {fetch_failures}, result {result_failures}; largest result {result_bytes} bytes"
    );
    println!(
        "all accepted jobs done after {all_done_s:.1} s ({:.1} s per job)",
        all_done_s / accepted.len().max(1) as f64
    );
    match peak {
        Some(kib) => println!("server peak RSS (VmHWM) {:.1} MiB", kib as f64 / 1024.0),
        None => println!("server peak RSS unavailable (no /proc)"),
    }
    println!(
        "server stopped on SIGINT in {:.2} s: {exit}",
        stopped.elapsed().as_secs_f64()
    );
    if lost > 0 || other > 0 {
        std::process::exit(1);
    }
}
