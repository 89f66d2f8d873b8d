//! The argument groups several subcommands share, each mapping onto one library options
//! value: the synthesis options of `synth` and `eval` ([`SynthesisOptions`]) and the
//! layering options of `layers` and `build` ([`LayerOptions`]).

use std::path::PathBuf;
use std::time::Duration;

use linksmith_app::retrievers::{AnnChoice, Mode, Retrievers};
use linksmith_make::LayerOptions;
use linksmith_synth::SynthesisOptions;

/// The pipeline's knobs, shared by `synth` and `eval`; unset ones keep the preset's values
/// (`SynthesisOptions::preset`).
#[derive(clap::Args, Clone, Debug)]
pub struct Knobs {
    /// How much work: `default` (a few seconds), `fast` (about a second, for previews),
    /// `thorough` (about half a minute) or `reference` (the LInK reference's schedule: keep
    /// 30, 150 iterations, OD weight 0.25, plain Chamfer); the flags below override parts.
    #[arg(help_heading = "Effort", long, default_value = "default", value_parser = clap::builder::PossibleValuesParser::new(
        SynthesisOptions::PRESETS.map(|(name, help)| clap::builder::PossibleValue::new(name).help(help))
    ))]
    pub preset: String,
    /// Only mechanisms with at most this many joints: 5 is a four-bar with a coupler point,
    /// 7 a six-bar, 9 an eight-bar (each extra dyad adds two joints). `eval` accepts it several times (`--max-joints 7 --max-joints 11`) and
    /// runs the suite once per limit.
    #[arg(help_heading = "Constraints", long, action = clap::ArgAction::Append)]
    pub max_joints: Vec<usize>,
    /// Candidates taken from retrieval [default: 1500; fast 1000; thorough 4000].
    #[arg(help_heading = "Effort", long)]
    pub retrieve: Option<usize>,
    /// Candidates kept after re-ranking; all get stage-1 refinement [default: 300; fast 60;
    /// thorough 600].
    #[arg(help_heading = "Effort", long)]
    pub rerank: Option<usize>,
    /// BFGS iterations in stage 1 [default: 10].
    #[arg(help_heading = "Effort", long)]
    pub stage1_iterations: Option<usize>,
    /// Crank samples in stage 1 [default: 200].
    #[arg(help_heading = "Effort", long)]
    pub stage1_steps: Option<usize>,
    /// Candidates kept for stage 2 [default: 30; fast 8; thorough 150].
    #[arg(help_heading = "Effort", long)]
    pub keep: Option<usize>,
    /// BFGS iterations in stage 2 [default: 1500; fast 1800; thorough 2500; reference 150].
    #[arg(help_heading = "Effort", long)]
    pub stage2_iterations: Option<usize>,
    /// Crank samples in stage 2; the final check always uses 2000 [default: 1000; fast 180;
    /// reference 2000].
    #[arg(help_heading = "Effort", long)]
    pub stage2_steps: Option<usize>,
    /// Points of the objective's dense curves per target point (1..=10; the Chamfer and
    /// ordered distances compare the curves resampled this densely) [default: 5; fast 3].
    #[arg(help_heading = "Effort", long)]
    pub dense_oversampling: Option<usize>,
    /// Candidates that stage 2's successive halving refines to its end, at least [default:
    /// twice the solutions asked for; fast 2].
    #[arg(help_heading = "Effort", long)]
    pub finalists: Option<usize>,
    /// Shares of the stage-2 iterations in the first two rounds of successive halving
    /// (every candidate, then the best half; the best quarter gets the rest), `A,B`
    /// [default and thorough: 0.133,0.2 (200 and 300 of 1500); fast and reference: 0.2,0.3].
    #[arg(help_heading = "Effort", long, value_name = "A,B", value_parser = parse_shares)]
    pub stage2_round_shares: Option<[f64; 2]>,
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
    /// for open ones, then exact too where the learned candidates fit poorly).
    #[arg(help_heading = "Atlas and retrieval", long, default_value = "auto")]
    pub retriever: Mode,
    /// Model directory for the learned retriever (default: the model built into linksmith).
    #[arg(help_heading = "Atlas and retrieval", long)]
    pub model: Option<PathBuf>,
    /// Embedding index of the learned retriever (default: inside the atlas directory, built
    /// on first use for the default atlas; `linksmith index` builds one for another atlas).
    #[arg(help_heading = "Atlas and retrieval", long)]
    pub index: Option<PathBuf>,
    /// The learned retriever searches its embedding index through the index's ANN graph
    /// (`linksmith index --ann` builds it) instead of scanning every row: approximate, much
    /// faster on a large atlas. Needs a linksmith built with the `ann` feature.
    #[arg(help_heading = "Atlas and retrieval", long)]
    pub ann: bool,
    /// With --ann: directory of the ANN files (default: the embedding index's directory).
    #[arg(help_heading = "Atlas and retrieval", long, requires = "ann")]
    pub ann_dir: Option<PathBuf>,
    /// With --ann: candidate list size of a search (default: the build's); a search looks at
    /// no fewer candidates than --retrieve asks for.
    #[arg(help_heading = "Atlas and retrieval", long, requires = "ann")]
    pub ann_expansion_search: Option<usize>,
    /// 0: start from the retrieved mechanisms as registration placed them; other values move
    /// each start by a small random rotation, scaling and shift (deterministically), which
    /// keeps its traced shape, to explore nearby local optima.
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
    /// Stop refining S seconds after the run starts and return the best verified solutions
    /// found so far (the final check still runs). With a limit, results depend on the
    /// machine's speed.
    #[arg(help_heading = "Effort", long, value_name = "S")]
    pub time_limit: Option<f64>,
}

