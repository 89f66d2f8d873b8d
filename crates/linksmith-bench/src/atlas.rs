//! `linksmith bench atlas`: valid mechanisms per second of the atlas generator (default joint
//! range 8..20, all threads of the pool), end to end: generation, the 2000-step full-turn
//! check, curve processing, duplicate removal and writing the shards to a temporary
//! directory. Also the disk size per mechanism, the projected time and size of a
//! 1,000,000-mechanism atlas, the acceptance rate per joint count, and how fast a compact
//! atlas recomputes curves (what its readers pay instead of storing them).

use std::sync::atomic::AtomicBool;

use std::time::Instant;

use linksmith_atlas::{Atlas, GenerateOptions, generate};
use serde_json::json;

use crate::{Record, Reporter};

pub(crate) fn run(reporter: &Reporter, quick: bool) -> anyhow::Result<()> {
    let count = if quick { 3_000 } else { 200_000 };
    let threads = rayon::current_num_threads();
    let dir = std::env::temp_dir().join(format!("linksmith-bench-atlas-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let options = GenerateOptions {
        count,
        seed: 1,
        ..GenerateOptions::default()
    };
    let cpu_before = process_cpu_seconds();
    let result = generate(&dir, &options, &|_| {}, &AtomicBool::new(false));
    let cpu = process_cpu_seconds()
        .zip(cpu_before)
        .map(|(after, before)| after - before);
    let recompute = result
        .as_ref()
        .ok()
        .map(|_| curve_recompute_rate(&dir, quick));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = result?;
    let joints = format!("{}..{}", options.joints.start(), options.joints.end());
    let layout = options.layout;
    let parameters = |extra: serde_json::Value| {
        crate::merged(
            json!({"threads": threads, "joints": joints, "count": count, "layout": layout}),
            extra,
        )
    };
    if let Some(rate) = recompute.transpose()? {
        reporter.emit(Record {
            bench: "atlas",
            metric: "curve_recomputes_per_s_per_core",
            value: rate.0,
            unit: "1/s",
            parameters: parameters(json!({"curves": rate.1, "threads": 1})),
        })?;
    }
    let total = summary.statistics.generator_total();
    reporter.emit(Record {
        bench: "atlas",
        metric: "valid_mechanisms_per_s",
        value: summary.mechanisms_per_s,
        unit: "1/s",
        parameters: parameters(json!({
            "seconds": summary.seconds,
            "acceptance_rate": total.acceptance_rate(),
            "duplicates": total.duplicates,
        })),
    })?;
    // CPU time is robust to other processes competing for the cores (a shared machine):
    // mechanisms per CPU-second times the thread count is the throughput on idle cores.
    if let Some(cpu) = cpu.filter(|c| *c > 0.0) {
        reporter.emit(Record {
            bench: "atlas",
            metric: "valid_mechanisms_per_cpu_s",
            value: summary.count as f64 / cpu,
            unit: "1/s",
            parameters: parameters(json!({"cpu_seconds": cpu})),
        })?;
    }
    let bytes_per_mechanism = summary.bytes as f64 / summary.count as f64;
    reporter.emit(Record {
        bench: "atlas",
        metric: "bytes_per_mechanism",
        value: bytes_per_mechanism,
        unit: "B",
        parameters: parameters(json!({})),
    })?;
    reporter.emit(Record {
        bench: "atlas",
        metric: "projected_1m_seconds",
        value: 1e6 / summary.mechanisms_per_s,
        unit: "s",
        parameters: parameters(json!({})),
    })?;
    reporter.emit(Record {
        bench: "atlas",
        metric: "projected_1m_bytes",
        value: 1e6 * bytes_per_mechanism,
        unit: "B",
        parameters: parameters(json!({})),
    })?;
    for (&n, stats) in &summary.statistics.generator {
        reporter.emit(Record {
            bench: "atlas",
            metric: "acceptance_rate",
            value: stats.acceptance_rate(),
            unit: "1",
            parameters: parameters(json!({
                "n": n,
                "accepted": stats.accepted,
                "position_sets": stats.position_sets,
            })),
        })?;
    }
    Ok(())
}

/// Curves a compact atlas recomputes per second on one thread (`Atlas::curve`: the row's
/// mechanism, the 2000-step simulation, the resampling), and how many were timed.
fn curve_recompute_rate(dir: &std::path::Path, quick: bool) -> anyhow::Result<(f64, usize)> {
    let atlas = Atlas::open(dir)?;
    let curves = atlas.len().min(if quick { 500 } else { 20_000 });
    let started = Instant::now();
    let mut checksum = 0.0f32;
    for index in 0..curves {
        checksum += atlas.try_curve(index)?[0][0];
    }
    let seconds = started.elapsed().as_secs_f64();
    std::hint::black_box(checksum);
    Ok((curves as f64 / seconds.max(1e-9), curves))
}

/// User + system CPU time of this process (Linux `/proc/self/stat`, 100 ticks per second).
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after_name = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = after_name.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}
