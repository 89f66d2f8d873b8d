//! `linksmith synth`: design mechanisms that trace a target curve.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use linksmith_atlas::Atlas;
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_make::{LayerOptions, Layering, layer_assignment, verify};
use linksmith_synth::{
    Event, Solution, SynthesisOptions, SynthesisResult, Target, class_name, synthesize,
};
use rayon::prelude::*;
use serde::Serialize;

use crate::util::{cancel_flag, print_json, write_atomic};

#[derive(clap::Args)]
pub struct Args {
    /// Target curve: CSV (x,y), JSON ([[x,y],...] or {"points": ...}) or SVG path.
    #[arg(long)]
    pub target: PathBuf,
    /// Atlas directory (default: the cached default atlas, built on first use).
    #[arg(long)]
    pub atlas: Option<PathBuf>,
    /// Mechanisms in the default atlas when it has to be built.
    #[arg(long, default_value_t = 1_000_000)]
    pub atlas_size: usize,
    /// Output directory for pictures and mechanism files
    /// (default ./linksmith-out/<target name>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the solutions as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Treat the target as an open stroke (default: detected from the gap between its ends).
    #[arg(long, conflicts_with = "closed")]
    pub open: bool,
    /// Treat the target as a closed loop.
    #[arg(long)]
    pub closed: bool,
    /// Distinct solutions to return [default: 5].
    #[arg(long)]
    pub solutions: Option<usize>,
    /// Harmonics kept when smoothing the retrieval query (0: no smoothing).
    #[arg(long, default_value_t = 7)]
    pub harmonics: usize,
    /// Write a self-contained HTML report of the run (target, candidates, objective
    /// histories, animated solutions, settings and timings) to this file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Return only solutions that can be built from flat bars in layers: solutions are
    /// checked best first (final optimised positions) and the best buildable ones kept.
    #[arg(long)]
    pub manufacturable: bool,
    /// With `--manufacturable` (implied): only solutions needing at most this many layers.
    #[arg(long)]
    pub max_layers: Option<usize>,
    /// Units of the target's coordinates (mm, cm, m, in, ...), written into every solution
    /// (`"units"`) and used by `linksmith build` [default: unitless].
    #[arg(long)]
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
    #[arg(long, default_value = "default", value_parser = ["default", "reference"])]
    pub preset: String,
    /// Only mechanisms with at most this many joints. `eval` accepts it several times
    /// (`--max-joints 7 --max-joints 11`) and runs the suite once per limit.
    #[arg(long, action = clap::ArgAction::Append)]
    pub max_joints: Vec<usize>,
    /// Candidates taken from retrieval [default: 1500].
    #[arg(long)]
    pub retrieve: Option<usize>,
    /// Candidates kept after re-ranking; all get stage-1 refinement [default: 300].
    #[arg(long)]
    pub rerank: Option<usize>,
    /// BFGS iterations in stage 1 [default: 10].
    #[arg(long)]
    pub stage1_iterations: Option<usize>,
    /// Crank samples in stage 1 [default: 200].
    #[arg(long)]
    pub stage1_steps: Option<usize>,
    /// Candidates kept for stage 2 [default: 60; reference 30].
    #[arg(long)]
    pub keep: Option<usize>,
    /// BFGS iterations in stage 2 [default: 500; reference 150].
    #[arg(long)]
    pub stage2_iterations: Option<usize>,
    /// Crank samples in stage 2; the final check always uses 2000 [default: 2000].
    #[arg(long)]
    pub stage2_steps: Option<usize>,
    /// Weight of the ordered distance in the objective [default: 5; reference 0.25].
    #[arg(long)]
    pub od_weight: Option<f64>,
    /// Chamfer smoothing of the objective, working frame [default: 0.003; reference 0].
    #[arg(long)]
    pub chamfer_smoothing: Option<f64>,
    /// Do not use mirror images of atlas mechanisms.
    #[arg(long)]
    pub no_mirror: bool,
    /// Retrieval: `exact` (FFT ordered distance over the whole atlas), `learned` (the
    /// contrastive model's embedding index) or `auto` (exact for closed targets, learned
    /// for open ones).
    #[arg(long, default_value = "auto")]
    pub retriever: crate::learned::Mode,
    /// Model directory for the learned retriever (default: the model built into linksmith).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Embedding index of the learned retriever (default: inside the atlas directory, built
    /// on first use for the default atlas; `linksmith index` builds one for another atlas).
    #[arg(long)]
    pub index: Option<PathBuf>,
    /// 0: start from the retrieved mechanisms as they are; other values jitter the starts
    /// (deterministically), to explore other local optima.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Smallest transmission angle in degrees (0..60) that any dyad may reach anywhere in the
    /// motion (0 = collinear links, a dead centre); every solution is certified to turn
    /// through its whole range in any case [default: 10].
    #[arg(long, value_name = "DEG")]
    pub min_transmission: Option<f64>,
    /// Largest extent: the box holding every joint over the whole motion has a diagonal at
    /// most K times the target's box diagonal [default: 5].
    #[arg(long, value_name = "K", conflicts_with = "no_max_extent")]
    pub max_extent: Option<f64>,
    /// No limit on the extent.
    #[arg(long)]
    pub no_max_extent: bool,
    /// Every fixed pivot inside this box, in the target's units: `x0,y0,x1,y1`.
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = parse_box, allow_hyphen_values = true)]
    pub ground_box: Option<[f64; 4]>,
    /// No link shorter than this, in the target's units.
    #[arg(long, value_name = "L")]
    pub min_link: Option<f64>,
    /// Also return the joints-versus-error front: the best verified solution at each joint
    /// count (best four-bar, six-bar, ...), from the same run.
    #[arg(long)]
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
    pub fn retrievers(&self, default_atlas: bool) -> crate::learned::Retrievers {
        crate::learned::Retrievers::new(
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

#[derive(Serialize)]
struct JsonSolution {
    mechanism: serde_json::Value,
    cd: f64,
    od: f64,
    cd_normalized: f64,
    od_normalized: f64,
    joints: usize,
    atlas_index: usize,
    mirrored: bool,
    /// Objective after each BFGS iteration (working frame), both stages.
    history: Vec<f64>,
    /// Smallest transmission angle over the motion and every dyad, degrees (0 = collinear).
    min_transmission_deg: f64,
    /// Box of every joint over the motion, diagonal / the target box's diagonal.
    extent_ratio: f64,
    /// Shortest link, in the target's units.
    min_link_length: f64,
    /// What it is, for front entries ("four-bar", "six-bar", ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    class: Option<String>,
    /// Layers needed to build it (only with `--manufacturable`).
    #[serde(skip_serializing_if = "Option::is_none")]
    layers: Option<usize>,
    /// Whether an independent replay confirmed the layering (only with `--manufacturable`).
    #[serde(skip_serializing_if = "Option::is_none")]
    layering_verified: Option<bool>,
}

/// The layering found for a kept solution (`--manufacturable`).
#[derive(Debug, Clone)]
struct LayerInfo {
    layering: Layering,
    verified: bool,
}

#[derive(Serialize)]
struct JsonOutput<'a> {
    target: &'a str,
    closed: bool,
    solutions: Vec<JsonSolution>,
    /// With `--front`: the best solution at each joint count, fewest joints first.
    #[serde(skip_serializing_if = "Option::is_none")]
    front: Option<Vec<JsonSolution>>,
    timings: linksmith_synth::Timings,
    counts: linksmith_synth::StageCounts,
    options: &'a SynthesisOptions,
    atlas: String,
    /// Which retriever found the starting mechanisms: "exact" or "learned".
    retriever: String,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.knobs.max_joints.len() <= 1,
        "synth takes --max-joints at most once (several limits are for `linksmith eval`)"
    );
    let raw = linksmith_curve::read_curve(&args.target)?;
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
    let mut options = args.knobs.options();
    if let Some(solutions) = args.solutions {
        options.solutions = solutions;
    }
    options.units = args.units.clone();
    options.validate()?;
    let manufacturable = args.manufacturable || args.max_layers.is_some();
    if let Some(0) = args.max_layers {
        anyhow::bail!("--max-layers must be at least 1");
    }
    let requested = options.solutions;
    // The options as run: with --manufacturable the pipeline returns a deeper list to pick from.
    let mut run_options = options.clone();
    if manufacturable {
        run_options.solutions = (4 * requested).max(20);
    }
    let atlas = open_atlas(args.atlas.as_deref(), args.atlas_size)?;
    let retrievers = args.knobs.retrievers(args.atlas.is_none());
    let mut result = run_synthesis(&target, &atlas, &retrievers, &run_options)?;

    let mut layer_seconds = None;
    let layers: Option<Vec<LayerInfo>> = if manufacturable {
        let started = std::time::Instant::now();
        let layer_options = LayerOptions {
            max_layers: args.max_layers,
            ..LayerOptions::default()
        };
        let (kept, checked) = pick_manufacturable(
            std::mem::take(&mut result.solutions),
            requested,
            &layer_options,
        );
        if kept.is_empty() {
            anyhow::bail!(
                "no buildable solution: none of the {checked} solutions checked has a layering{}",
                args.max_layers
                    .map(|n| format!(" with at most {n} layer{}", if n == 1 { "" } else { "s" }))
                    .unwrap_or_default()
            );
        }
        let (solutions, infos): (Vec<Solution>, Vec<LayerInfo>) = kept.into_iter().unzip();
        result.solutions = solutions;
        layer_seconds = Some(started.elapsed().as_secs_f64());
        eprintln!(
            "layering: checked {checked} solutions, kept {} buildable ones ({:.2} s)",
            result.solutions.len(),
            layer_seconds.unwrap_or_default()
        );
        Some(infos)
    } else {
        None
    };

    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("linksmith-out").join(&name));
    write_outputs(&out_dir, &target, &result)?;

    if let Some(path) = &args.report {
        let mut settings = options_settings(&options);
        settings.push(("atlas".into(), atlas.dir().display().to_string()));
        settings.push(("atlas size".into(), atlas.len().to_string()));
        settings.push(("harmonics".into(), args.harmonics.to_string()));
        settings.push(("closed".into(), target.closed.to_string()));
        if manufacturable {
            settings.push(("manufacturable".into(), "true".into()));
            settings.push((
                "max layers".into(),
                args.max_layers
                    .map_or_else(|| "none".into(), |n| n.to_string()),
            ));
            settings.push((
                "solutions checked".into(),
                run_options.solutions.to_string(),
            ));
        }
        let report = synthesis_report(&target, &result, layers.as_deref(), settings, layer_seconds);
        let html = linksmith_viz::render_synthesis_report(&report);
        write_atomic(path, html.as_bytes())
            .with_context(|| format!("cannot write the report {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }

    if args.json {
        let solutions = result
            .solutions
            .iter()
            .enumerate()
            .map(|(rank, s)| {
                let info = layers.as_ref().map(|l| &l[rank]);
                JsonSolution {
                    layers: info.map(|i| i.layering.layers),
                    layering_verified: info.map(|i| i.verified),
                    ..json_solution(s, None)
                }
            })
            .collect();
        let front = options.front.then(|| {
            result
                .front
                .iter()
                .map(|s| json_solution(s, Some(class_name(s.joints()))))
                .collect()
        });
        print_json(&JsonOutput {
            target: &name,
            closed: target.closed,
            solutions,
            front,
            timings: result.timings,
            counts: result.counts,
            options: &options,
            atlas: atlas.dir().display().to_string(),
            retriever: retrievers
                .for_target(&atlas, target.closed)?
                .name()
                .to_string(),
        })?;
    } else {
        print_table(&target, &result, layers.as_deref())?;
    }
    eprintln!("wrote {}", out_dir.display());
    Ok(())
}

fn json_solution(s: &Solution, class: Option<String>) -> JsonSolution {
    JsonSolution {
        mechanism: s.mechanism.to_json_value(),
        cd: s.cd,
        od: s.od,
        cd_normalized: s.cd_normalized,
        od_normalized: s.od_normalized,
        joints: s.joints(),
        atlas_index: s.atlas_index,
        mirrored: s.mirrored,
        history: s.history.clone(),
        min_transmission_deg: s.min_transmission_deg,
        extent_ratio: s.extent_ratio,
        min_link_length: s.min_link_length,
        class,
        layers: None,
        layering_verified: None,
    }
}

/// The best `wanted` solutions (best first) that have a layering, with it, and how many
/// were checked. Solutions are layered on their final optimised positions, a batch of one
/// per thread at a time, stopping once enough are found.
fn pick_manufacturable(
    solutions: Vec<Solution>,
    wanted: usize,
    options: &LayerOptions,
) -> (Vec<(Solution, LayerInfo)>, usize) {
    let batch = rayon::current_num_threads().max(1);
    let mut kept = Vec::new();
    let mut checked = 0;
    let mut rest = solutions.into_iter().peekable();
    while kept.len() < wanted && rest.peek().is_some() {
        let chunk: Vec<Solution> = rest.by_ref().take(batch).collect();
        checked += chunk.len();
        let layered: Vec<Option<LayerInfo>> = chunk
            .par_iter()
            .map(|solution| {
                let layering = layer_assignment(&solution.mechanism, options).ok()?;
                if options.max_layers.is_some_and(|max| layering.layers > max) {
                    return None;
                }
                let verified = verify(&solution.mechanism, &layering, options.steps).is_empty();
                Some(LayerInfo { layering, verified })
            })
            .collect();
        for (solution, info) in chunk.into_iter().zip(layered) {
            if let Some(info) = info
                && kept.len() < wanted
            {
                kept.push((solution, info));
            }
        }
    }
    (kept, checked)
}

/// Synthesis options as (name, value) rows, sorted by name; nested ones (the BFGS
/// settings) as `bfgs.name`.
pub fn options_settings(options: &SynthesisOptions) -> Vec<(String, String)> {
    fn flatten(prefix: &str, value: &serde_json::Value, out: &mut Vec<(String, String)>) {
        match value {
            serde_json::Value::Object(map) => {
                for (key, value) in map {
                    let name = if prefix.is_empty() {
                        key.clone()
                    } else {
                        format!("{prefix}.{key}")
                    };
                    flatten(&name, value, out);
                }
            }
            serde_json::Value::Null => out.push((prefix.to_string(), "none".into())),
            serde_json::Value::String(text) => out.push((prefix.to_string(), text.clone())),
            other => out.push((prefix.to_string(), other.to_string())),
        }
    }
    let mut out = Vec::new();
    if let Ok(value) = serde_json::to_value(options) {
        flatten("", &value, &mut out);
    }
    out
}

/// The report of a synthesis run, in the target's own units.
fn synthesis_report(
    target: &Target,
    result: &SynthesisResult,
    layers: Option<&[LayerInfo]>,
    settings: Vec<(String, String)>,
    layer_seconds: Option<f64>,
) -> linksmith_viz::SynthesisReport {
    let to_user = &target.to_user;
    let registered_target = closed_loop(to_user.apply_all(&target.points), target.closed);
    let candidates = result
        .candidates
        .iter()
        .map(|c| linksmith_viz::CandidateView {
            title: format!(
                "atlas {}{}",
                c.atlas_index,
                if c.mirrored { " (mirrored)" } else { "" }
            ),
            subtitle: Some(format!("residual {:.4}", c.residual)),
            traced: closed_loop(to_user.apply_all(&c.traced), true),
            registered_target: registered_target.clone(),
        })
        .collect();
    let objective_history = result
        .solutions
        .iter()
        .enumerate()
        .map(|(rank, s)| {
            (
                format!("solution {} (atlas {})", rank + 1, s.atlas_index),
                s.history.clone(),
            )
        })
        .collect();
    let overlay = closed_loop(target.raw.clone(), target.closed);
    let view = |title: String, s: &Solution, layers: Option<usize>| linksmith_viz::SolutionView {
        title,
        mechanism: s.mechanism.clone(),
        angles: s.mechanism.crank_angle_range(),
        chamfer_distance: s.cd,
        ordered_distance: s.od,
        layers,
        target_overlay: overlay.clone(),
    };
    let solutions = result
        .solutions
        .iter()
        .enumerate()
        .map(|(rank, s)| {
            view(
                format!(
                    "solution {}: {} joints, transmission ≥ {:.1}°, extent {:.2}×",
                    rank + 1,
                    s.joints(),
                    s.min_transmission_deg,
                    s.extent_ratio
                ),
                s,
                layers.map(|l| l[rank].layering.layers),
            )
        })
        .collect();
    let front = result
        .front
        .iter()
        .map(|s| {
            view(
                format!("best {} ({} joints)", class_name(s.joints()), s.joints()),
                s,
                None,
            )
        })
        .collect();
    let t = result.timings;
    let mut timings = vec![
        ("retrieval".to_string(), t.retrieval_s),
        ("stage 1".to_string(), t.stage1_s),
        ("stage 2".to_string(), t.stage2_s),
    ];
    // The report sums the rows into its total; keep that equal to the pipeline's.
    let other = t.total_s - t.retrieval_s - t.stage1_s - t.stage2_s;
    if other > 0.0 {
        timings.push(("other".to_string(), other));
    }
    if let Some(seconds) = layer_seconds {
        timings.push(("layering".to_string(), seconds));
    }
    linksmith_viz::SynthesisReport {
        title: format!("LinkSmith synthesis: {}", target.name),
        target_raw: overlay,
        target_smoothed: closed_loop(to_user.apply_all(&target.smoothed), target.closed),
        candidates,
        objective_history,
        solutions,
        settings,
        timings,
        animation_frames: 0,
        front,
    }
}

/// `points`, with the first point repeated at the end when the curve is closed.
fn closed_loop(mut points: Vec<[f64; 2]>, closed: bool) -> Vec<[f64; 2]> {
    if closed && points.len() > 1 && points.first() != points.last() {
        points.push(points[0]);
    }
    points
}

/// Opens `dir`, or the default atlas (building it on first use).
pub fn open_atlas(dir: Option<&Path>, size: usize) -> anyhow::Result<Atlas> {
    if let Some(dir) = dir {
        return Atlas::open(dir).with_context(|| format!("cannot open atlas {}", dir.display()));
    }
    let dir = linksmith_atlas::default_atlas_dir();
    if dir.join("manifest.json").exists() {
        return Atlas::open(&dir)
            .with_context(|| format!("cannot open the default atlas {}", dir.display()));
    }
    eprintln!(
        "building the default atlas ({size} mechanisms) in {} (once)",
        dir.display()
    );
    // Joint counts from 5: four-joint mechanisms only trace circular arcs (the target rides
    // on the rocker), and small mechanisms must be there for `--max-joints` queries.
    let options = linksmith_atlas::GenerateOptions {
        count: size,
        joints: 5..=20,
        ..Default::default()
    };
    let bar = ProgressBar::new(size as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} atlas [{bar:30}] {pos}/{len} mechanisms ({per_sec}, eta {eta})",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    let progress = |event: linksmith_atlas::GenerateProgress| {
        bar.set_position(event.done as u64);
    };
    linksmith_atlas::generate(&dir, &options, &progress, cancel_flag())
        .with_context(|| format!("cannot build the default atlas in {}", dir.display()))?;
    bar.finish_and_clear();
    Atlas::open(&dir).with_context(|| format!("cannot open the default atlas {}", dir.display()))
}

/// Runs synthesis with a progress bar on stderr.
pub fn run_synthesis(
    target: &Target,
    atlas: &Atlas,
    retrievers: &crate::learned::Retrievers,
    options: &SynthesisOptions,
) -> anyhow::Result<SynthesisResult> {
    let retriever = retrievers.for_target(atlas, target.closed)?;
    let bar = Mutex::new(None::<ProgressBar>);
    let progress = |event: Event| {
        let mut guard = bar.lock().unwrap();
        match event {
            Event::Stage { name, total } => {
                if let Some(old) = guard.take() {
                    old.finish_and_clear();
                }
                let new = ProgressBar::new(total as u64);
                new.set_style(
                    ProgressStyle::with_template(
                        "{spinner} {prefix:<9} [{bar:30}] {pos}/{len} ({elapsed})",
                    )
                    .unwrap()
                    .progress_chars("=> "),
                );
                new.set_prefix(name);
                *guard = Some(new);
            }
            Event::Advance(n) => {
                if let Some(bar) = guard.as_ref() {
                    bar.inc(n as u64);
                }
            }
        }
    };
    let result = synthesize(target, atlas, retriever, options, &progress, cancel_flag());
    if let Some(bar) = bar.lock().unwrap().take() {
        bar.finish_and_clear();
    }
    Ok(result?)
}

fn write_outputs(dir: &Path, target: &Target, result: &SynthesisResult) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let named = result
        .solutions
        .iter()
        .enumerate()
        .map(|(rank, s)| (format!("solution-{}", rank + 1), s))
        .chain(
            result
                .front
                .iter()
                .map(|s| (format!("front-{}-joints", s.joints()), s)),
        );
    for (stem, solution) in named {
        write_atomic(
            &dir.join(format!("{stem}.json")),
            solution.mechanism.to_json_pretty().as_bytes(),
        )?;
        let svg = solution_svg(solution, target);
        write_atomic(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
    }
    Ok(())
}

/// Mechanism at the start of its range, its traced path and the target overlaid.
fn solution_svg(solution: &Solution, target: &Target) -> String {
    let mechanism = &solution.mechanism;
    let [start, end] = mechanism.crank_angle_range();
    let angles = CrankAngles::linspace(start, end, 400);
    let mut paths = Trajectories::default();
    simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &angles,
        &mut paths,
    );
    let mut overlay = target.raw.clone();
    if target.closed && !overlay.is_empty() {
        overlay.push(overlay[0]);
    }
    let options = linksmith_viz::DrawOptions {
        all_paths: false,
        overlay: Some(overlay),
        title: Some(format!(
            "{}: {} joints, CD {:.4}, OD {:.4} (normalised)",
            target.name,
            solution.joints(),
            solution.cd_normalized,
            solution.od_normalized
        )),
        ..Default::default()
    };
    linksmith_viz::mechanism_svg(mechanism, &paths, &options)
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
