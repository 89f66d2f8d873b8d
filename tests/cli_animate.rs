//! `linksmith animate` end to end: SVG, GIF and PNG output, and a bad extension.

mod common;

use common::{example, linksmith};

use std::path::Path;

fn run_ok(args: &[&str]) {
    let output = linksmith(args);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn svg_animates_every_link_over_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fourbar.svg");
    let target = dir.path().join("target.csv");
    std::fs::write(&target, "x,y\n10,40\n20,55\n30,40\n20,35\n").unwrap();
    run_ok(&[
        "animate",
        &example("fourbar.json"),
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "24",
        "--duration",
        "3",
        "--target",
        target.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let xml = inspect_svg(&text);
    assert_eq!(xml.links, 5);
    assert!(xml.animations > 0);
    assert!(
        xml.values_counts.iter().all(|&n| n == 24),
        "{:?}",
        xml.values_counts
    );
    assert!(text.contains(r#"dur="3s""#));
    assert!(text.contains(r#"class="target""#));
}

/// What the SVG holds, counted without an XML parser (the binary's tests have none).
struct Counts {
    links: usize,
    animations: usize,
    values_counts: Vec<usize>,
}

fn inspect_svg(text: &str) -> Counts {
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    let links = text.matches(r#"<line class="link"#).count();
    let mut values_counts = Vec::new();
    for (at, _) in text.match_indices("<animate ") {
        let rest = &text[at..];
        let start = rest.find(r#"values=""#).unwrap() + 8;
        let end = start + rest[start..].find('"').unwrap();
        values_counts.push(rest[start..end].split(';').count());
    }
    Counts {
        links,
        animations: values_counts.len(),
        values_counts,
    }
}

#[test]
fn gif_has_the_requested_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fourbar.gif");
    run_ok(&[
        "animate",
        &example("fourbar.json"),
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "24",
        "--width",
        "160",
    ]);
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]), 160);
    // Frames: image descriptors (0x2C) each preceded by a graphic control extension
    // (0x21 0xF9 0x04 ...): count those extensions.
    let controls = bytes
        .windows(3)
        .filter(|w| w == &[0x21, 0xF9, 0x04])
        .count();
    assert_eq!(controls, 24);
}

#[test]
fn png_is_a_still_of_the_requested_width() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fourbar.png");
    run_ok(&[
        "animate",
        &example("fourbar.json"),
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "24",
        "--width",
        "160",
    ]);
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height, big-endian, at bytes 16..24.
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!(width, 160);
    assert!(height > 50 && height < 300, "{height}");
}

#[test]
fn unknown_extension_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fourbar.bmp");
    let output = linksmith(&[
        "animate",
        &example("fourbar.json"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("unsupported output extension `.bmp`"),
        "{stderr}"
    );
    assert!(stderr.contains(".svg"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn missing_mechanism_fails_with_its_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.svg");
    let output = linksmith(&["animate", "no-such.json", "--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no-such.json"), "{stderr}");
}

#[test]
fn locking_mechanism_rocks_before_the_lock() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("locking.svg");
    let mechanism = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/mechanisms/locking-fourbar.json")
        .display()
        .to_string();
    let output = linksmith(&[
        "animate",
        &mechanism,
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "30",
    ]);
    assert!(output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("locks at crank angle"), "{stderr}");
    let counts = inspect_svg(&std::fs::read_to_string(&out).unwrap());
    assert!(counts.values_counts.iter().all(|&n| n == 30));
}
