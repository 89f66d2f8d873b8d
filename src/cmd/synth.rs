//! `linksmith synth`: design mechanisms that trace a target curve.

use std::path::{Path, PathBuf};

use anyhow::Context;
use linksmith_app::retrievers::{Mode, Retrievers};
use linksmith_app::{DesignOptions, LayerInfo, write_atomic};
use linksmith_atlas::Atlas;
use linksmith_synth::{SynthesisOptions, SynthesisResult, Target, class_name};

use crate::progress::Bars;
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
        default_value_t = 1_000_000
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
    pub knobs: Knobs,
}

/// The pipeline's knobs, shared by `synth` and `eval`; unset ones keep the library defaults
/// (`SynthesisOptions::default()`, or `::reference()` with `--preset reference`).
#[derive(clap::Args, Clone, Debug)]
pub struct Knobs {
    /// `default` (deeper refinement, the benchmark-winning settings) or `reference` (the
    /// LInK reference's schedule: keep 30, 150 iterations, OD weight 0.25, plain Chamfer).
    #[arg(help_heading = "Effort", long, default_value = "default", value_parser = ["default", "reference"])]
    pub preset: String,
    /// Only mechanisms with at most this many joints: 5 is a four-bar with a coupler point,
    /// 7 a six-bar, 9 an eight-bar (each extra dyad adds two joints). `eval` accepts it several times (`--max-joints 7 --max-joints 11`) and
    /// runs the suite once per limit.
    #[arg(help_heading = "Constraints", long, action = clap::ArgAction::Append)]
    pub max_joints: Vec<usize>,
    /// Candidates taken from retrieval [default: 1500].
    #[arg(help_heading = "Effort", long)]
    pub retrieve: Option<usize>,
    /// Candidates kept after re-ranking; all get stage-1 refinement [default: 300].
    #[arg(help_heading = "Effort", long)]
    pub rerank: Option<usize>,
    /// BFGS iterations in stage 1 [default: 10].
    #[arg(help_heading = "Effort", long)]
    pub stage1_iterations: Option<usize>,
    /// Crank samples in stage 1 [default: 200].
    #[arg(help_heading = "Effort", long)]
    pub stage1_steps: Option<usize>,
    /// Candidates kept for stage 2 [default: 60; reference 30].
    #[arg(help_heading = "Effort", long)]
    pub keep: Option<usize>,
    /// BFGS iterations in stage 2 [default: 500; reference 150].
    #[arg(help_heading = "Effort", long)]
    pub stage2_iterations: Option<usize>,
    /// Crank samples in stage 2; the final check always uses 2000 [default: 2000].
    #[arg(help_heading = "Effort", long)]
    pub stage2_steps: Option<usize>,
    /// Weight of the ordered distance in the objective [default: 5; reference 0.25].
    #[arg(help_heading = "Effort", long)]
    pub od_weight: Option<f64>,
    /// Chamfer smoothing of the objective, working frame [default: 0.003; reference 0].
    #[arg(help_heading = "Effort", long)]
    pub chamfer_smoothing: Option<f64>,
    /// Do not use mirror images of atlas mechanisms.
    #[arg(help_heading = "Atlas and retrieval", long)]
    pub no_mirror: bool,
    /// Retrieval: `exact` (FFT ordered distance over the whole atlas), `learned` (the
    /// contrastive model's embedding index) or `auto` (exact for closed targets, learned
    /// for open ones).
    #[arg(help_heading = "Atlas and retrieval", long, default_value = "auto")]
    pub retriever: Mode,
    /// Model directory for the learned retriever (default: the model built into linksmith).
    #[arg(help_heading = "Atlas and retrieval", long)]
    pub model: Option<PathBuf>,
    /// Embedding index of the learned retriever (default: inside the atlas directory, built
    /// on first use for the default atlas; `linksmith index` builds one for another atlas).
    #[arg(help_heading = "Atlas and retrieval", long)]
    pub index: Option<PathBuf>,
    /// 0: start from the retrieved mechanisms as they are; other values jitter the starts
    /// (deterministically), to explore other local optima.
    #[arg(help_heading = "Effort", long, default_value_t = 0)]
    pub seed: u64,
    /// Smallest transmission angle in degrees (0..60) that any dyad may reach anywhere in the
    /// motion (0 = collinear links, a dead centre); every solution is certified to turn
    /// through its whole range in any case [default: 10].
    #[arg(help_heading = "Constraints", long, value_name = "DEG")]
    pub min_transmission: Option<f64>,
    /// Largest extent: the box holding every joint over the whole motion has a diagonal at
    /// most K times the target's box diagonal [default: 5].
    #[arg(
        help_heading = "Constraints",
        long,
        value_name = "K",
        conflicts_with = "no_max_extent"
    )]
    pub max_extent: Option<f64>,
    /// No limit on the extent.
    #[arg(help_heading = "Constraints", long)]
    pub no_max_extent: bool,
    /// Every fixed pivot inside this box, in the target's units: `x0,y0,x1,y1`.
    #[arg(help_heading = "Constraints", long, value_name = "X0,Y0,X1,Y1", value_parser = parse_box, allow_hyphen_values = true)]
    pub ground_box: Option<[f64; 4]>,
    /// No link shorter than this, in the target's units.
    #[arg(help_heading = "Constraints", long, value_name = "L")]
    pub min_link: Option<f64>,
    /// Also return the joints-versus-error front: the best verified solution at each joint
    /// count (best four-bar, six-bar, ...), from the same run.
    #[arg(help_heading = "Constraints", long)]
    pub front: bool,
}

