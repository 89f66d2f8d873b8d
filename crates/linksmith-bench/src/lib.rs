//! LinkSmith's benchmarks: each measures one part of the pipeline and emits its figures as
//! [`Record`]s, the JSON lines of the benchmark contract
//! `{"bench": NAME, "metric": .., "value": .., "unit": .., ...parameters}`. Front ends decide
//! how to print them (`linksmith bench NAME [--json]`).
//!
//! Speed is measured here, never in timed tests; run it from a `--release` build.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

#[cfg(feature = "ann")]
mod ann;
mod atlas;
mod metrics;
mod retrieval;
mod simulate;

/// The benchmarks, by the name `linksmith bench` takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchName {
    /// Batch simulator: forward and forward+gradient joint solves per second.
    Simulate,
    /// Curve metrics: ordered distance over all shifts and Chamfer distance, FFT vs brute force.
    Metrics,
    /// Atlas generation: valid mechanisms per second.
    Atlas,
    /// Learned retrieval: query latency (1M, 10M), index build time, recall vs exact.
    Retrieval,
    /// The ANN index (the `ann` feature): recall@k against the exact scan, query latency of
    /// both, build time, bytes per mechanism.
    Ann,
}

impl BenchName {
    /// Every benchmark with its name and a line saying what it measures.
    pub const ALL: [(BenchName, &'static str, &'static str); 5] = [
        (
            BenchName::Simulate,
            "simulate",
            "batch simulator: forward and forward+gradient joint solves per second",
        ),
        (
            BenchName::Metrics,
            "metrics",
            "curve metrics: ordered distance over all shifts and Chamfer distance, FFT vs brute force",
        ),
        (
            BenchName::Atlas,
            "atlas",
            "atlas generation: valid mechanisms per second",
        ),
        (
            BenchName::Retrieval,
            "retrieval",
            "learned retrieval: query latency (1M, 10M), index build time, recall vs exact",
        ),
        (
            BenchName::Ann,
            "ann",
            "ANN index (feature `ann`): recall@k vs the exact scan, query latency of both, build time, bytes per mechanism",
        ),
    ];

    /// The name `linksmith bench` takes.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(bench, _, _)| *bench == self)
            .map(|(_, name, _)| *name)
            .unwrap_or_default()
    }
}

impl std::str::FromStr for BenchName {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        Self::ALL
            .iter()
            .find(|(_, name, _)| *name == text)
            .map(|(bench, _, _)| *bench)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|(_, name, _)| *name).collect();
                format!("no benchmark {text:?} (one of {})", names.join(", "))
            })
    }
}

/// What a benchmark run may be told; each benchmark reads the fields it needs.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Shorter runs (fewer repetitions, smaller sizes), for smoke tests.
    pub quick: bool,
    /// retrieval: atlas for the index build and recall figures (default: the default atlas).
    pub atlas: Option<PathBuf>,
    /// retrieval: model directory (default: the built-in model).
    pub model: Option<PathBuf>,
    /// retrieval: what the learned index embeds.
    pub source: linksmith_learn::IndexSource,
    /// retrieval: atlas test-subset curves for the recall figures.
    pub test_curves: usize,
    /// retrieval: also measure the exact retriever's recall (about 1 s per query).
    pub exact: bool,
    /// ann: the embedding index (default: the atlas's, for the model and source).
    pub index: Option<PathBuf>,
    /// ann: directory of the ANN files, built there when missing (default: the index's).
    pub ann_dir: Option<PathBuf>,
    /// ann: settings of a build (when the files are missing).
    pub ann: linksmith_learn::ann::AnnOptions,
    /// ann: candidate list sizes to measure (empty: the build's).
    pub expansion_search: Vec<usize>,
    /// ann: the k of recall@k and of the timed searches.
    pub top_k: Vec<usize>,
    /// ann: only rows of mechanisms with at most this many joints (the eligibility filter).
    pub max_joints: Option<usize>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            quick: false,
            atlas: None,
            model: None,
            source: linksmith_learn::IndexSource::Curve,
            test_curves: 100,
            exact: true,
            index: None,
            ann_dir: None,
            ann: linksmith_learn::ann::AnnOptions::default(),
            expansion_search: Vec::new(),
            top_k: vec![10, 1500],
            max_joints: None,
        }
    }
}

