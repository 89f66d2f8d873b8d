//! `linksmith bench atlas`: valid mechanisms per second of the atlas generator (default joint
//! range 8..20, all threads of the pool), end to end: generation, the 2000-step full-turn
//! check, curve processing, duplicate removal and writing the shards to a temporary
//! directory. Also the disk size per mechanism, the projected time and size of a
//! 1,000,000-mechanism atlas, and the acceptance rate per joint count.

use std::sync::atomic::AtomicBool;

use linksmith_atlas::{GenerateOptions, generate};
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
    let _ = std::fs::remove_dir_all(&dir);
    let summary = result?;
    let joints = format!("{}..{}", options.joints.start(), options.joints.end());
    let parameters = |extra: serde_json::Value| {
        crate::merged(
            json!({"threads": threads, "joints": joints, "count": count}),
            extra,
        )
    };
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

/// User + system CPU time of this process (Linux `/proc/self/stat`, 100 ticks per second).
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after_name = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = after_name.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}