/// `x0,y0,x1,y1` as four numbers.
fn parse_box(text: &str) -> Result<[f64; 4], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("expected four numbers x0,y0,x1,y1, got {text:?} ({e})"))?;
    <[f64; 4]>::try_from(values).map_err(|v| {
        format!(
            "expected four numbers x0,y0,x1,y1, got {} in {text:?}",
            v.len()
        )
    })
}

impl Knobs {
    /// The retrievers these flags select (`default_atlas`: no --atlas was given).
    pub fn retrievers(&self, default_atlas: bool) -> Retrievers {
        Retrievers::new(
            self.retriever,
            self.model.clone(),
            self.index.clone(),
            default_atlas,
        )
    }

    /// The options these flags describe.
    pub fn options(&self) -> SynthesisOptions {
        let base = if self.preset == "reference" {
            SynthesisOptions::reference()
        } else {
            SynthesisOptions::default()
        };
        SynthesisOptions {
            retrieve: self.retrieve.unwrap_or(base.retrieve),
            rerank: self.rerank.unwrap_or(base.rerank),
            stage1_iterations: self.stage1_iterations.unwrap_or(base.stage1_iterations),
            stage1_steps: self.stage1_steps.unwrap_or(base.stage1_steps),
            keep: self.keep.unwrap_or(base.keep),
            stage2_iterations: self.stage2_iterations.unwrap_or(base.stage2_iterations),
            stage2_steps: self.stage2_steps.unwrap_or(base.stage2_steps),
            max_joints: self.max_joints.first().copied(),
            allow_mirror: !self.no_mirror,
            od_weight: self.od_weight.unwrap_or(base.od_weight),
            chamfer_smoothing: self.chamfer_smoothing.unwrap_or(base.chamfer_smoothing),
            seed: self.seed,
            min_transmission_deg: self.min_transmission.unwrap_or(base.min_transmission_deg),
            max_extent: if self.no_max_extent {
                None
            } else {
                self.max_extent.or(base.max_extent)
            },
            ground_box: self.ground_box,
            min_link: self.min_link,
            front: self.front,
            ..base
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.knobs.max_joints.len() <= 1,
        "synth takes --max-joints at most once (several limits are for `linksmith eval`)"
    );
    let raw = linksmith_curve::read_curve_with(
        &args.target,
        &linksmith_curve::ReadOptions {
            svg_path_id: args.path_id.clone(),
        },
    )?;
    // An SVG document sized in mm (in, ...) says its units; --units overrides.
    let units = args.units.clone().or(raw.units.clone());
    if args.units.is_none()
        && let Some(units) = &units
    {
        eprintln!("note: units {units} from the SVG document's size");
    }
    let name = args
        .target
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "target".into());
    let closed = if args.open {
        Some(false)
    } else if args.closed {
        Some(true)
    } else {
        None
    };
    let target = Target::new(&name, raw.points, closed, args.harmonics)?;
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
    let atlas = open_atlas(args.atlas.as_deref(), args.atlas_size)?;
    let retrievers = args.knobs.retrievers(args.atlas.is_none());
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
        .unwrap_or_else(|| PathBuf::from("linksmith-out").join(&name));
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
        print_table(&target, &design.result, design.layers.as_deref())?;
    }
    eprintln!("wrote {}", out_dir.display());
    Ok(())
}

