//! `linksmith bench simulate`: joint solves per second of the batch simulator, forward and
//! forward+gradient, on seeded random valid mechanisms.
//!
//! A "joint solve" is one circle-intersection placement of one free joint at one crank
//! angle (the crank tip and ground joints are not counted). Per-core figures divide by the
//! number of threads used.

use std::time::{Duration, Instant};

use linksmith_kin::random::{RandomOptions, random_mechanism};
use linksmith_kin::{
    Adjoint, Batch, CrankAngles, Parallelism, Trajectories, gradient_batch, simulate_batch_map,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::{Record, Reporter};

const BATCH: usize = 64;

pub(crate) fn run(reporter: &Reporter, quick: bool) -> anyhow::Result<()> {
    let budget = Duration::from_millis(if quick { 30 } else { 700 });
    let all_threads = rayon::current_num_threads();
    let mut thread_counts = vec![1];
    if all_threads > 1 {
        thread_counts.push(all_threads);
    }
    for joints in [8usize, 14, 20] {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + joints as u64);
        let mechanisms: Vec<_> = (0..BATCH)
            .map(|_| {
                random_mechanism(
                    &mut rng,
                    RandomOptions {
                        joints,
                        check_steps: 200,
                        ..Default::default()
                    },
                )
            })
            .collect();
        let batch = Batch::from_mechanisms(&mechanisms);
        let solves_per_pass: usize = batch
            .items
            .iter()
            .map(|i| i.linkage.free_joint_count())
            .sum();
        for steps in [200usize, 2000] {
            let angles = CrankAngles::linspace(0.0, std::f64::consts::TAU, steps);
            for mode in ["forward", "gradient"] {
                for &threads in &thread_counts {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()?;
                    let seconds_per_pass = pool.install(|| {
                        time_passes(budget, || match mode {
                            "forward" => {
                                let parallelism = if threads == 1 {
                                    Parallelism::Sequential
                                } else {
                                    Parallelism::Rayon
                                };
                                let results = simulate_batch_map(
                                    &batch,
                                    &angles,
                                    parallelism,
                                    |_, _, assembly| assembly.is_full(),
                                );
                                assert!(results.iter().all(|full| *full));
                            }
                            _ => {
                                let parallelism = if threads == 1 {
                                    Parallelism::Sequential
                                } else {
                                    Parallelism::Rayon
                                };
                                let results = gradient_batch(
                                    &batch,
                                    &angles,
                                    parallelism,
                                    |index, paths: &Trajectories, adjoint: &mut Adjoint| {
                                        let target = batch.items[index].linkage.target();
                                        let (x, y) = paths.path(target);
                                        let (gx, gy) = adjoint.joint_mut(target);
                                        let mut value = 0.0;
                                        for t in 0..x.len() {
                                            value += x[t] * x[t] + y[t] * y[t];
                                            gx[t] = 2.0 * x[t];
                                            gy[t] = 2.0 * y[t];
                                        }
                                        value
                                    },
                                );
                                assert!(results.iter().all(Option::is_some));
                            }
                        })
                    });
                    let solves_per_s = (solves_per_pass * steps) as f64 / seconds_per_pass;
                    let parameters = |extra: serde_json::Value| {
                        crate::merged(
                            json!({
                                "mode": mode, "joints": joints, "steps": steps, "threads": threads,
                                "batch": BATCH,
                            }),
                            extra,
                        )
                    };
                    reporter.emit(Record {
                        bench: "simulate",
                        metric: "joint_solves_per_s_per_core",
                        value: solves_per_s / threads as f64,
                        unit: "1/s",
                        parameters: parameters(json!({})),
                    })?;
                    reporter.emit(Record {
                        bench: "simulate",
                        metric: "mechanism_steps_per_s",
                        value: (BATCH * steps) as f64 / seconds_per_pass,
                        unit: "1/s",
                        parameters: parameters(json!({})),
                    })?;
                }
            }
        }
    }
    Ok(())
}

/// Runs `pass` repeatedly for at least `budget` (after one warm-up) and returns the mean
/// seconds per pass.
fn time_passes(budget: Duration, mut pass: impl FnMut()) -> f64 {
    pass();
    let start = Instant::now();
    let mut passes = 0u32;
    while passes < 3 || start.elapsed() < budget {
        pass();
        passes += 1;
    }
    start.elapsed().as_secs_f64() / f64::from(passes)
}
