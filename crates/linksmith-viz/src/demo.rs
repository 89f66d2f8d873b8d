//! Synthetic demo data for the report renderers: what the screenshots in `docs/img/` and
//! the tests show. Not results of a synthesis run: the "candidates" are coupler curves of
//! one four-bar, the "registrations" are bounding-box fits, the histories are made up.

use std::f64::consts::TAU;

use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::Mechanism;

use crate::report::{
    CandidateView, EvalGridCell, EvalReport, EvalRow, JointSweepPoint, SolutionView,
    SynthesisReport,
};

/// The crank-rocker four-bar with a coupler point (`examples/fourbar.json`), the coupler
/// point at `coupler`.
pub fn fourbar(coupler: [f64; 2]) -> Mechanism {
    fourbar_with_crank(10.0, coupler)
}

/// The four-bar of [`fourbar`] with crank radius `crank` (10 to 18 keep it a crank-rocker).
pub fn fourbar_with_crank(crank: f64, coupler: [f64; 2]) -> Mechanism {
    let text = format!(
        r#"{{"name": "crank-rocker four-bar", "units": "mm",
            "positions": [[0, 0], [{crank}, 0], [40, 0], [28, 30], [{}, {}]],
            "ground": [true, false, true, false, false],
            "edges": [[0, 1], [1, 3], [2, 3], [1, 4], [3, 4]],
            "crank": [0, 1], "target": 4}}"#,
        coupler[0], coupler[1]
    );
    Mechanism::from_json_str(&text, "demo four-bar").expect("the demo four-bar is valid")
}

/// Jansen's walking leg (`examples/jansen.json`).
pub fn jansen() -> Mechanism {
    Mechanism::from_json_str(
        r#"{"name": "walking leg (Jansen's link lengths)", "units": "cm",
            "positions": [[0.0, 0.0], [7.5, 12.990381], [-38.0, -7.8], [-38.009469, 33.699999],
                          [-19.733496, -42.596908], [-78.015573, -5.19925],
                          [-56.140505, -37.968769], [-69.926804, -84.989382]],
            "ground": [true, false, true, false, false, false, false, false],
            "edges": [[0, 1], [1, 3], [2, 3], [1, 4], [2, 4], [2, 5], [3, 5], [5, 6], [4, 6],
                      [6, 7], [4, 7]],
            "crank": [0, 1], "target": 7}"#,
        "demo jansen",
    )
    .expect("the demo walking leg is valid")
}

/// The traced joint's path over a full turn of `steps` angles.
pub fn traced_path(mechanism: &Mechanism, steps: usize) -> Vec<[f64; 2]> {
    let [start, end] = mechanism.crank_angle_range();
    let mut paths = Trajectories::default();
    simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &CrankAngles::linspace(start, end, steps),
        &mut paths,
    );
    paths.points(mechanism.target())
}

/// A deterministic wobble in [-1, 1] (no random generator needed).
fn wobble(i: usize, seed: f64) -> f64 {
    ((i as f64 * 12.9898 + seed * 78.233).sin() * 43_758.547).fract() * 2.0 - 1.0
}

/// A smooth closed curve near `path` (a stand-in for a target the path nearly matches):
/// low harmonics of size `amount` added, every other point kept, the repeated end dropped.
fn near_miss(path: &[[f64; 2]], amount: f64, phase: f64) -> Vec<[f64; 2]> {
    let n = path.len().saturating_sub(1).max(1);
    path[..n]
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let t = i as f64 / n as f64 * TAU;
            [
                p[0] + amount * (2.0 * t + phase).sin(),
                p[1] + amount * (3.0 * t + 1.0).cos(),
            ]
        })
        .step_by(2)
        .collect()
}

/// The classic heart curve, `points` samples of one turn.
pub fn heart(points: usize) -> Vec<[f64; 2]> {
    (0..points)
        .map(|i| {
            let t = i as f64 / points as f64 * TAU;
            [
                16.0 * t.sin().powi(3),
                13.0 * t.cos() - 5.0 * (2.0 * t).cos() - 2.0 * (3.0 * t).cos() - (4.0 * t).cos(),
            ]
        })
        .collect()
}

