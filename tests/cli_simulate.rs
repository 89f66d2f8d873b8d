//! `linksmith simulate` end to end: output contracts and error reporting.

mod common;

use common::{example, linksmith};

use std::path::PathBuf;

fn data(name: &str) -> String {
    let path: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "tests",
        "data",
        "mechanisms",
        name,
    ]
    .iter()
    .collect();
    path.display().to_string()
}

#[test]
fn json_output_has_every_joint_path() {
    let output = linksmith(&[
        "simulate",
        &example("jansen.json"),
        "--steps",
        "120",
        "--json",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let value: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(value["locked"], false);
    assert!(value["locked_at"].is_null());
    let angles = value["angles"].as_array().unwrap();
    assert_eq!(angles.len(), 120);
    assert_eq!(angles[0].as_f64().unwrap(), 0.0);
    assert!((angles[119].as_f64().unwrap() - std::f64::consts::TAU).abs() < 1e-15);
    let paths = value["paths"].as_array().unwrap();
    assert_eq!(paths.len(), 8);
    assert!(paths.iter().all(|p| p.as_array().unwrap().len() == 120));
    // Ground joint 2 stays put.
    assert_eq!(paths[2][0], paths[2][77]);
}

#[test]
fn angle_range_and_files() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("paths.csv");
    let svg = dir.path().join("picture.svg");
    let output = linksmith(&[
        "simulate",
        &example("fourbar.json"),
        "--steps",
        "11",
        "--angles",
        "-pi/2:pi/2",
        "--csv",
        csv.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("no locking"), "{stdout}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 12);
    assert_eq!(lines[0], "angle,x0,y0,x1,y1,x2,y2,x3,y3,x4,y4");
    let first: f64 = lines[1].split(',').next().unwrap().parse().unwrap();
    assert!((first + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.starts_with("<svg"));
    let links =
        picture.matches("class=\"link\"").count() + picture.matches("class=\"link crank\"").count();
    assert_eq!(links, 5);
}

#[test]
fn locking_is_reported() {
    let output = linksmith(&[
        "simulate",
        &data("locking-fourbar.json"),
        "--steps",
        "360",
        "--json",
    ]);
    assert!(output.status.success());
    let value: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(value["locked"], true);
    assert_eq!(value["locked_joint"], 3);
    let at = value["locked_at"].as_f64().unwrap();
    assert!(at > 0.5 && at < 3.0, "{at}");
    // Only assembled angles are reported.
    let reported = value["angles"].as_array().unwrap().len();
    assert!(reported < 360);
    assert!(value["paths"][3].as_array().unwrap().len() == reported);
    let text = linksmith(&["simulate", &data("locking-fourbar.json")]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("LOCKS at angle"));
}

#[test]
fn bad_mechanisms_fail_with_a_clear_message() {
    let cases = [
        ("unknown-joint.json", "link 2 refers to joint 9"),
        (
            "duplicate-link.json",
            "links 1 and 3 both connect joints 3 and 1",
        ),
        (
            "crank-not-ground.json",
            "crank pivot 0 is not a ground joint",
        ),
        ("zero-length.json", "link 1 (1-3) has zero length"),
        ("too-many-joints.json", "21 joints; at most 20"),
        ("two-dof.json", "joint 3 cannot be solved"),
        ("disconnected-target.json", "joint 4 cannot be solved"),
        ("infinite.json", "number out of range at line 1 column 41"),
        ("malformed.json", "EOF while parsing an object at line 3"),
        ("does-not-exist.json", "cannot read"),
    ];
    for (file, expected) in cases {
        let path = data(file);
        let output = linksmith(&["simulate", &path]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{file}: {stderr}");
        assert!(stderr.contains(expected), "{file}: {stderr}");
        assert!(
            stderr.contains(file),
            "{file}: message does not name the file: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{file}: {stderr}");
        assert!(output.stdout.is_empty(), "{file}");
    }
}

#[test]
fn bad_arguments_are_usage_errors() {
    let output = linksmith(&["simulate", &example("fourbar.json"), "--angles", "0:twopi"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("is not an angle"));
    let output = linksmith(&["simulate", &example("fourbar.json"), "--steps", "0"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("1..=1000000"));
}

#[test]
fn benchmark_prints_contract_lines() {
    let output = linksmith(&["bench", "simulate", "--json", "--quick"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = String::from_utf8_lossy(&output.stdout);
    let records: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(!records.is_empty());
    for record in &records {
        assert_eq!(record["bench"], "simulate");
        assert!(record["value"].as_f64().unwrap() > 0.0);
        assert!(record["unit"].is_string());
        assert!(record["threads"].as_u64().unwrap() >= 1);
    }
    for joints in [8, 14, 20] {
        for steps in [200, 2000] {
            for mode in ["forward", "gradient"] {
                assert!(
                    records
                        .iter()
                        .any(|r| r["metric"] == "joint_solves_per_s_per_core"
                            && r["joints"] == joints
                            && r["steps"] == steps
                            && r["mode"] == mode)
                );
            }
        }
    }
}
