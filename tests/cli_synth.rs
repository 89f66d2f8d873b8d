//! `linksmith synth` and `linksmith eval` end to end on a tiny atlas: output contracts,
//! re-simulation of the results, reports, manufacturable synthesis and errors.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use linksmith_mech::Mechanism;
use serde_json::Value;

/// Small knobs: the whole file should run in well under a minute.
const KNOBS: &[&str] = &[
    "--retrieve",
    "60",
    "--rerank",
    "20",
    "--keep",
    "4",
    "--stage2-iterations",
    "20",
    "--stage2-steps",
    "400",
];

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_linksmith"))
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/synth")
        .join(name)
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
}

/// Scratch space shared by every test of this binary (kept until the process ends).
fn scratch() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().unwrap()).path()
}

/// A 3000-mechanism atlas of 5 to 10 joints, generated once per test binary.
fn atlas() -> &'static Path {
    static ATLAS: OnceLock<PathBuf> = OnceLock::new();
    ATLAS.get_or_init(|| {
        let dir = scratch().join("atlas");
        let output = bin()
            .args([
                "atlas", "generate", "--count", "3000", "--joints", "5..10", "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "atlas generation failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        dir
    })
}

fn run_ok(command: &mut Command) -> Output {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "command failed ({}): {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

fn synth(target: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut command = bin();
    command
        .arg("synth")
        .arg("--target")
        .arg(target)
        .arg("--atlas")
        .arg(atlas())
        .arg("--out")
        .arg(out)
        .args(KNOBS)
        .args(extra);
    command
}

struct HeartRun {
    json: Value,
    out: PathBuf,
    report: PathBuf,
}

/// One `synth --json --report` run on the heart, shared by the tests that inspect it.
fn heart() -> &'static HeartRun {
    static RUN: OnceLock<HeartRun> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = scratch().join("heart-out");
        let report = scratch().join("heart-report.html");
        let report_arg = report.to_str().unwrap().to_string();
        let output = run_ok(&mut synth(
            &example("heart.csv"),
            &out,
            &["--json", "--solutions", "2", "--report", &report_arg],
        ));
        let json: Value = serde_json::from_slice(&output.stdout).expect("stdout is one JSON");
        HeartRun { json, out, report }
    })
}

fn solutions(json: &Value) -> &Vec<Value> {
    json["solutions"].as_array().expect("a solutions list")
}

fn crank_range(mechanism: &Value) -> [f64; 2] {
    let range = mechanism["crank_angle_range"]
        .as_array()
        .expect("crank_angle_range is a list");
    assert_eq!(range.len(), 2);
    [range[0].as_f64().unwrap(), range[1].as_f64().unwrap()]
}

/// Asserts the mechanism assembles at 2000 crank angles over its range.
fn assert_runs_without_locking(mechanism: &Mechanism, what: &str) {
    let [a, b] = mechanism.crank_angle_range();
    let motion = linksmith_app::motion::simulate_motion(mechanism, [a, b], 2000);
    assert!(motion.lock().is_none(), "{what} locks over [{a}, {b}]");
}

#[test]
fn synth_json_contract() {
    let json = &heart().json;
    let list = solutions(json);
    assert!(
        !list.is_empty() && list.len() <= 2,
        "{} solutions",
        list.len()
    );
    for s in list {
        let [a, b] = crank_range(&s["mechanism"]);
        assert!(a.is_finite() && b.is_finite() && b > a);
        for key in ["cd", "od", "cd_normalized", "od_normalized"] {
            let v = s[key].as_f64().unwrap_or_else(|| panic!("{key} missing"));
            assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
        }
        let joints = s["joints"].as_u64().expect("joints");
        assert!((5..=10).contains(&joints), "{joints} joints");
        assert!(
            s.get("layers").is_none(),
            "layers only with --manufacturable"
        );
        // The default limits: at least 10 degrees from a dead centre, within 5x the target.
        let transmission = s["min_transmission_deg"].as_f64().expect("transmission");
        assert!((10.0..=90.0).contains(&transmission), "{transmission}");
        let extent = s["extent_ratio"].as_f64().expect("extent");
        assert!((1.0..=5.0).contains(&extent), "{extent}");
        assert!(s["min_link_length"].as_f64().expect("shortest link") > 0.0);
    }
    assert!(json.get("front").is_none(), "front only with --front");
    assert!(json["counts"]["rejected"]["locked"].as_u64().is_some());
    for key in ["retrieval_s", "stage1_s", "stage2_s", "total_s"] {
        let v = json["timings"][key]
            .as_f64()
            .unwrap_or_else(|| panic!("timings.{key} missing"));
        assert!(v >= 0.0);
    }
}