/// `N` comma-separated numbers (`count` says how many in words, `names` what they are:
/// `x0,y0,x1,y1`); their ranges are checked with the other options.
fn parse_numbers<const N: usize>(text: &str, count: &str, names: &str) -> Result<[f64; N], String> {
    let expected = format!("expected {count} numbers {names}");
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{expected}, got {text:?} ({e})"))?;
    <[f64; N]>::try_from(values).map_err(|v| format!("{expected}, got {} in {text:?}", v.len()))
}

/// `a,b` as two numbers.
fn parse_shares(text: &str) -> Result<[f64; 2], String> {
    parse_numbers(text, "two", "a,b")
}

/// `x0,y0,x1,y1` as four numbers.
fn parse_box(text: &str) -> Result<[f64; 4], String> {
    parse_numbers(text, "four", "x0,y0,x1,y1")
}

impl Knobs {
    /// The retrievers these flags select (`default_atlas`: no --atlas was given); refused
    /// (before any work) for `--ann` in a build without the `ann` feature or with the exact
    /// retriever.
    pub fn retrievers(&self, default_atlas: bool) -> anyhow::Result<Retrievers> {
        let retrievers = Retrievers::new(
            self.retriever,
            self.model.clone(),
            self.index.clone(),
            default_atlas,
        );
        if !self.ann {
            return Ok(retrievers);
        }
        retrievers.with_ann(AnnChoice {
            dir: self.ann_dir.clone(),
            expansion_search: self.ann_expansion_search,
        })
    }

    /// The options these flags describe.
    pub fn options(&self) -> SynthesisOptions {
        // clap admits only the library's preset names.
        let base = SynthesisOptions::preset(&self.preset).unwrap_or_default();
        SynthesisOptions {
            retrieve: self.retrieve.unwrap_or(base.retrieve),
            rerank: self.rerank.unwrap_or(base.rerank),
            stage1_iterations: self.stage1_iterations.unwrap_or(base.stage1_iterations),
            stage1_steps: self.stage1_steps.unwrap_or(base.stage1_steps),
            keep: self.keep.unwrap_or(base.keep),
            stage2_iterations: self.stage2_iterations.unwrap_or(base.stage2_iterations),
            stage2_steps: self.stage2_steps.unwrap_or(base.stage2_steps),
            dense_oversampling: self.dense_oversampling.unwrap_or(base.dense_oversampling),
            finalists: self.finalists.or(base.finalists),
            stage2_round_shares: self.stage2_round_shares.unwrap_or(base.stage2_round_shares),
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
            time_limit_s: self.time_limit,
            ..base
        }
    }
}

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
    pub fn options(&self) -> LayerOptions {
        LayerOptions {
            steps: self.steps,
            clearance: self.clearance,
            sweep: self.sweep,
            time_limit: Duration::from_secs_f64(self.time_limit),
            max_layers: self.max_layers,
            plates: !self.no_plates,
            ..LayerOptions::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every "[default: N; fast N; ...]" in the effort flags' help names each preset's value,
    /// and a preset it leaves out has the default's: the help repeats the library's presets,
    /// so it must change with them.
    #[test]
    fn effort_help_states_each_presets_value() {
        let command = <Knobs as clap::Args>::augment_args(clap::Command::new("knobs"));
        let presets: Vec<(&str, serde_json::Value)> = SynthesisOptions::PRESETS
            .iter()
            .map(|(name, _)| {
                let options = SynthesisOptions::preset(name).unwrap();
                (*name, serde_json::to_value(options).unwrap())
            })
            .collect();
        let mut checked = 0;
        for arg in command.get_arguments() {
            let id = arg.get_id().as_str();
            let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
            let Some(listed) = help.split("[default: ").nth(1) else {
                continue;
            };
            if presets[0].1.get(id).is_none() || id == "stage2_round_shares" {
                continue; // a limit, or a value not written as one number
            }
            let listed = listed.split(']').next().unwrap();
            let stated = |preset: &str| -> Option<f64> {
                listed.split(';').find_map(|part| {
                    let part = part.trim();
                    let value = if preset == "default" {
                        part.split_whitespace().next()
                    } else {
                        part.strip_prefix(preset).map(str::trim)
                    }?;
                    value.parse().ok()
                })
            };
            for (name, options) in &presets {
                let actual = options[id].as_f64();
                let expected = stated(name).or_else(|| {
                    // Not listed: the default's value, or (finalists) none.
                    (id != "finalists").then(|| presets[0].1[id].as_f64().unwrap())
                });
                assert_eq!(actual, expected, "--{id} for {name}: help says {listed:?}");
            }
            checked += 1;
        }
        assert!(checked >= 8, "only {checked} effort flags checked");
    }
}
