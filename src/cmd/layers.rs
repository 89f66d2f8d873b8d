//! `linksmith layers`: collision analysis and the layer-assignment MILP.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_app::making::layer_mechanism;
use linksmith_mech::Mechanism;

#[derive(clap::Args)]
pub struct Args {
    /// Mechanism JSON file.
    pub mechanism: PathBuf,
    #[command(flatten)]
    pub layer: crate::cmd::knobs::LayerArgs,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mechanism = Mechanism::from_path(&args.mechanism)?;
    let report = layer_mechanism(&mechanism, &args.layer.options())
        .with_context(|| format!("cannot layer {}", args.mechanism.display()))?;
    if args.json {
        return crate::util::print_json(&report.to_json(&mechanism));
    }
    out!("{}", report.to_text(&mechanism))
}
