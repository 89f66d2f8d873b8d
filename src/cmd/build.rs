//! `linksmith build`: everything needed to build a mechanism, written to a directory.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_app::making::build_mechanism;
use linksmith_make::fabrication::{
    DEFAULT_MIN_WALL_MM, FALLBACK_MEDIAN_LINK_MM, FabricationOptions, Scale, ScaleSource,
};
use linksmith_mech::Mechanism;

use super::knobs::LayerArgs;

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
    let mechanism = Mechanism::from_path(&args.mechanism)?;
    let options = FabricationOptions {
        mm_per_unit: args.mm_per_unit,
        bar_width_mm: args.bar_width,
        hole_diameter_mm: args.hole,
        min_wall_mm: args.min_wall,
        ..FabricationOptions::default()
    };
    // Never rescale silently: say which scale and why before anything is checked.
    let build = build_mechanism(&mechanism, &args.layer.options(), &options, &|scale| {
        eprintln!("{}", announce(scale))
    })
    .with_context(|| {
        format!(
            "cannot build {} (--mm-per-unit, --hole, --bar-width, --min-wall)",
            args.mechanism.display()
        )
    })?;
    let written = build.write_to(&args.out)?;
    for line in build.layers.split_plate_lines(&mechanism) {
        eprintln!("{line}");
    }
    eprintln!(
        "{}; wrote {} files to {}",
        build.summary(),
        build.files.len(),
        args.out.display()
    );
    for path in &written {
        outln!("{}", path.display())?;
    }
    build.replay_check()
}
