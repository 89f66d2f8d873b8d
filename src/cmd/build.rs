//! `linksmith build`: everything needed to build a mechanism, written to a directory.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_make::Motion;
use linksmith_make::fabrication::{
    DEFAULT_MIN_WALL_MM, FALLBACK_MEDIAN_LINK_MM, FabricationOptions, Scale, ScaleSource,
    build_files,
};

use super::layers::{LayerArgs, load_and_layer};

#[derive(clap::Args)]
pub struct Args {
    /// Mechanism JSON file.
    pub mechanism: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub layer: LayerArgs,
    /// Millimetres per mechanism unit on the cutting sheets (default: from the units mm, cm,
    /// m or in, else the median link becomes 60 mm).
    #[arg(long)]
    pub mm_per_unit: Option<f64>,
    /// Bar width on the cutting sheets, mm.
    #[arg(long, default_value_t = 10.0)]
    pub bar_width: f64,
    /// Pin hole diameter, mm.
    #[arg(long, default_value_t = 4.0)]
    pub hole: f64,
    /// Thinnest material left around a hole and between two holes, mm.
    #[arg(long, default_value_t = DEFAULT_MIN_WALL_MM)]
    pub min_wall: f64,
}

/// The scale announcement: what it is and where it came from.
fn announce(scale: &Scale) -> String {
    let k = scale.mm_per_unit;
    match &scale.source {
        ScaleSource::Option => format!("scale: {k} mm per unit (--mm-per-unit)"),
        ScaleSource::Units { units } => {
            format!("scale: {k} mm per unit (the mechanism's units: {units})")
        }
        ScaleSource::MedianLink { unknown_units, .. } => format!(
            "{}; scaling so the median link is {FALLBACK_MEDIAN_LINK_MM} mm ({k:.4} mm per unit); pass --mm-per-unit or set units",
            match unknown_units {
                Some(units) => format!("mechanism units {units:?} are not mm, cm, m or in"),
                None => "mechanism has no units".to_string(),
            }
        ),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    for (name, value) in [("--bar-width", args.bar_width), ("--hole", args.hole)] {
        anyhow::ensure!(
            value.is_finite() && value > 0.0,
            "{name} must be a positive length in mm, got {value}"
        );
    }
    anyhow::ensure!(
        args.min_wall.is_finite() && args.min_wall >= 0.0,
        "--min-wall must be a length >= 0 in mm, got {}",
        args.min_wall
    );
    if let Some(scale) = args.mm_per_unit {
        anyhow::ensure!(
            scale.is_finite() && scale > 0.0,
            "--mm-per-unit must be positive, got {scale}"
        );
    }
    let (mechanism, layering, violations) = load_and_layer(&args.mechanism, &args.layer)?;
    let motion = Motion::replay(&mechanism, args.layer.steps)
        .with_context(|| format!("cannot simulate {}", args.mechanism.display()))?;
    let options = FabricationOptions {
        mm_per_unit: args.mm_per_unit,
        bar_width_mm: args.bar_width,
        hole_diameter_mm: args.hole,
        min_wall_mm: args.min_wall,
        ..FabricationOptions::default()
    };
    // Never rescale silently: say which scale and why before anything is checked.
    let scale = options.scale(&mechanism);
    eprintln!("{}", announce(&scale));
    // Every file is made (and every part checked) before anything is written.
    let files = build_files(&mechanism, &layering, &motion, &options).with_context(|| {
        format!(
            "cannot build {} at --mm-per-unit {:.4}, --hole {} mm, --bar-width {} mm, --min-wall {} mm",
            args.mechanism.display(),
            scale.mm_per_unit,
            args.hole,
            args.bar_width,
            args.min_wall
        )
    })?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create directory {}", args.out.display()))?;
    for file in &files {
        let path = args.out.join(&file.name);
        crate::util::write_atomic(&path, file.contents.as_bytes())?;
    }
    for part in &layering.split_plates {
        eprintln!(
            "{} is cut as bars: as one plate, its outline blocks every stacking",
            part.describe(mechanism.edges())
        );
    }
    eprintln!(
        "{} layers, {} plates and {} bars ({}), replay check {}; wrote {} files to {}",
        layering.layers,
        layering.plate_count(),
        layering.parts.len() - layering.plate_count(),
        if layering.optimal {
            "optimal"
        } else {
            "not proven optimal"
        },
        if violations.is_empty() {
            "valid".to_string()
        } else {
            format!("FAILED: {}", violations.join("; "))
        },
        files.len(),
        args.out.display()
    );
    for file in &files {
        outln!("{}", args.out.join(&file.name).display())?;
    }
    anyhow::ensure!(
        violations.is_empty(),
        "the layering failed the replay check"
    );
    Ok(())
}
