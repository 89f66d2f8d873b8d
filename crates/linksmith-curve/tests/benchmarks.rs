//! Golden tests against the shared benchmark data (`shared/benchmarks`, beside the
//! repository): every curve loads, and the metrics of the 26 published LInK alphabet
//! solutions are recomputed and compared with the independent checker.
//!
//! Run with `--nocapture` to see the 26-row table.

use std::path::PathBuf;

use linksmith_curve::*;
use serde_json::Value;

const BENCHMARKS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/benchmarks");

/// The benchmark directory, or `None` (skip) when it is missing outside CI.
fn benchmarks() -> Option<PathBuf> {
    let dir = PathBuf::from(BENCHMARKS);
    if dir.is_dir() {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!("benchmark data missing at {} (CI is set)", dir.display());
    }
    eprintln!("skipping: benchmark data not found at {}", dir.display());
    None
}

fn points(value: &Value) -> Vec<[f64; 2]> {
    value
        .as_array()
        .expect("an array of points")
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

#[test]
fn micp8_curves_load_and_are_closed() {
    let Some(dir) = benchmarks() else { return };
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir.join("micp8"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    names.sort();
    assert_eq!(names.len(), 8, "{names:?}");
    for path in names {
        let curve = read_curve(&path).unwrap();
        let n = curve.points.len();
        assert!((50..=96).contains(&n), "{}: {n} points", path.display());
        let closure = detect_closed(&curve.points);
        assert!(closure.closed, "{}: {closure:?}", path.display());
    }
}

#[test]
fn alphabet_letters_load_with_expected_closure() {
    let Some(dir) = benchmarks() else { return };
    let path = dir.join("alphabet.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let letters = doc["letters"].as_array().unwrap();
    assert_eq!(letters.len(), 26);
    for letter in letters {
        let letter = letter.as_str().unwrap();
        // Through the public JSON reader: each letter as a bare [[x, y], ...] document.
        let text = doc["curves"][letter].to_string();
        let curve = parse_json(&text, letter).unwrap();
        assert_eq!(curve.len(), 200, "{letter}");
        // Unit RMS radius to 1e-8 for most letters; E and F (retraced strokes) are 1.04 and
        // 1.09 as stored, so only a loose check here.
        let radius = rms_radius(&curve);
        assert!(
            (0.9..1.15).contains(&radius),
            "{letter}: RMS radius {radius}"
        );
        let expected_closed = "ABDOPQ".contains(letter);
        let closure = detect_closed(&curve);
        assert_eq!(closure.closed, expected_closed, "{letter}: {closure:?}");
    }
}

/// The independent checker (lsref.verify_solution) resamples both curves to 2000
/// equidistant points, computes CD on every second point and OD on all 2000, then
/// divides CD by the frame scale and OD by its square. `target_path` is the same float64
/// simulation the checker repeats, so only summation order separates CD and the open
/// letters' OD: they agree to ~1e-13 relative, and 1e-9 leaves room for another summation
/// order.
const TOLERANCE: f64 = 1e-9;

/// For closed letters the checker takes OD straight from its FFT,
/// `(|a|^2 + |b|^2 - 2 Re corr) / N`, whose cancellation error is absolute: about
/// `eps * log2(N) * mean |p|^2` (`mean |p|^2 ~ 0.3` in the mechanism frame), i.e. ~1e-15 in raw
/// units, times `2 pi / scale^2 ~ 500`: ~5e-13 after rescaling (O is off by 1.3e-13). We
/// recompute the winning shift directly, so allow 1e-11 absolute on top of the relative
/// tolerance.
const FFT_ABSOLUTE_TOLERANCE: f64 = 1e-11;

#[test]
fn alphabet_solutions_match_the_independent_check() {
    let Some(dir) = benchmarks() else { return };
    let path = dir.join("link-alphabet-solutions.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let solutions = doc["solutions"].as_array().unwrap();
    assert_eq!(solutions.len(), 26);
    println!(
        "{:<3} {:>5} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>6}",
        "",
        "kind",
        "CD",
        "OD",
        "rep CD",
        "rep OD",
        "indep CD",
        "indep OD",
        "arc CD",
        "arc OD",
        "arc L"
    );
    let (mut sum_cd, mut sum_od) = (0.0, 0.0);
    let mut plan = OrderedDistancePlan::new(2000).unwrap();
    for solution in solutions {
        let letter = solution["letter"].as_str().unwrap();
        let closed = "ABDOPQ".contains(letter);
        let scale = solution["target_to_mechanism_frame"]["scale"]
            .as_f64()
            .unwrap();
        let target = resample(
            &points(&solution["target_in_mechanism_frame"]),
            2000,
            closed,
        );
        let traced = resample(&points(&solution["target_path"]), 2000, closed);
        assert_eq!(target.len(), 2000);
        let half = |c: &[[f64; 2]]| c.iter().step_by(2).copied().collect::<Vec<_>>();
        let cd = chamfer_distance(&half(&target), &half(&traced)) / scale;
        let od = if closed {
            plan.ordered_distance(&target, &traced).unwrap()
        } else {
            ordered_distance_open(&target, &traced).unwrap()
        };
        let od = od.value / (scale * scale);
        // Open letters: also the best-matching sub-arc of the traced path taken as a loop.
        let arc = if closed {
            None
        } else {
            Some(best_sub_arc(&target, &traced, &SubArcOptions::default()).unwrap())
        };
        let reported = &solution["reported"];
        let check = &solution["independent_check"];
        let (check_cd, check_od) = (check["cd"].as_f64().unwrap(), check["od"].as_f64().unwrap());
        let fmt_arc = |a: &Option<SubArcMatch>| match a {
            Some(a) => format!(
                "{:>10.6} {:>10.6} {:>6.3}",
                a.cd / scale,
                a.od / (scale * scale),
                a.length_fraction
            ),
            None => format!("{:>10} {:>10} {:>6}", "-", "-", "-"),
        };
        println!(
            "{letter:<3} {:>5} {cd:>10.6} {od:>10.6} {:>10.6} {:>10.6} {check_cd:>10.6} {check_od:>10.6} {}",
            if closed { "loop" } else { "open" },
            reported["cd"].as_f64().unwrap(),
            reported["od"].as_f64().unwrap(),
            fmt_arc(&arc),
        );
        assert!(
            (cd - check_cd).abs() <= TOLERANCE * check_cd,
            "{letter}: CD {cd} vs independent {check_cd}"
        );
        assert!(
            (od - check_od).abs()
                <= TOLERANCE * check_od + if closed { FFT_ABSOLUTE_TOLERANCE } else { 0.0 },
            "{letter}: OD {od} vs independent {check_od}"
        );
        if let Some(arc) = arc {
            // The traced path taken as a loop contains itself as a sub-arc, so the search
            // must do about as well as the ends-matched OD, up to its start grid (1/K of the
            // loop) and length resolution (0.002).
            let arc_od = arc.od / (scale * scale);
            assert!(
                arc_od <= 1.25 * od + 2e-5,
                "{letter}: sub-arc OD {arc_od} vs {od}"
            );
            assert!(arc.length_fraction > 0.0 && arc.length_fraction <= 1.0);
        }
        sum_cd += cd;
        sum_od += od;
    }
    let (mean_cd, mean_od) = (sum_cd / 26.0, sum_od / 26.0);
    println!("mean CD {mean_cd:.4} (README: 0.0257), mean OD {mean_od:.4} (README: 0.0186)");
    assert!((mean_cd - 0.0257).abs() < 5e-5 && (mean_od - 0.0186).abs() < 5e-5);
}
