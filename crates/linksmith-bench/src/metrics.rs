//! `linksmith bench metrics`: ordered distance over all cyclic shifts (FFT vs brute force)
//! and Chamfer distance (uniform grid vs brute force) on two 2000-point closed curves,
//! and the refinement objective's point-to-polyline Chamfer term with its gradient (the
//! nearest-segment search through segment boxes) on those curves and on a near pair, in
//! evaluations per second.

use std::hint::black_box;
use std::time::{Duration, Instant};

use linksmith_curve::{
    ChamferWorkspace, OrderedDistancePlan, chamfer_distance_brute_force,
    ordered_distance_brute_force, resample,
};
use linksmith_synth::objective::polyline_chamfer;
use serde_json::{Map, Value};

use crate::{Record, Reporter};

const POINTS: usize = 2000;
/// Compared points per dense point of the refinement's Chamfer term.
const STRIDE: usize = 5;

/// Two different smooth closed curves (an epicycloid-like target and a perturbed ellipse).
fn curves() -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let tau = std::f64::consts::TAU;
    let a: Vec<[f64; 2]> = (0..5000)
        .map(|i| {
            let t = tau * i as f64 / 5000.0;
            [
                t.cos() + 0.3 * (3.0 * t).cos(),
                t.sin() - 0.2 * (2.0 * t).sin(),
            ]
        })
        .collect();
    let b: Vec<[f64; 2]> = (0..3000)
        .map(|i| {
            let t = tau * i as f64 / 3000.0 + 0.4;
            [1.2 * t.cos() + 0.1, 0.8 * t.sin() + 0.05 * (5.0 * t).cos()]
        })
        .collect();
    (resample(&a, POINTS, true), resample(&b, POINTS, true))
}

/// Runs `f` `reps` times (after one warm-up) and returns evaluations per second.
fn rate(reps: usize, mut f: impl FnMut() -> f64) -> f64 {
    black_box(f());
    let start = Instant::now();
    for _ in 0..reps {
        black_box(f());
    }
    let elapsed = start.elapsed().max(Duration::from_nanos(1));
    reps as f64 / elapsed.as_secs_f64()
}

/// Emits one rate with its method, point count, repetitions and `extra` parameters.
fn record(
    reporter: &Reporter,
    metric: &'static str,
    value: f64,
    method: &str,
    reps: usize,
    extra: &[(&str, Value)],
) -> anyhow::Result<()> {
    let mut parameters = Map::new();
    parameters.insert("method".into(), Value::from(method));
    parameters.insert("points".into(), Value::from(POINTS));
    parameters.insert("repetitions".into(), Value::from(reps));
    for (key, value) in extra {
        parameters.insert((*key).into(), value.clone());
    }
    reporter.emit(Record {
        bench: "metrics",
        metric,
        value,
        unit: "1/s",
        parameters,
    })
}

pub(crate) fn run(reporter: &Reporter, quick: bool) -> anyhow::Result<()> {
    let (a, b) = curves();
    let (fast_reps, slow_reps) = if quick { (20, 1) } else { (2000, 10) };

    // The fast and brute-force methods must agree before their speeds mean anything.
    let mut plan = OrderedDistancePlan::new(POINTS)?;
    let fft = plan.ordered_distance(&a, &b)?;
    let brute = ordered_distance_brute_force(&a, &b)?;
    if (fft.raw - brute.raw).abs() > 1e-9 {
        anyhow::bail!("FFT and brute-force ordered distances disagree: {fft:?} vs {brute:?}");
    }
    let mut workspace = ChamferWorkspace::new();
    let grid = workspace.chamfer_distance(&a, &b);
    let brute_cd = chamfer_distance_brute_force(&a, &b);
    if (grid - brute_cd).abs() > 1e-12 {
        anyhow::bail!("grid and brute-force Chamfer distances disagree: {grid} vs {brute_cd}");
    }

    let od_fft = rate(fast_reps, || {
        plan.ordered_distance(&a, &b).map_or(f64::NAN, |o| o.raw)
    });
    record(
        reporter,
        "ordered_distance_per_s",
        od_fft,
        "fft",
        fast_reps,
        &[],
    )?;
    let od_brute = rate(slow_reps, || {
        ordered_distance_brute_force(&a, &b).map_or(f64::NAN, |o| o.raw)
    });
    record(
        reporter,
        "ordered_distance_per_s",
        od_brute,
        "brute_force",
        slow_reps,
        &[],
    )?;
    let cd_grid = rate(fast_reps, || workspace.chamfer_distance(&a, &b));
    record(
        reporter,
        "chamfer_distance_per_s",
        cd_grid,
        "grid",
        fast_reps,
        &[],
    )?;
    let cd_brute = rate(slow_reps, || chamfer_distance_brute_force(&a, &b));
    record(
        reporter,
        "chamfer_distance_per_s",
        cd_brute,
        "brute_force",
        slow_reps,
        &[],
    )?;

    // The refinement's Chamfer term compares every fifth point (the default's dense
    // oversampling) with the other curve's polyline; late in a refinement the two nearly
    // coincide, which is where most evaluations are spent.
    let near: Vec<[f64; 2]> = a
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let t = std::f64::consts::TAU * i as f64 / POINTS as f64;
            [p[0] + 0.01 * (7.0 * t).sin(), p[1] + 0.01 * (5.0 * t).cos()]
        })
        .collect();
    let mut gradient = vec![[0.0; 2]; POINTS];
    for (pair, other) in [("far", &b), ("near", &near)] {
        let per_s = rate(fast_reps, || {
            polyline_chamfer(&a, other, STRIDE, true, 0.003, Some(&mut gradient))
        });
        record(
            reporter,
            "polyline_chamfer_with_gradient_per_s",
            per_s,
            "segment_boxes",
            fast_reps,
            &[("pair", Value::from(pair)), ("stride", Value::from(STRIDE))],
        )?;
    }
    Ok(())
}
