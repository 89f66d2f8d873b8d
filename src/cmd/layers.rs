//! `linksmith layers`: collision analysis and the layer-assignment MILP.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use linksmith_make::{LayerOptions, Layering, layer_assignment, verify};
use linksmith_mech::Mechanism;

/// Layering options shared by `layers` and `build`.
#[derive(clap::Args, Debug, Clone)]
pub struct LayerArgs {
    /// Crank angles analysed over the crank-angle range.
    #[arg(long, default_value_t = 200, value_parser = crate::util::parse_steps)]
    pub steps: usize,
    /// Pin clearance in the mechanism's units (default: 0.001 x the median link length).
    #[arg(long)]
    pub clearance: Option<f64>,
    /// Also count a pin that jumps across a link between two analysed angles.
    #[arg(long)]
    pub sweep: bool,
    /// MILP time limit in seconds.
    #[arg(long, default_value_t = 10.0, value_parser = positive_seconds)]
    pub time_limit: f64,
    /// Fail when more layers than this are needed.
    #[arg(long)]
    pub max_layers: Option<usize>,
    /// Every link a bar of its own: do not cut rigid (triangulated) groups of links as
    /// plates.
    #[arg(long)]
    pub no_plates: bool,
}

fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "expected a positive number of seconds, got {text:?}"
        )),
    }
}

impl LayerArgs {
    /// The library options.
    pub fn options(&self) -> anyhow::Result<LayerOptions> {
        Ok(LayerOptions {
            steps: self.steps,
            clearance: self.clearance,
            sweep: self.sweep,
            time_limit: Duration::from_secs_f64(self.time_limit),
            max_layers: self.max_layers,
            plates: !self.no_plates,
            ..LayerOptions::default()
        })
    }
}

#[derive(clap::Args)]
pub struct Args {
    /// Mechanism JSON file.
    pub mechanism: PathBuf,
    #[command(flatten)]
    pub layer: LayerArgs,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Loads a mechanism and layers it; the error names the file.
pub fn load_and_layer(
    path: &std::path::Path,
    layer: &LayerArgs,
) -> anyhow::Result<(Mechanism, Layering, Vec<String>)> {
    let options = layer.options()?;
    let mechanism = Mechanism::from_path(path)?;
    let layering = layer_assignment(&mechanism, &options)
        .with_context(|| format!("cannot layer {}", path.display()))?;
    let violations = verify(&mechanism, &layering, options.steps);
    Ok((mechanism, layering, violations))
}

/// The `--json` document of a layering.
pub fn layering_json(
    mechanism: &Mechanism,
    layering: &Layering,
    violations: &[String],
) -> serde_json::Value {
    serde_json::json!({
        "layers": layering.layers,
        "verified": violations.is_empty(),
        "optimal": layering.optimal,
        "greedy_fallback": layering.greedy_fallback,
        "lower_bound": layering.lower_bound,
        "backend": linksmith_make::BACKEND,
        "links": mechanism.edges().iter().zip(&layering.link_layers)
            .map(|(e, z)| serde_json::json!({"joints": e, "layer": z}))
            .collect::<Vec<_>>(),
        "pins": layering.pins.iter()
            .map(|p| serde_json::json!({"joint": p.joint, "span": p.span}))
            .collect::<Vec<_>>(),
        "parts": layering.parts.iter().enumerate()
            .map(|(i, p)| serde_json::json!({
                "kind": p.kind, "links": p.links, "joints": p.joints, "layer": layering.part_layer(i),
            }))
            .collect::<Vec<_>>(),
        "plates": layering.plate_count(),
        "split_plates": layering.split_plates.iter()
            .map(|p| serde_json::json!({"links": p.links, "joints": p.joints}))
            .collect::<Vec<_>>(),
        "violations": violations,
        "seconds": layering.seconds,
    })
}

/// Says which rigid groups had to be cut as bars (their plate blocked every stacking).
pub fn print_split_plates(mechanism: &Mechanism, layering: &Layering) -> anyhow::Result<()> {
    for part in &layering.split_plates {
        outln!(
            "{} is cut as bars: as one plate, its outline blocks every stacking",
            part.describe(mechanism.edges())
        )?;
    }
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (mechanism, layering, violations) = load_and_layer(&args.mechanism, &args.layer)?;
    if args.json {
        return crate::util::print_json(&layering_json(&mechanism, &layering, &violations));
    }
    let table = linksmith_make::fabrication::layer_table(&mechanism, &layering);
    out!("{}", table.to_text())?;
    outln!()?;
    print_split_plates(&mechanism, &layering)?;
    outln!(
        "{} layers ({}; lower bound {}), solved in {:.3} s with {}",
        layering.layers,
        if layering.optimal {
            "optimal"
        } else if layering.greedy_fallback {
            "greedy fallback: the MILP gave up"
        } else {
            "not proven optimal: time limit"
        },
        layering.lower_bound,
        layering.seconds,
        linksmith_make::BACKEND
    )?;
    if violations.is_empty() {
        outln!("replay check: valid")?;
    } else {
        outln!("replay check: {} violations", violations.len())?;
        for v in &violations {
            outln!("  {v}")?;
        }
    }
    Ok(())
}
