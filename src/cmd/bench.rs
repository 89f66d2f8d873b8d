//! `linksmith bench NAME`: runs a benchmark of `linksmith-bench` and prints its records, as
//! JSON lines (the benchmark contract) with `--json`, else one readable line each.

use linksmith_bench::{BenchName, BenchOptions, Record};

use crate::progress::Bars;
use crate::util::{cancel_flag, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// Which benchmark to run: simulate, metrics, atlas, retrieval or ann.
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
    /// retrieval, ann: atlas for the index build and recall figures (default: the default
    /// atlas).
    #[arg(long)]
    atlas: Option<std::path::PathBuf>,
    /// retrieval, ann: model directory (default: the built-in model).
    #[arg(long)]
    model: Option<std::path::PathBuf>,
    /// retrieval: what the learned index embeds (mechanism or curve).
    #[arg(long, default_value = "curve")]
    source: linksmith_learn::IndexSource,
    /// retrieval, ann: atlas test-subset curves for the recall figures (ann: each as a full
    /// and a partial query).
    #[arg(long, default_value_t = 100)]
    test_curves: usize,
    /// retrieval: skip the exact retriever's recall figures (about 1 s per query).
    #[arg(long)]
    no_exact: bool,
    /// ann: the embedding index (default: the atlas's, for --model and --source).
    #[arg(long)]
    index: Option<std::path::PathBuf>,
    /// ann: directory of the ANN files, built there when missing (default: the index's).
    #[arg(long)]
    ann_dir: Option<std::path::PathBuf>,
    /// ann: graph neighbours per node, for a build.
    #[arg(long, default_value_t = linksmith_learn::ann::AnnOptions::default().connectivity)]
    connectivity: usize,
    /// ann: candidate list size while adding rows, for a build.
    #[arg(long, default_value_t = linksmith_learn::ann::AnnOptions::default().expansion_add)]
    expansion_add: usize,
    /// ann: candidate list sizes of searches to measure, comma-separated (default: the
    /// build's); a search looks at no fewer than k.
    #[arg(long, value_delimiter = ',')]
    expansion_search: Vec<usize>,
    /// ann: storage of the graph's vectors, for a build (f32, f16 or i8).
    #[arg(long, default_value = "f16")]
    ann_quantization: linksmith_learn::ann::AnnQuantization,
    /// ann: k of recall@k and of the timed searches, comma-separated (1500: what `synth`
    /// retrieves by default).
    #[arg(long, value_delimiter = ',', default_value = "10,1500")]
    top_k: Vec<usize>,
    /// ann: only mechanisms with at most this many joints are eligible (a filtered search).
    #[arg(long)]
    max_joints: Option<usize>,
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
        index: args.index,
        ann_dir: args.ann_dir,
        ann: linksmith_learn::ann::AnnOptions {
            connectivity: args.connectivity,
            expansion_add: args.expansion_add,
            expansion_search: args
                .expansion_search
                .first()
                .copied()
                .unwrap_or(linksmith_learn::ann::AnnOptions::default().expansion_search),
            quantization: args.ann_quantization,
            threads: 0,
        },
        expansion_search: args.expansion_search,
        top_k: args.top_k,
        max_joints: args.max_joints,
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