#[test]
fn synth_solutions_resimulate_without_locking() {
    let run = heart();
    for (rank, s) in solutions(&run.json).iter().enumerate() {
        let mechanism = Mechanism::from_json_str(&s["mechanism"].to_string(), "stdout").unwrap();
        assert_runs_without_locking(&mechanism, &format!("solution {}", rank + 1));
        // The written file is the same mechanism.
        let file = run.out.join(format!("solution-{}.json", rank + 1));
        let written = Mechanism::from_path(&file).unwrap();
        assert_eq!(written.joint_count(), mechanism.joint_count());
        assert_runs_without_locking(&written, &file.display().to_string());
    }
}

#[test]
fn synth_writes_svgs() {
    let run = heart();
    for rank in 1..=solutions(&run.json).len() {
        let svg = std::fs::read_to_string(run.out.join(format!("solution-{rank}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "solution-{rank}.svg is not SVG");
    }
}

#[test]
fn synth_report_is_self_contained() {
    let html = std::fs::read_to_string(&heart().report).unwrap();
    assert!(
        html.contains("<html") || html.contains("<!DOCTYPE"),
        "not HTML"
    );
    for id in [
        "target",
        "candidates",
        "objective",
        "solutions",
        "settings",
        "timings",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "no section {id}");
    }
    let stripped = html.replace("http://www.w3.org/2000/svg", "");
    assert!(
        !stripped.contains("http://") && !stripped.contains("https://"),
        "the report refers to the network"
    );
}

#[test]
fn synth_manufacturable_reports_layers() {
    let out = scratch().join("manufacturable-out");
    let output = run_ok(&mut synth(
        &example("heart.csv"),
        &out,
        &["--json", "--solutions", "2", "--manufacturable"],
    ));
    let json: Value = serde_json::from_slice(&output.stdout).unwrap();
    let list = solutions(&json);
    assert!(!list.is_empty() && list.len() <= 2);
    for s in list {
        let layers = s["layers"].as_u64().expect("layers per solution");
        assert!(layers >= 1);
        assert!(s["layering_verified"].is_boolean());
        let mechanism = Mechanism::from_json_str(&s["mechanism"].to_string(), "stdout").unwrap();
        assert_runs_without_locking(&mechanism, "manufacturable solution");
    }
}

#[test]
fn synth_open_target_has_partial_crank_range() {
    let out = scratch().join("arc-out");
    let output = run_ok(&mut synth(
        &data("arc.csv"),
        &out,
        &["--json", "--solutions", "1", "--open"],
    ));
    let json: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(json["closed"], Value::Bool(false));
    let list = solutions(&json);
    assert!(!list.is_empty());
    for s in list {
        let [a, b] = crank_range(&s["mechanism"]);
        assert!(
            b > a && b - a < 2.0 * std::f64::consts::PI,
            "range [{a}, {b}]"
        );
    }
}

#[test]
fn synth_rejects_bad_targets() {
    for (file, words) in [
        ("one_point.csv", &["point"][..]),
        ("nan.csv", &["nan", "finite", "number"][..]),
    ] {
        let out = scratch().join(format!("bad-{file}"));
        let output = synth(&data(file), &out, &[]).output().unwrap();
        assert_eq!(output.status.code(), Some(1), "{file}");
        let stderr = String::from_utf8_lossy(&output.stderr).to_lowercase();
        assert!(
            words.iter().any(|w| stderr.contains(w)),
            "{file}: unclear message {stderr:?}"
        );
        assert!(!stderr.contains("panicked"), "{file}: {stderr}");
    }
}

#[test]
fn synth_takes_one_max_joints() {
    let out = scratch().join("two-limits");
    let output = synth(
        &example("heart.csv"),
        &out,
        &["--max-joints", "6", "--max-joints", "8"],
    )
    .output()
    .unwrap();
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--max-joints"));
}

/// Every preset runs, a time limit is carried into the options, the anytime results are
/// lines on stderr (stdout stays one JSON object), and a bad limit names its flag.
#[test]
fn synth_presets_time_limit_and_anytime_lines() {
    for preset in ["fast", "default", "thorough", "reference"] {
        let out = scratch().join(format!("preset-{preset}"));
        let output = run_ok(&mut synth(
            &example("heart.csv"),
            &out,
            &["--json", "--preset", preset, "--time-limit", "60"],
        ));
        let json: Value = serde_json::from_slice(&output.stdout).expect("stdout is one JSON");
        assert_eq!(
            json["options"]["time_limit_s"].as_f64(),
            Some(60.0),
            "{preset}"
        );
        assert!(!solutions(&json).is_empty(), "{preset}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        let line = stderr
            .lines()
            .find(|l| l.contains("best so far at "))
            .unwrap_or_else(|| panic!("{preset}: no anytime line in {stderr:?}"));
        assert!(line.contains("CD ") && line.contains("joints"), "{line}");
    }
    for bad in ["0", "-1", "nan", "1e9"] {
        let out = scratch().join("bad-limit");
        let flag = format!("--time-limit={bad}");
        let output = synth(&example("heart.csv"), &out, &[&flag])
            .output()
            .unwrap();
        assert_eq!(output.status.code(), Some(1), "--time-limit {bad}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains("(the flag --time-limit)"),
            "{bad}: {stderr}"
        );
        assert!(stderr.contains("time limit"), "{bad}: {stderr}");
    }
}

fn eval(extra: &[&str]) -> Command {
    let mut command = bin();
    command
        .arg("eval")
        .arg("--suite")
        .arg(data("suite"))
        .arg("--atlas")
        .arg(atlas())
        .args(KNOBS)
        .args(extra);
    command
}

fn json_lines(output: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

#[test]
fn eval_suite_json_lines() {
    let output = run_ok(&mut eval(&["--json"]));
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 3, "two curves and a summary: {lines:?}");
    let mut curves: Vec<&str> = lines[..2]
        .iter()
        .map(|l| l["curve"].as_str().unwrap())
        .collect();
    curves.sort();
    assert_eq!(curves, ["ellipse", "rounded_square"]);
    for line in &lines[..2] {
        assert_eq!(line["suite"], "suite");
        assert!(line["cd"].as_f64().unwrap().is_finite());
        assert!(line["od"].as_f64().unwrap().is_finite());
    }
    let summary = &lines[2];
    for key in [
        "suite",
        "summary",
        "mean_cd",
        "sd_cd",
        "mean_od",
        "sd_od",
        "median_seconds",
    ] {
        assert!(summary.get(key).is_some(), "summary has no {key}");
    }
    assert_eq!(summary["summary"], Value::Bool(true));
    assert_eq!(summary["curves"], 2);
}

#[test]
fn eval_joint_sweep_and_report() {
    let report = scratch().join("eval-report.html");
    let report_arg = report.to_str().unwrap().to_string();
    let output = run_ok(&mut eval(&[
        "--json",
        "--limit",
        "1",
        "--max-joints",
        "6",
        "--max-joints",
        "10",
        "--report",
        &report_arg,
    ]));
    let lines = json_lines(&output);
    assert_eq!(
        lines.len(),
        4,
        "one curve and a summary per limit: {lines:?}"
    );
    let limits: Vec<u64> = lines
        .iter()
        .map(|l| l["max_joints"].as_u64().expect("max_joints per line"))
        .collect();
    assert_eq!(limits, [6, 6, 10, 10]);
    for line in &lines[..2] {
        if line.get("summary").is_none() {
            assert!(line["joints"].as_u64().unwrap() <= 6);
        }
    }
    let html = std::fs::read_to_string(&report).unwrap();
    for id in ["results", "grid", "joints", "settings"] {
        assert!(html.contains(&format!("id=\"{id}\"")), "no section {id}");
    }
    let stripped = html.replace("http://www.w3.org/2000/svg", "");
    assert!(!stripped.contains("http://") && !stripped.contains("https://"));
}

#[test]
fn synth_max_layers_implies_manufacturable_and_fails_clearly() {
    // Every linkage needs at least two layers, so a limit of one is never buildable.
    let out = scratch().join("one-layer");
    let output = synth(&example("heart.csv"), &out, &["--max-layers", "1"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("solutions checked") && stderr.contains("at most 1 layer"),
        "{stderr}"
    );
}

#[test]
fn synth_front_units_and_limits() {
    let out = scratch().join("front-out");
    let output = run_ok(&mut synth(
        &example("heart.csv"),
        &out,
        &[
            "--json",
            "--front",
            "--units",
            "mm",
            "--max-extent",
            "6",
            "--min-transmission",
            "12",
        ],
    ));
    let json: Value = serde_json::from_slice(&output.stdout).expect("stdout is one JSON");
    let front = json["front"].as_array().expect("a front list");
    assert!(front.len() >= 2, "front of {} entries", front.len());
    let joints: Vec<u64> = front
        .iter()
        .map(|e| e["joints"].as_u64().unwrap())
        .collect();
    assert!(joints.windows(2).all(|w| w[0] < w[1]), "{joints:?}");
    for entry in solutions(&json).iter().chain(front) {
        assert_eq!(entry["mechanism"]["units"], "mm");
        assert!(entry["extent_ratio"].as_f64().unwrap() <= 6.0);
        assert!(entry["min_transmission_deg"].as_f64().unwrap() >= 12.0);
        let mechanism =
            Mechanism::from_json_str(&entry["mechanism"].to_string(), "front entry").unwrap();
        assert_runs_without_locking(&mechanism, "front entry");
    }
    for entry in front {
        let n = entry["joints"].as_u64().unwrap();
        let class = entry["class"].as_str().expect("a class name");
        if n == 5 {
            assert_eq!(class, "four-bar");
        }
        assert!(out.join(format!("front-{n}-joints.json")).exists());
    }
    // The text table names the front's entries plainly.
    let text = run_ok(&mut synth(
        &example("heart.csv"),
        &scratch().join("front-text"),
        &["--front", "--max-extent", "6"],
    ));
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(stdout.contains("best "), "{stdout}");
}

#[test]
fn synth_refuses_out_of_range_limits() {
    for (args, needle, code) in [
        (&["--min-transmission", "70"][..], "min_transmission", 1),
        (&["--max-extent", "0.5"][..], "max_extent", 1),
        (&["--min-link=-2"][..], "min_link", 1),
        (&["--ground-box", "3,0,1,1"][..], "ground_box", 1),
        (&["--ground-box", "1,2,3"][..], "four numbers", 2),
        (&["--stage2-round-shares", "0.1"][..], "two numbers", 2),
        (
            &["--stage2-round-shares", "0.6,0.5"][..],
            "stage2_round_shares",
            1,
        ),
        (&["--units", "milli metres"][..], "units", 1),
        (
            &["--dense-oversampling", "0"][..],
            "dense_oversampling must be in 1..=10",
            1,
        ),
        (&["--dense-oversampling", "11"][..], "dense_oversampling", 1),
    ] {
        let out = scratch().join("bad-limits");
        let output = synth(&example("heart.csv"), &out, args).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(code), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn eval_shards_merge_to_the_whole_suite() {
    let without_seconds = |lines: Vec<Value>| -> Vec<Value> {
        lines
            .into_iter()
            .map(|mut l| {
                let object = l.as_object_mut().unwrap();
                object.remove("seconds");
                object.remove("median_seconds");
                l
            })
            .collect()
    };
    let whole = without_seconds(json_lines(&run_ok(&mut eval(&["--json"]))));
    let dir = scratch().join("eval-shards");
    std::fs::create_dir_all(&dir).unwrap();
    let mut files = Vec::new();
    // The second shard first: the order shards finish in does not matter.
    for shard in ["2/2", "1/2"] {
        let output = run_ok(&mut eval(&["--json", "--shard", shard]));
        let lines = json_lines(&output);
        assert_eq!(lines.len(), 2, "one curve and its summary: {lines:?}");
        let file = dir.join(format!("shard-{}.jsonl", &shard[..1]));
        std::fs::write(&file, &output.stdout).unwrap();
        files.push(file.to_str().unwrap().to_string());
    }
    let mut merge = bin();
    merge.arg("eval").arg("--json").arg("--merge").args(&files);
    let merged = without_seconds(json_lines(&run_ok(&mut merge)));
    assert_eq!(merged, whole);

    // The same shard twice, and a file that is not eval output, are named.
    let mut twice = bin();
    twice.args(["eval", "--merge"]).args([&files[0], &files[0]]);
    let output = twice.output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("give each shard once"), "{stderr}");
    let junk = dir.join("junk.jsonl");
    std::fs::write(&junk, "{\"curve\": 1}\n").unwrap();
    let output = bin().args(["eval", "--merge"]).arg(&junk).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("junk.jsonl:1"), "{stderr}");
    // A shard beyond the suite's curves.
    let output = eval(&["--shard", "1/3", "--limit", "1"]).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("is empty"));
}
