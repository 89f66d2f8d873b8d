//! `linksmith bench NAME`: benchmarks printing JSON lines
//! `{"bench": NAME, "metric": .., "value": .., "unit": .., ...parameters}`.

use serde::Serialize;

mod atlas;
mod metrics;
mod retrieval;
mod simulate;

#[derive(clap::Args)]
pub struct Args {
    /// Which benchmark to run.
    #[arg(value_enum)]
    name: BenchName,
    /// Print JSON lines (the benchmark contract) instead of a table.
    #[arg(long)]
    json: bool,
    /// Shorter runs (fewer repetitions), for smoke tests.
    #[arg(long)]
    quick: bool,
    /// retrieval: atlas for the index build and recall figures (default: the default atlas).
    #[arg(long)]
    atlas: Option<std::path::PathBuf>,
    /// retrieval: model directory (default: the built-in model).
    #[arg(long)]
    model: Option<std::path::PathBuf>,
    /// retrieval: what the learned index embeds (mechanism or curve).
    #[arg(long, default_value = "curve")]
    source: linksmith_learn::IndexSource,
    /// retrieval: atlas test-subset curves for the recall figures.
    #[arg(long, default_value_t = 100)]
    test_curves: usize,
    /// retrieval: skip the exact retriever's recall figures (about 1 s per query).
    #[arg(long)]
    no_exact: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum BenchName {
    /// Batch simulator: forward and forward+gradient joint solves per second.
    Simulate,
    /// Curve metrics: ordered distance over all shifts and Chamfer distance, FFT vs brute force.
    Metrics,
    /// Atlas generation: valid mechanisms per second.
    Atlas,
    /// Learned retrieval: query latency (1M, 10M), index build time, recall vs exact.
    Retrieval,
}

/// One benchmark figure. `parameters` are flattened into the JSON line.
#[derive(Serialize)]
pub struct Record {
    pub bench: &'static str,
    pub metric: &'static str,
    pub value: f64,
    pub unit: &'static str,
    #[serde(flatten)]
    pub parameters: serde_json::Map<String, serde_json::Value>,
}

/// Prints records as they are measured, either as JSON lines or as a readable line.
pub struct Reporter {
    json: bool,
}

impl Reporter {
    pub fn emit(&self, record: Record) -> anyhow::Result<()> {
        if self.json {
            crate::util::print_json(&record)
        } else {
            let parameters: Vec<String> = record
                .parameters
                .iter()
                .map(|(key, value)| format!("{key}={value}"))
                .collect();
            outln!(
                "{:<10} {:<34} {:>14.4e} {:<12} {}",
                record.bench,
                record.metric,
                record.value,
                record.unit,
                parameters.join(" ")
            )?;
            Ok(())
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let reporter = Reporter { json: args.json };
    match args.name {
        BenchName::Simulate => simulate::run(&reporter, args.quick),
        BenchName::Metrics => metrics::run(&reporter, args.quick),
        BenchName::Atlas => atlas::run(&reporter, args.quick),
        BenchName::Retrieval => retrieval::run(
            &reporter,
            &retrieval::RetrievalBench {
                atlas: args.atlas.as_deref(),
                model: args.model.as_deref(),
                source: args.source,
                test_curves: args.test_curves,
                quick: args.quick,
                exact: !args.no_exact,
            },
        ),
    }
}
