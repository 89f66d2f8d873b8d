//! The `compare`, `curve info` and `bench metrics` subcommands, run as the built binary on
//! the hand-made fixtures in `tests/data/curves/`.

mod common;

use common::linksmith;

use std::path::PathBuf;

use serde_json::Value;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/curves")
        .join(name)
}

fn path(name: &str) -> String {
    fixture(name).display().to_string()
}

fn compare_json(a: &str, b: &str, extra: &[&str]) -> Value {
    let (a, b) = (path(a), path(b));
    let mut args = vec!["compare", a.as_str(), b.as_str(), "--json"];
    args.extend_from_slice(extra);
    let out = linksmith(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        stdout.lines().count(),
        1,
        "exactly one JSON object: {stdout}"
    );
    serde_json::from_str(&stdout).unwrap()
}

/// Runs a command expected to fail; returns its stderr.
fn failure(args: &[&str]) -> String {
    let out = linksmith(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "expected failure for {args:?}");
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    stderr
}

#[test]
fn compare_json_has_the_documented_keys() {
    let v = compare_json("square.csv", "triangle.tsv", &[]);
    for key in ["cd", "od", "od_raw", "shift", "reversed", "transform"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    let t = &v["transform"];
    assert_eq!(t["translation"].as_array().unwrap().len(), 2);
    assert!(t["scale"].as_f64().unwrap() > 0.0);
    assert!(t["angle"].is_f64() && t["mirrored"].is_boolean());
    assert!(v["reversed"].is_boolean() && v["shift"].is_u64());
    let (od, od_raw) = (v["od"].as_f64().unwrap(), v["od_raw"].as_f64().unwrap());
    assert!(od > 1e-3, "a square is not a triangle: {v}");
    assert!((od - 2.0 * std::f64::consts::PI * od_raw).abs() < 1e-12);
}

#[test]
fn identical_curves_give_zero() {
    let v = compare_json("square.csv", "square.csv", &[]);
    assert!(v["cd"].as_f64().unwrap() < 1e-12, "{v}");
    assert!(v["od"].as_f64().unwrap() < 1e-12, "{v}");
    assert!((v["transform"]["scale"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert!(v["transform"]["angle"].as_f64().unwrap().abs() < 1e-9);
    // The same square from another start point, reversed, in another format.
    let v = compare_json("square.csv", "square_reversed.json", &["--points", "400"]);
    assert!(v["od"].as_f64().unwrap() < 1e-12, "{v}");
    assert!(v["cd"].as_f64().unwrap() < 1e-12, "{v}");
    assert_eq!(v["reversed"], Value::Bool(true));
    // And as given, 8 points each.
    let v = compare_json("square.csv", "square_reversed.json", &["--no-resample"]);
    assert!(v["od"].as_f64().unwrap() < 1e-12, "{v}");
}

#[test]
fn normalised_comparison_ignores_scale_and_position() {
    let dir = tempfile::tempdir().unwrap();
    let moved = dir.path().join("moved.csv");
    let text: String = std::fs::read_to_string(fixture("square.csv"))
        .unwrap()
        .lines()
        .filter_map(|l| {
            let mut it = l.split(',');
            let x: f64 = it.next()?.parse().ok()?;
            let y: f64 = it.next()?.parse().ok()?;
            Some(format!("{},{}\n", 3.0 * x + 7.0, 3.0 * y - 2.0))
        })
        .collect();
    std::fs::write(&moved, text).unwrap();
    let (a, b) = (path("square.csv"), moved.display().to_string());
    let out = linksmith(&["compare", &a, &b, "--normalize", "--json"]);
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["od"].as_f64().unwrap() < 1e-12, "{v}");
    // Without normalising, the registration finds the scale and translation.
    let out = linksmith(&["compare", &a, &b, "--json"]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        (v["transform"]["scale"].as_f64().unwrap() - 3.0).abs() < 1e-9,
        "{v}"
    );
    assert!((v["transform"]["translation"][0].as_f64().unwrap() - 7.0).abs() < 1e-9);
}

#[test]
fn compare_text_output_names_the_metrics() {
    let (a, b) = (path("letter_c.csv"), path("letter_c.csv"));
    let out = linksmith(&["compare", &a, &b]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("CD =") && text.contains("OD =") && text.contains("open"),
        "{text}"
    );
}

#[test]
fn no_resample_with_unequal_counts_is_a_clear_error() {
    let (a, b) = (path("square.csv"), path("triangle.tsv"));
    let stderr = failure(&["compare", &a, &b, "--no-resample"]);
    assert!(
        stderr.contains("equal point counts") && stderr.contains("has 8"),
        "{stderr}"
    );
}

#[test]
fn bad_inputs_fail_naming_the_problem() {
    let good = path("square.csv");
    let stderr = failure(&["compare", &path("corrupted.csv"), &good]);
    assert!(
        stderr.contains("corrupted.csv:3:5") && stderr.contains("\"abc\""),
        "{stderr}"
    );
    let stderr = failure(&["compare", &good, &path("empty.csv")]);
    assert!(
        stderr.contains("empty.csv") && stderr.contains("no points"),
        "{stderr}"
    );
    let stderr = failure(&["compare", &path("one_point.csv"), &good]);
    assert!(
        stderr.contains("one_point.csv") && stderr.contains("at least 3 distinct points"),
        "{stderr}"
    );
    let stderr = failure(&["curve", "info", &path("unsupported.svg")]);
    assert!(
        stderr.contains("unsupported SVG path command 'R'") && stderr.contains("character 14"),
        "{stderr}"
    );
    let stderr = failure(&["curve", "info", &path("missing.csv")]);
    assert!(stderr.contains("missing.csv"), "{stderr}");
}

#[test]
fn curve_info_reports_and_draws() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("square.svg");
    let svg_arg = svg.display().to_string();
    let out = linksmith(&[
        "curve",
        "info",
        &path("square.csv"),
        "--json",
        "--svg",
        &svg_arg,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["points"], 8);
    assert_eq!(v["closed"], true);
    assert!(
        (v["arc_length"].as_f64().unwrap() - 4.0).abs() < 1e-12,
        "{v}"
    );
    assert!(
        (v["rms_radius"].as_f64().unwrap() - (0.375f64).sqrt()).abs() < 1e-12,
        "{v}"
    );
    assert_eq!(v["bounding_box"]["max"], serde_json::json!([1.0, 1.0]));
    let drawing = std::fs::read_to_string(&svg).unwrap();
    assert!(
        drawing.starts_with("<svg") && drawing.contains("<polygon"),
        "{drawing}"
    );
    // An open curve and an SVG input, as text.
    let out = linksmith(&["curve", "info", &path("letter_c.csv")]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("closed        no"), "{text}");
    let out = linksmith(&["curve", "info", &path("drop.svg"), "--json"]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["closed"], true, "{v}");
}

#[test]
fn bench_metrics_quick_prints_records() {
    let out = linksmith(&["bench", "metrics", "--quick", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let records: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 6, "{text}");
    for r in &records {
        assert_eq!(r["bench"], "metrics");
        assert_eq!(r["unit"], "1/s");
        assert_eq!(r["points"], 2000);
        assert!(r["value"].as_f64().unwrap() > 0.0);
    }
    assert!(
        records
            .iter()
            .any(|r| r["metric"] == "ordered_distance_per_s" && r["method"] == "fft")
    );
    for pair in ["far", "near"] {
        assert!(
            records
                .iter()
                .any(|r| r["metric"] == "polyline_chamfer_with_gradient_per_s"
                    && r["pair"] == pair
                    && r["stride"] == 5),
            "{text}"
        );
    }
}

/// An SVG drawing sized in mm: the element picked by id, its group transform applied,
/// coordinates and units in mm.
#[test]
fn curve_info_reads_an_svg_element_by_id_in_the_documents_units() {
    let file = path("drawing-mm.svg");
    let out = linksmith(&["curve", "info", &file, "--path-id", "target", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["units"], "mm");
    assert_eq!(info["closed"], true);
    // The ellipse: centre (100, 50) user units, radii 40 x 20, at 0.5 mm per user unit: x
    // 30..70 mm; y points up, so y -35..-15 mm.
    let (min, max) = (&info["bounding_box"]["min"], &info["bounding_box"]["max"]);
    for (value, expected) in [
        (min[0].as_f64().unwrap(), 30.0),
        (max[0].as_f64().unwrap(), 70.0),
        (min[1].as_f64().unwrap(), -35.0),
        (max[1].as_f64().unwrap(), -15.0),
    ] {
        assert!((value - expected).abs() < 0.05, "{info}");
    }
    let missing = linksmith(&["curve", "info", &file, "--path-id", "nope"]);
    assert_eq!(missing.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(
        stderr.contains("no SVG element with id \"nope\""),
        "{stderr}"
    );
    assert!(
        stderr.contains("guide") && stderr.contains("target"),
        "{stderr}"
    );
}