/// `curve` scaled and moved onto the bounding box of `onto` (keeping its aspect ratio).
pub fn fit_onto(curve: &[[f64; 2]], onto: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let bounds = |c: &[[f64; 2]]| {
        c.iter().fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        )
    };
    let (a_lo, a_hi) = bounds(curve);
    let (b_lo, b_hi) = bounds(onto);
    let scale = ((b_hi[0] - b_lo[0]) / (a_hi[0] - a_lo[0]).max(1e-12))
        .min((b_hi[1] - b_lo[1]) / (a_hi[1] - a_lo[1]).max(1e-12));
    let a_mid = [(a_lo[0] + a_hi[0]) / 2.0, (a_lo[1] + a_hi[1]) / 2.0];
    let b_mid = [(b_lo[0] + b_hi[0]) / 2.0, (b_lo[1] + b_hi[1]) / 2.0];
    curve
        .iter()
        .map(|p| {
            [
                b_mid[0] + (p[0] - a_mid[0]) * scale,
                b_mid[1] + (p[1] - a_mid[1]) * scale,
            ]
        })
        .collect()
}

/// A demo synthesis report: a heart target, ten four-bar candidates, four optimisation
/// histories, two animated solutions.
pub fn synthesis_report() -> SynthesisReport {
    let smoothed = heart(200);
    let raw: Vec<[f64; 2]> = heart(90)
        .iter()
        .enumerate()
        .map(|(i, p)| [p[0] + 0.35 * wobble(i, 1.0), p[1] + 0.35 * wobble(i, 2.0)])
        .collect();
    let couplers = [
        [20.0, 45.0],
        [2.0, 40.0],
        [34.0, 58.0],
        [-8.0, 22.0],
        [40.0, 12.0],
        [46.0, 44.0],
        [12.0, 66.0],
        [-14.0, 48.0],
        [52.0, 26.0],
        [16.0, -6.0],
    ];
    let candidates = couplers
        .iter()
        .enumerate()
        .map(|(i, &coupler)| {
            let crank = [10.0, 17.0, 14.0][i % 3];
            let traced = traced_path(&fourbar_with_crank(crank, coupler), 120);
            CandidateView {
                title: format!("atlas #{}", 1000 + 7919 * i % 50_000),
                subtitle: Some(format!("OD {:.3}", 0.04 + 0.013 * i as f64)),
                registered_target: fit_onto(&smoothed, &traced),
                traced,
            }
        })
        .collect();
    let objective_history = (0..4)
        .map(|k| {
            let start = 0.6 + 0.25 * k as f64;
            let floor = 0.004 * (1.0 + 1.7 * k as f64);
            let rate = 0.11 - 0.018 * k as f64;
            let values = (0..60 - 8 * k)
                .map(|i| {
                    floor
                        + (start - floor)
                            * (-rate * i as f64).exp()
                            * (1.0 + 0.05 * wobble(i, k as f64))
                })
                .collect();
            (format!("finalist {}", k + 1), values)
        })
        .collect();
    let best = fourbar([20.0, 45.0]);
    let best_path = traced_path(&best, 120);
    let leg = jansen();
    let leg_path = traced_path(&leg, 120);
    let leg_target = near_miss(&leg_path, 1.6, 0.0);
    let solutions = vec![
        SolutionView {
            title: "solution 1: four-bar, 5 joints".to_string(),
            angles: best.crank_angle_range(),
            chamfer_distance: 0.0213,
            ordered_distance: 0.0387,
            layers: Some(3),
            target_overlay: near_miss(&best_path, 0.9, 1.0),
            mechanism: best,
        },
        SolutionView {
            title: "solution 2: eight-bar, 8 joints".to_string(),
            angles: leg.crank_angle_range(),
            chamfer_distance: 0.0291,
            ordered_distance: 0.0512,
            layers: Some(4),
            target_overlay: leg_target,
            mechanism: leg,
        },
    ];
    let settings = [
        ("target", "heart.csv (demo data)"),
        ("retriever", "exact FFT ordered distance"),
        ("atlas", "demo atlas, 50 000 mechanisms"),
        ("candidates retrieved", "10"),
        ("finalists refined", "4"),
        ("BFGS iterations (max)", "60"),
        ("max joints", "8"),
        ("seed", "7"),
        ("threads", "2"),
    ];
    SynthesisReport {
        title: "Synthesis report: heart (demo data)".to_string(),
        target_raw: raw,
        target_smoothed: smoothed,
        candidates,
        retrieved: 1500,
        ranking: "by Chamfer distance plus 5 x ordered distance".to_string(),
        objective_history,
        solutions,
        settings: settings
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect(),
        timings: vec![
            ("read and smooth target".to_string(), 0.004),
            ("retrieve candidates".to_string(), 1.84),
            ("BFGS refinement".to_string(), 6.31),
            ("layering".to_string(), 0.52),
            ("report".to_string(), 0.06),
        ],
        animation_frames: 72,
        front: Vec::new(),
    }
}

