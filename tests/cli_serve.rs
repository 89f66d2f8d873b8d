//! `linksmith serve` as the built binary: it listens where asked (port 0: any free port,
//! announced on stderr), answers the API with the atlas it was given, stops cleanly on
//! Ctrl-C, and refuses bad flags and missing atlases.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::linksmith;

fn get(addr: &str, path: &str) -> (u16, String) {
    let mut stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut answer = String::new();
    stream.read_to_string(&mut answer).unwrap();
    let status = answer
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap();
    let body = answer
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (status, body)
}

#[test]
fn serve_answers_and_stops_on_ctrl_c() {
    let dir = tempfile::tempdir().unwrap();
    let atlas = dir.path().join("atlas");
    let generated = linksmith(&[
        "atlas",
        "generate",
        "--count",
        "300",
        "--joints",
        "5..7",
        "--out",
        atlas.to_str().unwrap(),
    ]);
    assert!(generated.status.success());
    let mut child = Command::new(env!("CARGO_BIN_EXE_linksmith"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--workers",
            "2",
            "--atlas",
        ])
        .arg(&atlas)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on http://")
        .and_then(|rest| rest.split('/').next())
        .unwrap_or_else(|| panic!("no address announced: {line:?}"))
        .to_string();
    let (status, body) = get(&addr, "/api/server");
    assert_eq!(status, 200);
    let server: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(server["workers"], 2);
    assert_eq!(server["queue"], 8);
    assert_eq!(server["atlas_size"], 300);
    let (status, page) = get(&addr, "/");
    assert_eq!(status, 200);
    assert!(page.contains("<canvas"));

    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let exit = child.wait().unwrap();
    assert!(exit.success(), "{exit}");
}

#[test]
fn serve_refuses_bad_flags_and_missing_atlases() {
    let bad = linksmith(&["serve", "--workers", "0"]);
    assert_eq!(bad.status.code(), Some(2));
    let missing = linksmith(&["serve", "--atlas", "/nonexistent/atlas"]);
    assert_eq!(missing.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/atlas"));
}