/// One benchmark figure. `parameters` are flattened into the JSON line.
#[derive(Debug, Clone, Serialize)]
pub struct Record {
    pub bench: &'static str,
    pub metric: &'static str,
    pub value: f64,
    pub unit: &'static str,
    #[serde(flatten)]
    pub parameters: serde_json::Map<String, serde_json::Value>,
}

/// A record's parameters: the JSON objects `base` and `extra` merged (`extra` wins).
pub(crate) fn merged(
    base: serde_json::Value,
    extra: serde_json::Value,
) -> serde_json::Map<String, serde_json::Value> {
    let mut map = match base {
        serde_json::Value::Object(map) => map,
        _ => serde_json::Map::new(),
    };
    if let serde_json::Value::Object(extra) = extra {
        map.extend(extra);
    }
    map
}

/// Hands each record to the caller as soon as it is measured (a long benchmark shows its
/// figures as it goes); an error from the caller (a closed pipe) stops the run.
pub(crate) struct Reporter<'a> {
    emit: &'a dyn Fn(Record) -> anyhow::Result<()>,
}

impl Reporter<'_> {
    pub(crate) fn emit(&self, record: Record) -> anyhow::Result<()> {
        (self.emit)(record)
    }
}

/// Runs one benchmark, handing every figure to `emit`. `progress` gets the notes and stages
/// of preparatory work (building an embedding index); `cancel` stops that work.
pub fn run(
    bench: BenchName,
    options: &BenchOptions,
    emit: &dyn Fn(Record) -> anyhow::Result<()>,
    progress: &(dyn Fn(linksmith_app::Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<()> {
    let reporter = Reporter { emit };
    match bench {
        BenchName::Simulate => simulate::run(&reporter, options.quick),
        BenchName::Metrics => metrics::run(&reporter, options.quick),
        BenchName::Atlas => atlas::run(&reporter, options.quick),
        BenchName::Retrieval => retrieval::run(&reporter, options, progress, cancel),
        #[cfg(feature = "ann")]
        BenchName::Ann => ann::run(&reporter, options, progress, cancel),
        #[cfg(not(feature = "ann"))]
        BenchName::Ann => {
            linksmith_app::retrievers::require_ann()?;
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for (bench, name, _) in BenchName::ALL {
            assert_eq!(name.parse::<BenchName>(), Ok(bench));
            assert_eq!(bench.name(), name);
        }
        assert!(
            "simulator"
                .parse::<BenchName>()
                .unwrap_err()
                .contains("simulate")
        );
    }

    #[test]
    fn extra_parameters_join_and_override_the_base() {
        let map = merged(
            serde_json::json!({"threads": 2, "joints": "8..20"}),
            serde_json::json!({"threads": 1, "cpu_seconds": 3.5}),
        );
        assert_eq!(
            serde_json::Value::Object(map),
            serde_json::json!({"threads": 1, "joints": "8..20", "cpu_seconds": 3.5})
        );
    }

    #[test]
    fn records_print_as_the_contract_says() {
        let mut parameters = serde_json::Map::new();
        parameters.insert("threads".into(), 2.into());
        let record = Record {
            bench: "metrics",
            metric: "chamfer_per_s",
            value: 1.5,
            unit: "1/s",
            parameters,
        };
        let line: serde_json::Value = serde_json::to_value(&record).unwrap();
        assert_eq!(
            line,
            serde_json::json!({"bench": "metrics", "metric": "chamfer_per_s", "value": 1.5,
                "unit": "1/s", "threads": 2})
        );
    }
}