/// Twelve test shapes, `points` samples each, by name.
pub fn shapes(points: usize) -> Vec<(String, Vec<[f64; 2]>)> {
    type Shape = fn(f64) -> [f64; 2];
    let shapes: [(&str, Shape); 12] = [
        ("circle", |t| [t.cos(), t.sin()]),
        ("ellipse", |t| [1.6 * t.cos(), 0.7 * t.sin()]),
        ("heart", |t| {
            [
                16.0 * t.sin().powi(3),
                13.0 * t.cos() - 5.0 * (2.0 * t).cos() - 2.0 * (3.0 * t).cos() - (4.0 * t).cos(),
            ]
        }),
        ("figure eight", |t| [t.sin(), (2.0 * t).sin() / 2.0]),
        ("cardioid", |t| {
            let r = 1.0 - t.cos();
            [r * t.cos(), r * t.sin()]
        }),
        ("limaçon", |t| {
            let r = 0.6 + t.cos();
            [r * t.cos(), r * t.sin()]
        }),
        ("rounded square", |t| {
            let (c, s) = (t.cos(), t.sin());
            [
                c.signum() * c.abs().powf(0.4),
                s.signum() * s.abs().powf(0.4),
            ]
        }),
        ("rounded triangle", |t| {
            let r = 1.0 + 0.18 * (3.0 * t).cos();
            [r * t.cos(), r * t.sin()]
        }),
        ("bean", |t| {
            let r = t.sin().powi(3) + t.cos().powi(3) + 0.35;
            [r * t.cos(), r * t.sin()]
        }),
        ("teardrop", |t| [t.cos(), t.sin() * (t / 2.0).sin().powi(2)]),
        ("trefoil", |t| {
            let r = 1.0 + 0.45 * (3.0 * t).sin();
            [r * t.cos(), r * t.sin()]
        }),
        ("D shape", |t| {
            let (c, s) = (t.cos(), t.sin());
            [if c < 0.0 { -0.15 } else { c }, s]
        }),
    ];
    shapes
        .iter()
        .map(|(name, f)| {
            (
                name.to_string(),
                (0..points)
                    .map(|i| f(i as f64 / points as f64 * TAU))
                    .collect(),
            )
        })
        .collect()
}

/// A demo evaluation report over [`shapes`], with made-up errors and a joint sweep.
pub fn eval_report() -> EvalReport {
    let shapes = shapes(160);
    let mut rows = Vec::new();
    let mut grid = Vec::new();
    for (index, (name, target)) in shapes.into_iter().enumerate() {
        let difficulty = 0.5 + 0.5 * wobble(index, 9.0).abs() + index as f64 * 0.04;
        let size = target
            .iter()
            .map(|p| p[0].abs().max(p[1].abs()))
            .fold(0.0, f64::max);
        // A smooth, slightly wrong "best traced path".
        let traced: Vec<[f64; 2]> = target
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let t = i as f64 / target.len() as f64 * TAU;
                let bend = 0.035 * difficulty * size;
                [
                    p[0] + bend * (2.0 * t + index as f64).sin(),
                    p[1] + bend * (3.0 * t + 1.0).cos(),
                ]
            })
            .collect();
        rows.push(EvalRow {
            curve: name.clone(),
            chamfer_distance: 0.012 * difficulty,
            ordered_distance: 0.021 * difficulty * (1.0 + 0.3 * wobble(index, 3.0).abs()),
            joints: 6 + 2 * (index % 4),
            seconds: 3.0 + 4.0 * difficulty,
        });
        grid.push(EvalGridCell {
            name,
            target,
            best_traced: traced,
        });
    }
    let error_vs_joints = [6usize, 8, 10, 12, 14, 16, 20]
        .iter()
        .map(|&max_joints| {
            let x = max_joints as f64;
            JointSweepPoint {
                max_joints,
                mean_chamfer_distance: 0.004 + 0.09 / (x - 4.0),
                mean_ordered_distance: 0.007 + 0.16 / (x - 4.0),
            }
        })
        .collect();
    EvalReport {
        suite: "demo shapes (synthetic data)".to_string(),
        rows,
        grid,
        error_vs_joints: Some(error_vs_joints),
        settings: vec![
            ("suite".to_string(), "12 demo shapes".to_string()),
            (
                "max joints".to_string(),
                "6, 8, 10, 12, 14, 16, 20".to_string(),
            ),
            ("seed".to_string(), "7".to_string()),
        ],
    }
}
