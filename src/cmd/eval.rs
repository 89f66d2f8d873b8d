//! `linksmith eval`: synthesis on every curve of a benchmark suite, paper-style table.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_app::eval::{
    CurveOutcome, EvalEvent, EvalOptions, Suite, SweepSummary, evaluate, load_suite,
    merge_eval_files,
};
use linksmith_atlas::ShardSpec;

use crate::progress::Bars;
use crate::progress::open_atlas;
use crate::util::{cancel_flag, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// A directory of curve files (e.g. micp8: scored at original scale), an alphabet JSON
    /// (`{"letters": [...], "curves": {...}}`: scored normalised), or `atlas-test` (the held-out
    /// test subset of the atlas: scored normalised, retrieval restricted to other splits).
    #[arg(long, required_unless_present = "merge")]
    suite: Option<String>,
    /// Evaluate only shard I of N (1-based) of the suite's curves, a contiguous share; the
    /// JSON lines of all N shards join with `eval --merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<ShardSpec>,
    /// Join the `--json` output files of the shards of one evaluation (any order) and print
    /// every curve's line in suite order and each sweep's summary, as one run over the whole
    /// suite prints them (only the seconds differ).
    #[arg(long, num_args = 1.., value_name = "FILE", conflicts_with_all = ["suite", "shard", "report"])]
    merge: Vec<linksmith_app::Location>,
    /// Runs per curve (the best is kept; the paper's protocol is 5). Runs after the first
    /// jitter the starting mechanisms with seeds 1, 2, ...
    #[arg(long, default_value_t = 1)]
    runs: usize,
    /// Curves of the atlas test subset (with `--suite atlas-test`).
    #[arg(long, default_value_t = 200)]
    atlas_curves: usize,
    /// Only the first N curves of the suite.
    #[arg(long)]
    limit: Option<usize>,
    /// Atlas directory (default: the cached default atlas).
    #[arg(long)]
    atlas: Option<PathBuf>,
    /// Mechanisms in the default atlas when it has to be built.
    #[arg(long, default_value_t = linksmith_app::atlas::DEFAULT_ATLAS_SIZE)]
    atlas_size: usize,
    #[command(flatten)]
    knobs: crate::cmd::knobs::Knobs,
    /// JSON lines: one per curve, then a summary (per `--max-joints` limit when several).
    #[arg(long)]
    json: bool,
    /// Write a self-contained HTML report (per-curve table, grid of targets with the best
    /// traced path over each, error versus maximum joint count with several `--max-joints`).
    #[arg(long)]
    report: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !args.merge.is_empty() {
        return run_merge(&args);
    }
    let options = EvalOptions {
        synthesis: args.knobs.options(),
        runs: args.runs,
        max_joints: args.knobs.max_joints.iter().map(|&n| Some(n)).collect(),
    };
    options.validate()?;
    let retrievers = args.knobs.retrievers(args.atlas.is_none())?;
    let atlas = open_atlas(args.atlas.as_deref(), args.atlas_size)?;
    let spec = args.suite.as_deref().unwrap_or_default();
    let mut suite = load_suite(spec, &atlas, args.atlas_curves, args.limit)?;
    if let Some(shard) = args.shard {
        suite.shard(shard)?;
    }
    let limits = options.limits();
    let sweeping = limits.len() > 1;
    let bars = Bars::default();
    let mut header_for: Option<Option<usize>> = None;
    let mut print = |event: EvalEvent<'_>| -> anyhow::Result<()> {
        bars.suspend(|| match event {
            EvalEvent::Curve(outcome) => {
                print_curve(&args, &suite, outcome, sweeping, &mut header_for)
            }
            EvalEvent::Sweep(summary) => print_summary(&args, &suite, summary),
        })
    };
    let sweeps = evaluate(
        &suite,
        &atlas,
        &retrievers,
        &options,
        &mut print,
        &|event| bars.draw(event),
        cancel_flag(),
    );
    bars.finish();
    let sweeps = sweeps?;

    if let Some(path) = &args.report {
        let report = linksmith_app::report::eval_report(&suite, &sweeps, &options, spec, &atlas);
        let html = linksmith_viz::render_eval_report(&report);
        crate::util::write_atomic(path, html.as_bytes())
            .with_context(|| format!("cannot write the report {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// One sweep's summary line.
fn print_summary(args: &Args, suite: &Suite, summary: &SweepSummary) -> anyhow::Result<()> {
    if args.json {
        print_json(&summary.json_line(&suite.name))
    } else {
        outln!("{}", summary.text_line(&suite.name, Some(suite.normalised)))
    }
}

/// One curve's line (a table row, or a JSON line), with the table header before the first
/// row of each joint limit.
fn print_curve(
    args: &Args,
    suite: &Suite,
    outcome: &CurveOutcome,
    sweeping: bool,
    header_for: &mut Option<Option<usize>>,
) -> anyhow::Result<()> {
    for failure in &outcome.failures {
        eprintln!("{}: {failure}", outcome.curve);
    }
    if !args.json && *header_for != Some(outcome.max_joints) {
        *header_for = Some(outcome.max_joints);
        if sweeping {
            outln!(
                "max joints {}",
                outcome
                    .max_joints
                    .map_or_else(|| "any".into(), |n| n.to_string())
            )?;
        }
        outln!("{}", CurveOutcome::TABLE_HEADER)?;
    }
    if let Some(line) = outcome.failed_json_line(suite) {
        eprintln!("{}: no solution", outcome.curve);
        if args.json {
            print_json(&line)?;
        }
    } else if args.json {
        print_json(&outcome.json_line(suite, args.knobs.front))?;
    } else {
        outln!("{}", outcome.text_row(suite))?;
    }
    Ok(())
}

/// `eval --merge`: the shards' lines joined (see [`merge_eval_lines`]).
fn run_merge(args: &Args) -> anyhow::Result<()> {
    for sweep in merge_eval_files(&args.merge)? {
        let summary = sweep.summary.json_line(&sweep.suite);
        if args.json {
            for line in &sweep.curves {
                print_json(line)?;
            }
            print_json(&summary)?;
        } else {
            outln!("{}", sweep.summary.text_line(&sweep.suite, None))?;
        }
    }
    Ok(())
}
