//! `linksmith synth`: design mechanisms that trace a target curve.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_app::{DesignOptions, TargetFile, TargetSpec, read_target, write_atomic};

use crate::progress::{Bars, open_atlas};
use crate::util::{cancel_flag, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// Target curve: CSV (x,y), JSON ([[x,y],...] or {"points": ...}) or an SVG document
    /// (transforms applied; paths, polylines, polygons, ellipses, circles, rects).
    #[arg(help_heading = "Target", long)]
    pub target: PathBuf,
    /// SVG targets: the element with this id (default: the first path drawn).
    #[arg(help_heading = "Target", long, value_name = "ID")]
    pub path_id: Option<String>,
    /// Atlas directory (default: the cached default atlas, built on first use).
    #[arg(help_heading = "Atlas and retrieval", long)]
    pub atlas: Option<PathBuf>,
    /// Mechanisms in the default atlas when it has to be built.
    #[arg(
        help_heading = "Atlas and retrieval",
        long,
        default_value_t = linksmith_app::atlas::DEFAULT_ATLAS_SIZE
    )]
    pub atlas_size: usize,
    /// Output directory for pictures and mechanism files
    /// (default ./linksmith-out/<target name>/).
    #[arg(help_heading = "Output", long)]
    pub out: Option<PathBuf>,
    /// Print the solutions as JSON on stdout.
    #[arg(help_heading = "Output", long)]
    pub json: bool,
    /// Treat the target as an open stroke (default: detected from the gap between its ends).
    #[arg(help_heading = "Target", long, conflicts_with = "closed")]
    pub open: bool,
    /// Treat the target as a closed loop.
    #[arg(help_heading = "Target", long)]
    pub closed: bool,
    /// Distinct solutions to return [default: 5].
    #[arg(help_heading = "Output", long)]
    pub solutions: Option<usize>,
    /// Harmonics kept when smoothing the retrieval query (0: no smoothing).
    #[arg(help_heading = "Target", long, default_value_t = linksmith_curve::preprocess::DEFAULT_HARMONICS)]
    pub harmonics: usize,
    /// Write a self-contained HTML report of the run (target, candidates, objective
    /// histories, animated solutions, settings and timings) to this file.
    #[arg(help_heading = "Output", long)]
    pub report: Option<PathBuf>,
    /// Return only solutions that can be built from flat bars in layers: solutions are
    /// checked best first (final optimised positions) and the best buildable ones kept.
    #[arg(help_heading = "Constraints", long)]
    pub manufacturable: bool,
    /// With `--manufacturable` (implied): only solutions needing at most this many layers.
    #[arg(help_heading = "Constraints", long)]
    pub max_layers: Option<usize>,
    /// Units of the target's coordinates (mm, cm, m, in, ...), written into every solution
    /// (`"units"`) and used by `linksmith build` [default: an SVG document's own (its width
    /// in mm, in, ...), else unitless].
    #[arg(help_heading = "Target", long)]
    pub units: Option<String>,
    #[command(flatten)]
    pub knobs: crate::cmd::knobs::Knobs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.knobs.max_joints.len() <= 1,
        "synth takes --max-joints at most once (several limits are for `linksmith eval`)"
    );
    let spec = TargetSpec {
        path_id: args.path_id.clone(),
        closed: crate::util::closed_flag(args.open, args.closed),
        harmonics: args.harmonics,
        units: args.units.clone(),
    };
    let TargetFile {
        target,
        units,
        units_from_document,
    } = read_target(&args.target, &spec)?;
    if units_from_document && let Some(units) = &units {
        eprintln!("note: units {units} from the SVG document's size");
    }
    let mut synthesis = args.knobs.options();
    if let Some(solutions) = args.solutions {
        synthesis.solutions = solutions;
    }
    synthesis.units = units;
    let options = DesignOptions {
        synthesis,
        manufacturable: args.manufacturable,
        max_layers: args.max_layers,
    };
    options.validate()?;
    let retrievers = args.knobs.retrievers(args.atlas.is_none())?;
    let atlas = open_atlas(args.atlas.as_deref(), args.atlas_size)?;
    let bars = Bars::default();
    let design = linksmith_app::design(
        &target,
        &atlas,
        &retrievers,
        &options,
        &|event| bars.draw(event),
        cancel_flag(),
    );
    bars.finish();
    let design = design?;

    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("linksmith-out").join(&target.name));
    linksmith_app::outputs::write_outputs(&out_dir, &target, &design.result)?;

    if let Some(path) = &args.report {
        let report = linksmith_app::report::synthesis_report(&target, &design, args.harmonics);
        let html = linksmith_viz::render_synthesis_report(&report);
        write_atomic(path, html.as_bytes())
            .with_context(|| format!("cannot write the report {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }

    if args.json {
        print_json(&design.to_json())?;
    } else {
        out!(
            "{}",
            linksmith_app::report::synthesis_table(&target, &design)
        )?;
    }
    eprintln!("wrote {}", out_dir.display());
    Ok(())
}
