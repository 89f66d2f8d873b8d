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
    let output = linksmith(&["layers", &data("unmanufacturable.json"), "--json"]);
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
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("layers.json")).unwrap()).unwrap();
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
        "--out",
        &dir.path().display().to_string(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(!dir.path().join("layers.txt").exists());
}
