//! `linksmith bench NAME`: runs a benchmark of `linksmith-bench` and prints its records, as
//! JSON lines (the benchmark contract) with `--json`, else one readable line each.

use linksmith_bench::{BenchName, BenchOptions, Record};

use crate::progress::Bars;
use crate::util::{cancel_flag, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// Which benchmark to run: simulate, metrics, atlas or retrieval.
    #[arg(value_parser = clap::builder::PossibleValuesParser::new(
        BenchName::ALL.map(|(_, name, help)| clap::builder::PossibleValue::new(name).help(help))
    ))]
    name: String,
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

pub fn run(args: Args) -> anyhow::Result<()> {
    let bench: BenchName = args.name.parse().map_err(anyhow::Error::msg)?;
    let options = BenchOptions {
        quick: args.quick,
        atlas: args.atlas,
        model: args.model,
        source: args.source,
        test_curves: args.test_curves,
        exact: !args.no_exact,
    };
    let bars = Bars::default();
    let json = args.json;
    let emit = |record: Record| bars.suspend(|| print_record(&record, json));
    linksmith_bench::run(bench, &options, &emit, &|e| bars.draw(e), cancel_flag())
}

fn print_record(record: &Record, json: bool) -> anyhow::Result<()> {
    if json {
        return print_json(record);
    }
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
    )
}
