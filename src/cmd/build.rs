//! `linksmith build`: everything needed to build a mechanism, written to a directory.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_make::Motion;
use linksmith_make::fabrication::{FabricationOptions, build_files};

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
}

pub fn run(args: Args) -> anyhow::Result<()> {
    for (name, value) in [("--bar-width", args.bar_width), ("--hole", args.hole)] {
        anyhow::ensure!(
            value.is_finite() && value > 0.0,
            "{name} must be a positive length in mm, got {value}"
        );
    }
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
        ..FabricationOptions::default()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create directory {}", args.out.display()))?;
    let files = build_files(&mechanism, &layering, &motion, &options);
    for file in &files {
        let path = args.out.join(&file.name);
        crate::util::write_atomic(&path, file.contents.as_bytes())?;
    }
    eprintln!(
        "{} layers ({}), replay check {}; wrote {} files to {}",
        layering.layers,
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
        println!("{}", args.out.join(&file.name).display());
    }
    anyhow::ensure!(
        violations.is_empty(),
        "the layering failed the replay check"
    );
    Ok(())
}
