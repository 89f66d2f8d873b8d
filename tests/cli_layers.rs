//! `linksmith layers` and `linksmith build` end to end: output contracts and errors.

mod common;

use common::{example, linksmith};

use std::path::Path;

fn data(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/make")
        .join(name)
        .display()
        .to_string()
}

#[test]
fn layers_json_has_the_documented_fields() {
    let output = linksmith(&["layers", &example("jansen.json"), "--json"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let value: serde_json::Value =
        serde_json::from_slice(&output.stdout).expect("one JSON document");
    let layers = value["layers"].as_u64().unwrap();
    assert!(layers >= 2);
    assert_eq!(value["verified"], true);
    assert!(value["optimal"].is_boolean());
    assert!(value["seconds"].as_f64().unwrap() >= 0.0);
    let links = value["links"].as_array().unwrap();
    assert_eq!(links.len(), 11);
    for link in links {
        assert_eq!(link["joints"].as_array().unwrap().len(), 2);
        assert!(link["layer"].as_u64().unwrap() < layers);
    }
    for pin in value["pins"].as_array().unwrap() {
        let span = pin["span"].as_array().unwrap();
        assert!(span[0].as_u64().unwrap() <= span[1].as_u64().unwrap());
    }
}

#[test]
fn layers_of_a_four_bar_as_a_table() {
    let output = linksmith(&["layers", &data("fourbar.json")]);
    assert!(output.status.success());
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(text.contains("2 layers (optimal"), "{text}");
    assert!(text.contains("replay check: valid"), "{text}");
}

#[test]
fn an_unmanufacturable_mechanism_fails_with_the_conflict() {
    // As bars: as plates, the three pins are corners of one triangle and it stacks.
    let output = linksmith(&[
        "layers",
        &data("unmanufacturable.json"),
        "--json",
        "--no-plates",
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(output.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("unmanufacturable.json"), "{stderr}");
    assert!(
        stderr.contains("not manufacturable with conventional pins"),
        "{stderr}"
    );
    assert!(stderr.contains("pin of joint"), "{stderr}");
}

#[test]
fn bad_input_is_reported() {
    let output = linksmith(&["layers", "/nonexistent/mech.json"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("/nonexistent/mech.json"));
    let malformed =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mechanisms/malformed.json");
    let output = linksmith(&["layers", &malformed.display().to_string()]);
    assert_eq!(output.status.code(), Some(1));
    let output = linksmith(&["layers", &data("fourbar.json"), "--time-limit=0"]);
    assert_eq!(output.status.code(), Some(2));
    let output = linksmith(&["layers", &data("fourbar.json"), "--clearance=-1"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("clearance"));
    let output = linksmith(&["layers", &data("fourbar.json"), "--steps", "many"]);
    assert_eq!(output.status.code(), Some(2));
}

#[test]
fn build_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let output = linksmith(&[
        "build",
        &example("jansen.json"),
        "--out",
        &out.display().to_string(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    for name in [
        "layers.txt",
        "layers.json",
        "assembly.html",
        "pylinkage.json",
        "layer-0.svg",
        "layer-0.dxf",
    ] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("scale: 10 mm per unit (the mechanism's units: cm)"),
        "{stderr}"
    );
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("layers.json")).unwrap()).unwrap();
    assert_eq!(table["scale"]["mm_per_unit"], 10.0);
    let plates: Vec<&serde_json::Value> = table["parts"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["kind"] == "plate")
        .collect();
    assert_eq!(plates.len(), 2);
    let layers = table["layers"].as_u64().unwrap() as usize;
    for layer in 0..layers {
        assert!(out.join(format!("layer-{layer}.svg")).is_file());
    }
    assert!(!out.join(format!("layer-{layers}.svg")).exists());
    let html = std::fs::read_to_string(out.join("assembly.html")).unwrap();
    assert!(html.contains("<svg") && !html.contains("<script src"));
    let pylinkage: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("pylinkage.json")).unwrap())
            .unwrap();
    assert_eq!(pylinkage["joints"].as_array().unwrap().len(), 8);
}

#[test]
fn build_refuses_an_unmanufacturable_mechanism() {
    let dir = tempfile::tempdir().unwrap();
    let output = linksmith(&[
        "build",
        &data("unmanufacturable.json"),
        "--no-plates",
        "--out",
        &dir.path().display().to_string(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(!dir.path().join("layers.txt").exists());
}

#[test]
fn layers_json_lists_the_plates() {
    // The walking leg has two rigid triangles: each is one plate on one layer, and every
    // link carries its plate's layer (what `lsref.py layers` replays).
    let run = |extra: &[&str]| {
        let mut args = vec![
            "layers".to_string(),
            example("jansen.json"),
            "--json".into(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let output = linksmith(&args);
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&output.stdout).unwrap()
    };
    let value = run(&[]);
    assert_eq!(value["verified"], true);
    assert_eq!(value["plates"], 2);
    let links = value["links"].as_array().unwrap();
    let parts = value["parts"].as_array().unwrap();
    let mut covered = vec![0; links.len()];
    for part in parts {
        let members = part["links"].as_array().unwrap();
        let kind = part["kind"].as_str().unwrap();
        assert_eq!(kind == "plate", members.len() > 1, "{part}");
        for e in members {
            let e = e.as_u64().unwrap() as usize;
            covered[e] += 1;
            assert_eq!(links[e]["layer"], part["layer"]);
        }
    }
    assert!(covered.iter().all(|&c| c == 1), "{covered:?}");
    let bars = run(&["--no-plates"]);
    assert_eq!(bars["plates"], 0);
    assert_eq!(bars["parts"].as_array().unwrap().len(), links.len());
    assert!(value["layers"].as_u64() <= bars["layers"].as_u64());
}

fn build(mechanism: &str, extra: &[&str]) -> (std::process::Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out").display().to_string();
    let mut args = vec!["build", mechanism, "--out", &out];
    args.extend_from_slice(extra);
    (linksmith(&args), dir)
}

#[test]
fn build_refuses_overlapping_holes() {
    // The four-bar's crank is 10 mm: 9.5 mm holes need 10.5 mm between centres.
    let (output, dir) = build(
        &data("fourbar.json"),
        &["--hole", "9.5", "--bar-width", "12"],
    );
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("link 0 (joints 0-1, 10.00 mm between hole centres, the crank)"),
        "{stderr}"
    );
    assert!(stderr.contains("at least 10.50 mm apart"), "{stderr}");
    assert!(stderr.contains("holes of at most 9.00 mm"), "{stderr}");
    assert!(!dir.path().join("out").exists(), "nothing is written");
    // 9 mm holes leave exactly the 1 mm wall.
    let (output, dir) = build(&data("fourbar.json"), &["--hole", "9", "--bar-width", "12"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(dir.path().join("out/layers.txt").is_file());
}

#[test]
fn build_refuses_a_hole_as_wide_as_the_bar() {
    let (output, dir) = build(
        &data("fourbar.json"),
        &["--hole", "10", "--bar-width", "10"],
    );
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("a 10.00 mm hole in a 10.00 mm wide bar"),
        "{stderr}"
    );
    assert!(!dir.path().join("out").exists());
}

#[test]
fn build_refuses_the_holes_of_a_plate_in_one_spot() {
    // As plates the three-pin cluster stacks, but its triangle's holes are 0.004 mm apart.
    let (output, dir) = build(&data("unmanufacturable.json"), &[]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("plate (joints 1, 3, 4)"), "{stderr}");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn build_announces_the_scale_and_refuses_a_crank_too_short_for_its_holes() {
    // No units: the median link (1.044) becomes 60 mm, so the 0.05 crank is 2.87 mm, too
    // short for two 4 mm holes.
    let (output, dir) = build(&data("small-crank.json"), &[]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("mechanism has no units; scaling so the median link is 60 mm (57.4"),
        "{stderr}"
    );
    assert!(
        stderr.contains("pass --mm-per-unit or set units"),
        "{stderr}"
    );
    assert!(
        stderr.contains("link 0 (joints 0-1, 2.87 mm between hole centres, the crank)"),
        "{stderr}"
    );
    assert!(stderr.contains("at least 100.0000 mm per unit"), "{stderr}");
    assert!(stderr.contains("--mm-per-unit"), "{stderr}");
    assert!(!dir.path().join("out").exists());
    // At the suggested scale it builds, and the table records the scale and its source.
    let (output, dir) = build(&data("small-crank.json"), &["--mm-per-unit", "100"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("scale: 100 mm per unit (--mm-per-unit)"),
        "{stderr}"
    );
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/layers.json")).unwrap())
            .unwrap();
    assert_eq!(table["scale"]["mm_per_unit"], 100.0);
    assert_eq!(table["scale"]["source"]["from"], "option");
    assert_eq!(table["links"][0]["length_mm"], 5.0);
    let text = std::fs::read_to_string(dir.path().join("out/layers.txt")).unwrap();
    assert!(
        text.contains("scale: 100 mm per mechanism unit (given)"),
        "{text}"
    );
}