/// Opens `dir`, or the default atlas (building it on first use, with progress bars).
pub fn open_atlas(dir: Option<&Path>, size: usize) -> anyhow::Result<Atlas> {
    let bars = Bars::default();
    linksmith_app::atlas::open_or_build_default_atlas(
        dir,
        size,
        &|event| bars.draw(event),
        cancel_flag(),
    )
}

fn print_table(
    target: &Target,
    result: &SynthesisResult,
    layers: Option<&[LayerInfo]>,
) -> anyhow::Result<()> {
    outln!(
        "target {} ({}, {} points), scale (RMS radius) {:.6}",
        target.name,
        if target.closed { "closed" } else { "open" },
        target.raw.len(),
        target.scale
    )?;
    outln!(
        "{:>3}  {:>6}  {:>11}  {:>11}  {:>9}  {:>9}  {:>7}  {:>6}  {:>21}  {:>8}{}",
        "#",
        "joints",
        "CD",
        "OD",
        "CD/scale",
        "OD/scale²",
        "trans°",
        "extent",
        "crank range (rad)",
        "atlas",
        if layers.is_some() { "  layers" } else { "" }
    )?;
    for (rank, s) in result.solutions.iter().enumerate() {
        let [a, b] = s.mechanism.crank_angle_range();
        let layer_column = layers.map_or_else(String::new, |l| {
            let info = &l[rank];
            format!(
                "  {:>6}{}",
                info.layering.layers,
                if info.verified { "" } else { " (unverified)" }
            )
        });
        outln!(
            "{:>3}  {:>6}  {:>11.5e}  {:>11.5e}  {:>9.5}  {:>9.5}  {:>7.1}  {:>6.2}  {:>10.4} {:>10.4}  {:>8}{}",
            rank + 1,
            s.joints(),
            s.cd,
            s.od,
            s.cd_normalized,
            s.od_normalized,
            s.min_transmission_deg,
            s.extent_ratio,
            a,
            b,
            s.atlas_index,
            layer_column
        )?;
    }
    if !result.front.is_empty() {
        outln!("front (best solution at each joint count):")?;
        for s in &result.front {
            outln!(
                "  best {:<18} CD/scale {:>9.5}  OD/scale² {:>9.5}  trans {:>5.1}°  extent {:>5.2}",
                format!("{} ({} joints)", class_name(s.joints()), s.joints()),
                s.cd_normalized,
                s.od_normalized,
                s.min_transmission_deg,
                s.extent_ratio
            )?;
        }
    }
    let t = result.timings;
    outln!(
        "time {:.2} s (retrieval {:.2} s, stage 1 {:.2} s, stage 2 {:.2} s); candidates: {} retrieved, {} refined, {} in stage 2, {} verified",
        t.total_s,
        t.retrieval_s,
        t.stage1_s,
        t.stage2_s,
        result.counts.retrieved,
        result.counts.stage1,
        result.counts.stage2,
        result.counts.verified
    )?;
    Ok(())
}
