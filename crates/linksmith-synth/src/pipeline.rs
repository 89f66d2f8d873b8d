//! The synthesis pipeline: retrieval, re-ranking, two BFGS stages, final check.

use std::f64::consts::TAU;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use linksmith_atlas::Atlas;
use linksmith_curve::correlation::FftEngine;
use linksmith_curve::{OrderedDistancePlan, RegistrationOptions, Similarity, register, resample};
use linksmith_kin::{CrankAngles, Linkage, Trajectories, check_motion, simulate};
use linksmith_mech::Mechanism;
use linksmith_retrieve::{Query, Retriever};
use rayon::prelude::*;
use serde::Serialize;

use crate::bfgs::{self, BfgsOptions, State};
use crate::error::{Error, Result};
use crate::objective::{ObjectiveOptions, Problem, Scratch};
use crate::penalty::Penalties;
use crate::score::score;
use crate::target::Target;

/// Every knob of the pipeline.
///
/// Defaults: the reference's retrieval and stage-1 settings (1500 retrieved, 300 re-ranked,
/// 10 iterations at a coarse 200 crank samples), then a much deeper stage 2 than the
/// reference (30 candidates at 1000 samples, the best 10 of them 1500 iterations, instead of
/// 30 x 150 at 2000) with a heavier ordered-distance weight and a smoothed Chamfer term. Depth pays more than
/// breadth here: against 60 x 500 at 2000 samples (the previous default) it lowers the
/// error on both benchmark suites in 40 % of the time (docs/RESULTS.md).
/// [`SynthesisOptions::reference`] gives the reference's own schedule and weights.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SynthesisOptions {
    /// Candidates taken from the retriever.
    pub retrieve: usize,
    /// Candidates kept after re-ranking by full-resolution registered ordered distance.
    pub rerank: usize,
    /// BFGS iterations on every re-ranked candidate.
    pub stage1_iterations: usize,
    /// Crank samples in stage 1.
    pub stage1_steps: usize,
    /// Candidates kept after stage 1.
    pub keep: usize,
    /// BFGS iterations on the kept candidates.
    pub stage2_iterations: usize,
    /// Crank samples in stage 2.
    pub stage2_steps: usize,
    /// Points of the objective's dense curves per target point, in both stages
    /// ([`ObjectiveOptions::oversampling`]): 5 by default, fewer is cheaper per evaluation.
    #[serde(default = "crate::objective::default_oversampling")]
    pub dense_oversampling: usize,
    /// Candidates that stage 2's successive halving refines to its end, at least (`None`:
    /// twice `solutions`); the rest stop after the first or second round and are still
    /// checked and returned if they pass.
    #[serde(default)]
    pub finalists: Option<usize>,
    /// Shares of stage 2's iterations in the first two rounds of its successive halving
    /// (every candidate, then the best half); the best quarter gets the rest.
    #[serde(default = "default_round_shares")]
    pub stage2_round_shares: [f64; 2],
    /// Distinct solutions returned.
    pub solutions: usize,
    /// Only mechanisms with at most this many joints.
    pub max_joints: Option<usize>,
    /// Also use mirror images of atlas mechanisms.
    pub allow_mirror: bool,
    /// Ordered-distance weight of the objective.
    pub od_weight: f64,
    /// Smoothing of the Chamfer term (see [`ObjectiveOptions::chamfer_smoothing`]).
    pub chamfer_smoothing: f64,
    /// Line-search and stopping settings.
    pub bfgs: BfgsOptions,
    /// Skip atlas mechanisms of the test split (evaluation on held-out atlas curves).
    pub exclude_test_split: bool,
    /// 0: start from the retrieved mechanisms as placed by their registration. Other values
    /// move every start by a small random similarity (deterministically from this seed and
    /// the atlas index), which keeps its traced shape, so repeated runs explore nearby
    /// local optima from equally good starts.
    pub seed: u64,
    /// Smallest transmission angle (degrees, 0..90) any dyad of a returned mechanism may
    /// reach anywhere in its motion (0 = collinear links, a dead centre). Every returned
    /// mechanism is certified to turn through its whole range; with a positive value the
    /// objective also keeps candidates away from it.
    #[serde(default)]
    pub min_transmission_deg: f64,
    /// Largest extent ratio: the diagonal of the box holding every joint over the whole
    /// motion, divided by the diagonal of the target's box.
    #[serde(default)]
    pub max_extent: Option<f64>,
    /// `[x0, y0, x1, y1]` in the target's units: every fixed pivot inside this box.
    #[serde(default)]
    pub ground_box: Option<[f64; 4]>,
    /// Shortest allowed link, in the target's units.
    #[serde(default)]
    pub min_link: Option<f64>,
    /// Also return the joints-versus-error front: the best verified solution at each joint
    /// count the atlas offers (with its own retrieval and refinement budget per class).
    #[serde(default)]
    pub front: bool,
    /// Units of the target's coordinates (`mm`, `cm`, `in`, ...), carried into every
    /// returned mechanism; `None`: unitless.
    #[serde(default)]
    pub units: Option<String>,
    /// Seconds from the start of the run after which refinement stops and the best
    /// verified solutions found so far are returned (the final check still runs, so a run
    /// ends a little later). `None`: no limit. With a limit the results depend on the
    /// machine's speed; without one they do not.
    #[serde(default)]
    pub time_limit_s: Option<f64>,
}

/// Largest [`SynthesisOptions::dense_oversampling`] accepted (denser only costs time).
pub const MAX_DENSE_OVERSAMPLING: usize = 10;

/// Longest time limit accepted, seconds (a day).
pub const MAX_TIME_LIMIT_S: f64 = 86_400.0;
/// Default smallest transmission angle, degrees (measured trade-off: docs/RESULTS.md).
pub const DEFAULT_MIN_TRANSMISSION_DEG: f64 = 10.0;
/// Default largest extent ratio (measured trade-off: docs/RESULTS.md).
pub const DEFAULT_MAX_EXTENT: f64 = 5.0;
/// Retrieval budget of each joint class of the front.
const FRONT_RETRIEVE: usize = 100;
/// A best verified fit worse than this (CD over the target's RMS radius: a tenth of its
/// size, plainly visible) also sends the reserve through refinement.
const POOR_FIT_CD: f64 = 0.1;
/// A best verified fit worse than this after the passes above (a twentieth of the target's
/// RMS radius, still visible) restarts the closest candidates: a restart refines only a
/// few, so it is spent on more than the plainly poor fits (K at `default`: CD 0.060 and
/// 0.069 with seeds 2 and 1, 0.043 with the others).
const RESTART_CD: f64 = 0.05;
/// How many of the closest candidates a fit above `RESTART_CD` refines again from moved
/// starts ...
const RESTART_CANDIDATES: usize = 3;
/// ... and from at most how many starts each (fewer once the fit is below it).
const RESTARTS: u64 = 6;
/// How many times `retrieve` a poor fit's wider look asks the retriever for.
const WIDEN_FACTOR: usize = 3;
/// The second opinion's stage 2 takes this many times `keep` candidates: where the first
/// retrieval failed, stage 1's short refinement ranks poorly, and the fits that end best can
/// lie beyond the first `keep` (`default` on K, seeds 0 and 2: CD 0.050 and 0.049 with
/// `keep`, 0.026 and 0.022 with twice it; docs/RESULTS.md).
const SECOND_OPINION_KEEP_FACTOR: usize = 2;

/// Factor on the buildability penalties in stage 1 (stage 2 has them in full).
///
/// Raw atlas mechanisms start with penalties of 2 to 4000 against fits of 0.3 to 0.7: at
/// full weight stage 1's ten iterations only cut the penalty (and worsened the fit), so its
/// ranking, which picks stage 2's candidates, sorted them by how buildable they happened to
/// be, and small changes of the start (the seed) reshuffled it. Stage 2 repairs large
/// violations within its first round. On the alphabet, seeds 0 to 4: mean CD 0.0125 at 1,
/// 0.0111 at 0.1, 0.0116 at 0.01 (docs/RESULTS.md).
const STAGE1_PENALTY_SCALE: f64 = 0.1;

/// The default's successive halving in stage 2: 200, 300 and 1000 of its 1500 iterations.
/// Most of the budget goes to the finalists, because they are far from converged at the
/// end: on the alphabet's hardest strokes the best candidate's objective still fell by a
/// fifth over the last hundred of 1000 iterations, and 200 / 300 / 1000 iterations beat
/// 200 / 300 / 500 by a third in mean CD over five seeds (docs/RESULTS.md).
fn default_round_shares() -> [f64; 2] {
    [2.0 / 15.0, 3.0 / 15.0]
}

/// The earlier successive halving (a fifth, then three tenths of the iterations), which
/// `fast` and `reference` keep.
const EARLIER_ROUND_SHARES: [f64; 2] = [0.2, 0.3];

/// Stage-2 candidates of the front's joint class `joints`: inversely proportional to the
/// joint count (a five-joint candidate costs about a quarter of a twenty-joint one, and small
/// mechanisms have fewer ways to fit), 12 for four-bars down to 3 for twenty joints.
fn front_keep(joints: usize) -> usize {
    (60 / joints.max(1)).clamp(3, 12)
}

/// Re-ranked candidates (stage 1) of the front's joint class `joints`.
fn front_rerank(joints: usize) -> usize {
    4 * front_keep(joints)
}

impl Default for SynthesisOptions {
    fn default() -> Self {
        Self {
            retrieve: 1500,
            rerank: 300,
            stage1_iterations: 10,
            stage1_steps: 200,
            keep: 30,
            stage2_iterations: 1500,
            stage2_steps: 1000,
            dense_oversampling: crate::objective::OD_OVERSAMPLING,
            finalists: None,
            stage2_round_shares: default_round_shares(),
            solutions: 5,
            max_joints: None,
            allow_mirror: true,
            od_weight: 5.0,
            chamfer_smoothing: 0.003,
            bfgs: BfgsOptions::default(),
            exclude_test_split: false,
            seed: 0,
            min_transmission_deg: DEFAULT_MIN_TRANSMISSION_DEG,
            max_extent: Some(DEFAULT_MAX_EXTENT),
            ground_box: None,
            min_link: None,
            front: false,
            units: None,
            time_limit_s: None,
        }
    }
}

impl SynthesisOptions {
    /// The named presets every front end offers, with a line saying what each is for (the
    /// first is the default).
    pub const PRESETS: [(&'static str, &'static str); 4] = [
        (
            "default",
            "about 5 s on two cores: 30 candidates refined, the best 10 of them 1500 iterations",
        ),
        (
            "fast",
            "about a second: 8 of 1000 retrieved candidates refined at 180 crank samples, the best 2 of them 1800 iterations, curves compared at 3 points per target point, for drawing and previews",
        ),
        (
            "thorough",
            "about half a minute: a wider retrieval, 150 candidates refined, the best 38 of them 2500 iterations",
        ),
        (
            "reference",
            "the LInK reference's schedule: keep 30, 150 iterations, OD weight 0.25, plain Chamfer",
        ),
    ];

    /// The options of a named preset ([`Self::PRESETS`]); `None` for an unknown name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "default" => Some(Self::default()),
            "fast" => Some(Self::fast()),
            "thorough" => Some(Self::thorough()),
            "reference" => Some(Self::reference()),
            _ => None,
        }
    }

    /// About a second per curve on two cores: 1000 retrieved, 60 re-ranked, the best 8 of
    /// stage 1 refined at 180 crank samples by successive halving over 1800 iterations (360
    /// for all 8, 540 for the best 4, 900 for the best 2), comparing curves at 3 dense points
    /// per target point instead of 5. Iterations pay more than crank
    /// samples here: against 500 iterations at 300 samples (the same second) the error on the
    /// alphabet's strokes fell about threefold. Once the objective cost about a quarter less
    /// per evaluation, the second held two more candidates and 600 more iterations, with the
    /// last round narrowed to 2: mean CD on the alphabet's strokes 0.0146 -> 0.0103 over seeds
    /// 0 and 1 (docs/RESULTS.md). The wider retrieval steadies the retracing strokes W and Y
    /// (CD 0.04 to 0.26 and 0.02 to 0.39 over five seeds with 600 retrieved); its re-ranking's
    /// cost is paid by refining only the sub-arcs still in contention. The coarser comparison
    /// costs both stages a sixth to a quarter per evaluation for much the same fit (3 points
    /// at 1600 iterations: mean CD on the strokes 0.0102 -> 0.0104 over seeds 0 and 1, micp8
    /// 0.0399 -> 0.0413; 2 points: 0.0121); 200 more iterations spend part of the time
    /// saved (strokes 0.0096, micp8 0.0409; median 0.80 s against 0.89 s before, the two run
    /// interleaved).
    pub fn fast() -> Self {
        Self {
            retrieve: 1000,
            rerank: 60,
            keep: 8,
            stage2_iterations: 1800,
            stage2_steps: 180,
            dense_oversampling: 3,
            finalists: Some(2),
            // Measured with 4 of 6 refined to the end: moving iterations from the first
            // rounds to the last made the alphabet's strokes worse (mean CD 0.0151 -> 0.0166
            // over five seeds, docs/RESULTS.md).
            stage2_round_shares: EARLIER_ROUND_SHARES,
            ..Self::default()
        }
    }

    /// About half a minute per curve on two cores: 4000 retrieved, 600 re-ranked, the best
    /// 150 of stage 1 refined by the default's successive halving over 2500 iterations (333,
    /// 500, 1667; against 400, 600, 1000 of 2000 the alphabet's six hardest strokes went
    /// from mean CD 0.0087 to 0.0067 in about the same time).
    pub fn thorough() -> Self {
        Self {
            retrieve: 4000,
            rerank: 600,
            keep: 150,
            stage2_iterations: 2500,
            ..Self::default()
        }
    }

    /// The LInK reference's test schedule: 30 candidates x 150 iterations in stage 2, the
    /// paper's objective weights (OD weight 0.25, plain Chamfer distance).
    pub fn reference() -> Self {
        Self {
            keep: 30,
            stage2_iterations: 150,
            stage2_steps: 2000,
            stage2_round_shares: EARLIER_ROUND_SHARES,
            od_weight: 0.25,
            chamfer_smoothing: 0.0,
            ..Self::default()
        }
    }

    /// Checks every value before any work, naming the option and its range.
    pub fn validate(&self) -> Result<()> {
        let bad = |option: &'static str, message: String| Err(Error::Options { option, message });
        for (name, value) in [
            ("retrieve", self.retrieve),
            ("rerank", self.rerank),
            ("keep", self.keep),
            ("solutions", self.solutions),
            ("finalists", self.finalists.unwrap_or(1)),
        ] {
            if value == 0 {
                return bad(name, format!("{name} must be at least 1"));
            }
        }
        let [first, second] = self.stage2_round_shares;
        if !(first > 0.0 && second > 0.0 && first + second < 1.0) {
            return bad(
                "stage2_round_shares",
                format!(
                    "stage2_round_shares must be two shares above 0 that sum to less than 1, got {first} and {second}"
                ),
            );
        }
        if !(1..=MAX_DENSE_OVERSAMPLING).contains(&self.dense_oversampling) {
            return bad(
                "dense_oversampling",
                format!(
                    "dense_oversampling must be in 1..={MAX_DENSE_OVERSAMPLING}, got {}",
                    self.dense_oversampling
                ),
            );
        }
        const MAX_STEPS: usize = 100_000;
        for (name, value) in [
            ("stage1_steps", self.stage1_steps),
            ("stage2_steps", self.stage2_steps),
        ] {
            if !(8..=MAX_STEPS).contains(&value) {
                return bad(
                    name,
                    format!("{name} must be in 8..={MAX_STEPS}, got {value}"),
                );
            }
        }
        if let Some(m) = self.max_joints
            && !(4..=linksmith_mech::MAX_JOINTS).contains(&m)
        {
            return bad(
                "max_joints",
                format!(
                    "max_joints must be in 4..={}, got {m}",
                    linksmith_mech::MAX_JOINTS
                ),
            );
        }
        for (name, value) in [
            ("od_weight", self.od_weight),
            ("chamfer_smoothing", self.chamfer_smoothing),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return bad(
                    name,
                    format!("{name} must be a finite number >= 0, got {value}"),
                );
            }
        }
        if !(0.0..=60.0).contains(&self.min_transmission_deg) {
            return bad(
                "min_transmission",
                format!(
                    "min_transmission must be in 0..=60 degrees, got {}",
                    self.min_transmission_deg
                ),
            );
        }
        if let Some(k) = self.max_extent
            && !(k.is_finite() && k >= 1.0)
        {
            return bad(
                "max_extent",
                format!(
                    "max_extent must be a finite ratio >= 1 (the traced path alone fills the target's box), got {k}"
                ),
            );
        }
        if let Some([x0, y0, x1, y1]) = self.ground_box
            && !([x0, y0, x1, y1].iter().all(|v| v.is_finite()) && x0 < x1 && y0 < y1)
        {
            return bad(
                "ground_box",
                format!(
                    "ground_box must be finite x0,y0,x1,y1 with x0 < x1 and y0 < y1, got {x0},{y0},{x1},{y1}"
                ),
            );
        }
        if let Some(l) = self.min_link
            && !(l.is_finite() && l > 0.0)
        {
            return bad(
                "min_link",
                format!("min_link must be a positive length, got {l}"),
            );
        }
        if let Some(limit) = self.time_limit_s
            && !(limit.is_finite() && limit > 0.0 && limit <= MAX_TIME_LIMIT_S)
        {
            return bad(
                "time_limit",
                format!(
                    "the time limit must be more than 0 and at most {MAX_TIME_LIMIT_S} seconds, got {limit}"
                ),
            );
        }
        if let Some(units) = &self.units
            && (units.is_empty()
                || units.len() > 16
                || !units.chars().all(|c| c.is_ascii_alphanumeric()))
        {
            return bad(
                "units",
                format!("units must be a short unit name such as mm, cm, m or in, got {units:?}"),
            );
        }
        Ok(())
    }
}

/// Seconds per stage.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timings {
    /// Retrieval and re-ranking (the second opinion's, the reserve's and the wider look's
    /// included).
    pub retrieval_s: f64,
    /// First BFGS stage.
    pub stage1_s: f64,
    /// Second BFGS stage and the final check.
    pub stage2_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// A refined, verified mechanism.
#[derive(Debug, Clone)]
pub struct Solution {
    /// In the target's own coordinates, with `crank_angle_range` set.
    pub mechanism: Mechanism,
    /// Chamfer distance in the target's units.
    pub cd: f64,
    /// Ordered distance (with `2 pi`) in the target's units squared.
    pub od: f64,
    /// CD divided by the target's RMS radius.
    pub cd_normalized: f64,
    /// OD divided by the target's RMS radius squared.
    pub od_normalized: f64,
    /// Atlas entry it grew from.
    pub atlas_index: usize,
    /// Whether that entry was mirrored.
    pub mirrored: bool,
    /// Objective after each BFGS iteration (both stages).
    pub history: Vec<f64>,
    /// Smallest transmission angle over the motion and every dyad, degrees (0..90),
    /// certified between the check samples.
    pub min_transmission_deg: f64,
    /// Diagonal of the box holding every joint over the motion / the target box's diagonal.
    pub extent_ratio: f64,
    /// Shortest link, in the target's units.
    pub min_link_length: f64,
    /// What solutions are ranked by, lower first: a floor-free Chamfer distance (point to
    /// polyline) plus the weighted ordered distance, both normalised by the target's size.
    pub rank: f64,
}

impl Solution {
    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.mechanism.joint_count()
    }
}

/// A retrieved candidate as shown in reports.
#[derive(Debug, Clone)]
pub struct CandidateView {
    /// Atlas entry.
    pub atlas_index: usize,
    /// Mean squared residual of its registration at full resolution (unit-RMS units).
    pub residual: f64,
    /// Mirrored match.
    pub mirrored: bool,
    /// Its traced curve in the working frame (the target has unit RMS radius there).
    pub traced: Vec<[f64; 2]>,
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct SynthesisResult {
    /// Best first, distinct.
    pub solutions: Vec<Solution>,
    /// Seconds per stage.
    pub timings: Timings,
    /// The best re-ranked candidates (at most 12), for reports.
    pub candidates: Vec<CandidateView>,
    /// How many candidates each stage worked on.
    pub counts: StageCounts,
    /// With [`SynthesisOptions::front`]: the best verified solution at each joint count,
    /// fewest joints first.
    pub front: Vec<Solution>,
}

/// Candidate counts per stage.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StageCounts {
    /// Returned by the retriever (distinct candidates over every retrieval of the run).
    pub retrieved: usize,
    /// Refined in stage 1 (feasible starts).
    pub stage1: usize,
    /// Refined in stage 2.
    pub stage2: usize,
    /// Objective evaluations (each a simulation with its gradient) spent in stage 1, over
    /// every candidate: where refinement time goes.
    pub stage1_evaluations: usize,
    /// Objective evaluations spent in stage 2.
    pub stage2_evaluations: usize,
    /// Passed the final 2000-step check.
    pub verified: usize,
    /// Refined candidates refused by the final check, by reason.
    pub rejected: Rejections,
    /// Candidates of the second retriever (the exact one, for an open target retrieved by
    /// the learned one) refined because none of the first ones passed the final check or
    /// only poor fits did, twice `keep` of them in stage 2 (0: not needed, or no second
    /// retriever); included in `stage1`.
    pub second_opinion: usize,
    /// Candidates of the reserve refined because none of the first ones passed the final
    /// check or only poor fits did (CD above a tenth of the target's RMS radius; 0: the first
    /// ones sufficed, or there was no reserve); included in `stage1`.
    pub rescued: usize,
    /// Candidates of the first list refined once more from starts moved as the next seed
    /// moves them, because the best fit was still poor after the first list and the reserve
    /// (0: not needed); included in `stage1`.
    pub retried: usize,
    /// Candidates of a wider retrieval (`WIDEN_FACTOR` times `retrieve`, those not refined
    /// before) refined because the best fit was still poor after the retry (0: not needed);
    /// included in `stage1`.
    pub widened: usize,
    /// Refinements of the closest candidates from further moved starts (up to
    /// `RESTART_CANDIDATES` candidates, `RESTARTS` starts each), because the best fit was
    /// still above CD 0.05 (`RESTART_CD`) after the passes before (0: not needed); included
    /// in `stage1`.
    pub restarted: usize,
}

/// Why refined candidates were refused by the final check.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Rejections {
    /// Locked at a check angle, or passed a dead centre between check angles.
    pub locked: usize,
    /// A dyad came closer to collinear than the smallest transmission angle.
    pub transmission: usize,
    /// The motion's box exceeded the largest extent.
    pub extent: usize,
    /// A fixed pivot lay outside the ground box.
    pub ground_box: usize,
    /// A link was shorter than the shortest link allowed.
    pub min_link: usize,
    /// The largest worst transmission angle (degrees) among the candidates refused for it:
    /// how far `--min-transmission` would have to come down for one of them to pass.
    pub best_refused_transmission_deg: Option<f64>,
    /// The smallest extent ratio among the candidates refused for their extent.
    pub least_refused_extent_ratio: Option<f64>,
}

impl Rejections {
    fn add(&mut self, other: &Rejections) {
        self.locked += other.locked;
        self.transmission += other.transmission;
        self.extent += other.extent;
        self.ground_box += other.ground_box;
        self.min_link += other.min_link;
        self.best_refused_transmission_deg = merge_option(
            self.best_refused_transmission_deg,
            other.best_refused_transmission_deg,
            f64::max,
        );
        self.least_refused_extent_ratio = merge_option(
            self.least_refused_extent_ratio,
            other.least_refused_extent_ratio,
            f64::min,
        );
    }

    /// What the user could relax, with the refused candidates' best figures (when every
    /// candidate was refused).
    fn advice(&self, limits: &Limits) -> String {
        let mut hints = Vec::new();
        if let Some(deg) = self.best_refused_transmission_deg {
            // Rounded down, so that a figure just below the limit never reads as the limit.
            let deg = (deg * 10.0).floor() / 10.0;
            hints.push(format!(
                "the best refused candidate keeps its dyads {deg:.1} degrees from collinear \
                 (--min-transmission is {})",
                limits.min_transmission_deg
            ));
        }
        if let (Some(ratio), Some(limit)) = (self.least_refused_extent_ratio, limits.max_extent) {
            // Rounded up, so that a figure just above the limit never reads as the limit.
            let ratio = (ratio * 10.0).ceil() / 10.0;
            hints.push(format!(
                "the most compact refused candidate spans {ratio:.1}x the target's box \
                 (--max-extent is {limit})"
            ));
        }
        if hints.is_empty() {
            String::new()
        } else {
            format!(
                "; {}: relax these limits to get a solution",
                hints.join(", ")
            )
        }
    }

    fn describe(&self) -> String {
        let parts: Vec<String> = [
            ("locked or passed a dead centre", self.locked),
            ("below the smallest transmission angle", self.transmission),
            ("beyond the largest extent", self.extent),
            ("a fixed pivot outside the ground box", self.ground_box),
            ("a link shorter than the shortest allowed", self.min_link),
        ]
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(what, n)| format!("{n} {what}"))
        .collect();
        if parts.is_empty() {
            "none refused".into()
        } else {
            parts.join(", ")
        }
    }
}

/// `pick(a, b)` when both are present, else whichever is.
fn merge_option(a: Option<f64>, b: Option<f64>, pick: fn(f64, f64) -> f64) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(pick(a, b)),
        (a, b) => a.or(b),
    }
}

/// Progress events for a caller's progress bar.
#[derive(Debug, Clone)]
pub enum Event {
    /// A stage begins with this many work items.
    Stage {
        /// Stage name.
        name: &'static str,
        /// Work items.
        total: usize,
    },
    /// Work items finished.
    Advance(usize),
    /// The best re-ranked candidates (the same at most 12 as
    /// [`SynthesisResult::candidates`]), once retrieval and re-ranking are over: a live view
    /// can show what refinement starts from.
    Candidates(Vec<CandidateView>),
    /// The best objective value (working frame) among the candidates the current
    /// refinement stage (or stage-2 round) has finished so far; sent each time it improves.
    Objective {
        /// Stage name.
        stage: &'static str,
        /// Best objective so far in this stage.
        best: f64,
    },
    /// A better verified solution than any sent before: checked like the final solutions
    /// (certified motion, every limit), at the end of stage 1 and of each stage-2 round but
    /// the last (the final check comes right after it). A caller can show it while
    /// refinement goes on; the run returns it, or a better one.
    Best {
        /// The solution.
        solution: Box<Solution>,
        /// Seconds since the run started.
        elapsed_s: f64,
    },
    /// The final check is over: `verified` of the `checked` refined candidates passed it.
    Verified {
        /// Candidates checked.
        checked: usize,
        /// Candidates that passed.
        verified: usize,
    },
}

struct Seed {
    atlas_index: usize,
    mirrored: bool,
    linkage: Linkage,
    mechanism: Mechanism,
    /// Where refinement started (the fallback when a coarse stage ends in a configuration
    /// that locks between its samples).
    start: Vec<f64>,
    state: State,
}

/// The buildability limits of a run in both frames: the working frame for the objective's
/// penalties, the target's units for the final check.
struct Limits {
    min_transmission_deg: f64,
    max_extent: Option<f64>,
    ground_box: Option<[f64; 4]>,
    min_link: Option<f64>,
    /// Diagonal of the raw target's box, target units.
    target_diagonal: f64,
    penalties: Penalties,
}

impl Limits {
    fn new(target: &Target, options: &SynthesisOptions) -> Self {
        let (lo, hi) = bounding_box(&target.raw);
        let target_diagonal = (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
        let to_working = target.to_user.inverse();
        let working_box = options.ground_box.map(|[x0, y0, x1, y1]| {
            let (a, b) = (to_working.apply([x0, y0]), to_working.apply([x1, y1]));
            [
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[0].max(b[0]),
                a[1].max(b[1]),
            ]
        });
        let penalties = Penalties::for_constraints(
            options.min_transmission_deg,
            options
                .max_extent
                .map(|k| k * target_diagonal / target.scale),
            working_box,
            options.min_link.map(|l| l / target.scale),
        );
        Self {
            min_transmission_deg: options.min_transmission_deg,
            max_extent: options.max_extent,
            ground_box: options.ground_box,
            min_link: options.min_link,
            target_diagonal,
            penalties,
        }
    }
}

/// `(min, max)` corners of the points' box.
fn bounding_box(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

type Ranked = (f64, usize, linksmith_curve::Registration);

/// Runs the whole pipeline on a prepared target.
pub fn synthesize(
    target: &Target,
    atlas: &Atlas,
    retriever: &dyn Retriever,
    second_opinion: Option<&dyn Retriever>,
    options: &SynthesisOptions,
    progress: &(dyn Fn(Event) + Sync),
    cancel: &AtomicBool,
) -> Result<SynthesisResult> {
    options.validate()?;
    let started = Instant::now();
    // The objective's dense target at the run's comparison density (`Target::new` builds it
    // at the default one).
    let resampled;
    let target = if options.dense_oversampling == crate::objective::OD_OVERSAMPLING {
        target
    } else {
        resampled = target.with_oversampling(options.dense_oversampling);
        &resampled
    };
    let deadline = options
        .time_limit_s
        .map(|s| started + std::time::Duration::from_secs_f64(s));
    let check_cancel = || cancelled(cancel);
    let limits = Limits::new(target, options);

    // Retrieval, then re-ranking by the exact registration at full resolution.
    progress(Event::Stage {
        name: "retrieval",
        total: 1,
    });
    let query = Query {
        curve: target.query.clone(),
        target: target.points.clone(),
        closed: target.closed,
        max_joints: options.max_joints,
        min_joints: None,
        allow_mirror: options.allow_mirror,
        exclude_test_split: options.exclude_test_split,
    };
    let retrieved = retriever.retrieve(atlas, &query, options.retrieve)?;
    // Every atlas index any retrieval of the run returned (the count reported).
    let mut seen: std::collections::HashSet<usize> =
        retrieved.iter().map(|c| c.atlas_index).collect();
    let (mut ranked, reserve) = rerank(
        target,
        atlas,
        &retrieved,
        options,
        options.rerank,
        &limits,
        cancel,
    );
    check_cancel()?;
    // The reserve leaves out what this first list holds, not the front's additions.
    let first_listed = ranked.len();

    // The front: a retrieval and re-ranking budget of its own for every joint class, so
    // that small mechanisms get refined even where larger ones fit better.
    let classes = if options.front {
        joint_classes(atlas, options.max_joints)
    } else {
        Vec::new()
    };
    for &class in &classes {
        let class_query = Query {
            max_joints: Some(class),
            min_joints: Some(class),
            ..query.clone()
        };
        let found = match retriever.retrieve(atlas, &class_query, FRONT_RETRIEVE) {
            Ok(found) => found,
            Err(linksmith_retrieve::Error::NothingEligible { .. }) => continue,
            Err(error) => return Err(error.into()),
        };
        seen.extend(found.iter().map(|c| c.atlas_index));
        let (class_ranked, _) = rerank(
            target,
            atlas,
            &found,
            options,
            front_rerank(class),
            &limits,
            cancel,
        );
        check_cancel()?;
        for entry in class_ranked {
            if !ranked.iter().any(|r| r.1 == entry.1) {
                ranked.push(entry);
            }
        }
    }
    progress(Event::Advance(1));
    let retrieval_s = started.elapsed().as_secs_f64();
    check_cancel()?;

    let candidates: Vec<CandidateView> = ranked
        .iter()
        .take(12)
        .map(|(residual, index, registration)| {
            let inverse = registration.inverse().then(&target.registration_to_working);
            CandidateView {
                atlas_index: *index,
                residual: *residual,
                mirrored: registration.mirrored,
                traced: atlas
                    .curve(*index)
                    .iter()
                    .map(|p| inverse.apply([f64::from(p[0]), f64::from(p[1])]))
                    .collect(),
            }
        })
        .collect();
    progress(Event::Candidates(candidates.clone()));

    let run = Run {
        target,
        options,
        limits: &limits,
        started,
        progress,
        cancel,
        deadline,
    };
    let mut pass = run.refine_and_check(atlas, &ranked)?;
    let first_stage1 = pass.stage1;
    // What sends a run on to each next pass below: no fit so far within `cd` (or none), and
    // time left under the limit.
    let worse_than = |pass: &Pass, cd: f64| {
        best_fit(&pass.solutions) > cd && deadline.is_none_or(|d| Instant::now() < d)
    };
    let still_poor = |pass: &Pass| worse_than(pass, POOR_FIT_CD);
    // Nothing passed, or only poor fits: the reserve's compact candidates get the same
    // refinement once (a stroke whose best fits all sprawl, like a straight line fitted by a
    // flat stretch of a large loop, where the few candidates that pass were pulled in to
    // fit), unless the time limit is already up.
    let mut rescued = 0;
    // Every list entry refined so far (the front's too), by atlas index: the second opinion
    // and the wider look skip them, the restarts take theirs.
    let mut refined: std::collections::HashMap<usize, Ranked> = Default::default();
    for entry in &ranked {
        refined.entry(entry.1).or_insert(*entry);
    }
    // Only poor fits: the retrieval may have missed the shape, so the second retriever's
    // candidates (those not refined yet) are re-ranked and refined as the first list was,
    // before the passes below look deeper into the first retrieval. The learned retriever's
    // partial-curve match misses X, whose stroke runs out and back twice: `default` on X
    // ends at CD 0.71 from its first 1500 candidates and 0.28 to 0.72 after every pass
    // below, against 0.008 from the exact retriever's 1500 (docs/RESULTS.md).
    let mut second_opinion_count = 0;
    if let Some(other) = second_opinion
        && still_poor(&pass)
    {
        let wider_stage2 = SynthesisOptions {
            keep: SECOND_OPINION_KEEP_FACTOR * options.keep,
            ..options.clone()
        };
        let second = Run {
            options: &wider_stage2,
            ..run
        }
        .refine_fresh(
            atlas,
            other,
            &query,
            options.retrieve,
            &mut seen,
            &mut refined,
        )?;
        second_opinion_count = second.stage1;
        pass.add(second);
    }
    if let Some(reserve) = reserve
        && still_poor(&pass)
    {
        let ranking = Instant::now();
        let reserve = reserve.rank(
            &ranked[..first_listed],
            target,
            atlas,
            options,
            &limits,
            cancel,
        );
        check_cancel()?;
        pass.retrieval_s += ranking.elapsed().as_secs_f64();
        for entry in &reserve {
            // The first list's entry stays where the reserve repeats one of the front's.
            refined.entry(entry.1).or_insert(*entry);
        }
        if !reserve.is_empty() {
            let second = run.refine_and_check(atlas, &reserve)?;
            rescued = second.stage1;
            pass.add(second);
        }
    }
    // Still only poor fits: the same list once more from starts moved as the next seed moves
    // them. A stroke that retraces its arms (K, X) can end far off from one placement of its
    // starts and close from another (`thorough` on K: CD 0.18 with seed 0, 0.012 to 0.040
    // with seeds 1 to 4; docs/RESULTS.md). Runs spend this only where the answer is plainly
    // off, and not past the time limit.
    let mut retried = 0;
    if first_stage1 > 0 && still_poor(&pass) {
        let again = run.refine_and_check_moved(atlas, &ranked, 1)?;
        retried = again.stage1;
        pass.add(again);
    }
    // Still only poor fits: the fits within the limits may lie deeper in the retrieval's
    // order than the first list reached (`thorough`'s 4000 retrieved hold K's best). The
    // retriever is asked for WIDEN_FACTOR times as many candidates, and those not refined
    // yet are re-ranked and refined as the first list was. Before the second opinion, K and
    // X came this far on the alphabet (`default` on K, seeds 0 to 4: CD 0.17, 0.24, 0.06,
    // 0.24, 0.04 before, 0.18, 0.07, 0.06, 0.04, 0.04 with it; `thorough` on X, 12000
    // retrieved: 0.78 -> 0.040); with it, no letter does at any preset over five seeds
    // (docs/RESULTS.md), so this pass serves targets that neither retriever fits.
    let mut widened = 0;
    if first_stage1 > 0 && still_poor(&pass) {
        let deeper = run.refine_fresh(
            atlas,
            retriever,
            &query,
            WIDEN_FACTOR * options.retrieve,
            &mut seen,
            &mut refined,
        )?;
        widened = deeper.stage1;
        pass.add(deeper);
    }
    // A best fit still above RESTART_CD: the candidates that came closest are refined
    // again from several moved starts each. The same candidate can end far off from one
    // start and close from another (`default` on K: atlas mechanism 980705 ends at CD 0.17
    // with seed 0 and 0.020 with seed 6).
    let mut restarted = 0;
    if first_stage1 > 0 && worse_than(&pass, RESTART_CD) {
        let mut closest: Vec<(f64, usize)> = pass
            .solutions
            .iter()
            .map(|(_, solution)| (solution.cd_normalized, solution.atlas_index))
            .collect();
        closest.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut chosen: Vec<Ranked> = Vec::new();
        for (_, index) in closest {
            if chosen.len() == RESTART_CANDIDATES {
                break;
            }
            if let Some(entry) = refined.get(&index)
                && !chosen.iter().any(|kept| kept.1 == index)
            {
                chosen.push(*entry);
            }
        }
        for offset in 0..RESTARTS {
            if chosen.is_empty() || !worse_than(&pass, RESTART_CD) {
                break;
            }
            let again = run.refine_and_check_moved(atlas, &chosen, 2 + offset)?;
            restarted += again.stage1;
            pass.add(again);
        }
    }

    let mut solutions = std::mem::take(&mut pass.solutions);
    solutions.sort_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1.atlas_index.cmp(&b.1.atlas_index))
    });
    let front: Vec<Solution> = classes
        .iter()
        .filter_map(|&class| {
            solutions
                .iter()
                .find(|(_, s)| s.joints() == class)
                .map(|(_, s)| s.clone())
        })
        .collect();
    drop_far_worse_alternatives(&mut solutions);
    let mut distinct: Vec<Solution> = Vec::new();
    for (_, solution) in solutions {
        if distinct.len() >= options.solutions {
            break;
        }
        if !distinct.iter().any(|kept| near_copy(kept, &solution)) {
            distinct.push(solution);
        }
    }
    if distinct.is_empty() {
        return Err(Error::NoSolution(format!(
            "{} retrieved, {} refined, {} checked at {} angles and between them: {}{}",
            seen.len(),
            pass.stage1,
            pass.stage2,
            crate::score::CHECK_STEPS,
            pass.rejected.describe(),
            pass.rejected.advice(&limits),
        )));
    }
    Ok(SynthesisResult {
        solutions: distinct,
        timings: Timings {
            retrieval_s: retrieval_s + pass.retrieval_s,
            stage1_s: pass.stage1_s,
            stage2_s: pass.stage2_s,
            total_s: started.elapsed().as_secs_f64(),
        },
        candidates,
        counts: StageCounts {
            retrieved: seen.len(),
            stage1: pass.stage1,
            stage2: pass.stage2,
            stage1_evaluations: pass.stage1_evaluations,
            stage2_evaluations: pass.stage2_evaluations,
            verified: pass.verified,
            rejected: pass.rejected,
            second_opinion: second_opinion_count,
            rescued,
            retried,
            widened,
            restarted,
        },
        front,
    })
}

/// A returned alternative may be up to this many times the best solution's CD off ...
const ALTERNATIVE_FACTOR: f64 = 5.0;
/// ... or this far (CD over the target's RMS radius: a deviation that starts to show).
const ALTERNATIVE_FLOOR_CD: f64 = 0.02;

/// Drops the solutions far worse than the best: CD above both [`ALTERNATIVE_FACTOR`] times
/// the best's and [`ALTERNATIVE_FLOOR_CD`]. A candidate stopped early in successive halving
/// can pass the check without tracing the target (`fast` on the heart returned three at CD
/// 0.08 to 0.09 of its size beside its best at 0.0017), and such an alternative only
/// misleads; alternatives of similar quality are kept whatever the best's.
fn drop_far_worse_alternatives(solutions: &mut Vec<(f64, Solution)>) {
    let limit = (ALTERNATIVE_FACTOR * best_fit(solutions)).max(ALTERNATIVE_FLOOR_CD);
    solutions.retain(|(_, solution)| solution.cd_normalized <= limit);
}

/// The best normalised CD among `solutions` (infinite when there are none).
fn best_fit(solutions: &[(f64, Solution)]) -> f64 {
    solutions
        .iter()
        .map(|(_, solution)| solution.cd_normalized)
        .fold(f64::INFINITY, f64::min)
}

/// `Err(Cancelled)` once `cancel` is set.
fn cancelled(cancel: &AtomicBool) -> Result<()> {
    if cancel.load(Ordering::Relaxed) {
        Err(Error::Cancelled)
    } else {
        Ok(())
    }
}

/// What one refinement pass needs besides its candidates.
struct Run<'a> {
    target: &'a Target,
    options: &'a SynthesisOptions,
    limits: &'a Limits,
    started: Instant,
    progress: &'a (dyn Fn(Event) + Sync),
    cancel: &'a AtomicBool,
    deadline: Option<Instant>,
}

/// The outcome of refining one list of ranked candidates.
#[derive(Default)]
struct Pass {
    /// Verified solutions (with their rank), final forms and the better anytime snapshots.
    solutions: Vec<(f64, Solution)>,
    rejected: Rejections,
    stage1: usize,
    stage2: usize,
    stage1_evaluations: usize,
    stage2_evaluations: usize,
    verified: usize,
    /// The retrieval and re-ranking that made the list, for the passes after the first.
    retrieval_s: f64,
    stage1_s: f64,
    /// Stage 2 and the final check.
    stage2_s: f64,
}

impl Pass {
    fn add(&mut self, other: Pass) {
        self.solutions.extend(other.solutions);
        self.rejected.add(&other.rejected);
        self.stage1 += other.stage1;
        self.stage2 += other.stage2;
        self.stage1_evaluations += other.stage1_evaluations;
        self.stage2_evaluations += other.stage2_evaluations;
        self.verified += other.verified;
        self.retrieval_s += other.retrieval_s;
        self.stage1_s += other.stage1_s;
        self.stage2_s += other.stage2_s;
    }
}

impl Run<'_> {
    /// [`Self::refine_and_check`] from the starts that the options' seed advanced by
    /// `seed_offset` gives (jittered; never the unjittered seed 0).
    fn refine_and_check_moved(
        &self,
        atlas: &Atlas,
        ranked: &[Ranked],
        seed_offset: u64,
    ) -> Result<Pass> {
        let moved = SynthesisOptions {
            seed: self.options.seed.wrapping_add(seed_offset).max(1),
            ..self.options.clone()
        };
        Run {
            options: &moved,
            ..*self
        }
        .refine_and_check(atlas, ranked)
    }

    /// Asks `retriever` for `count` candidates (adding them to `seen`), re-ranks those not in
    /// `refined` into a list of `rerank` and sends it through [`Self::refine_and_check`],
    /// adding its entries to `refined` (an empty pass when no candidate was left to refine).
    fn refine_fresh(
        &self,
        atlas: &Atlas,
        retriever: &dyn Retriever,
        query: &Query,
        count: usize,
        seen: &mut std::collections::HashSet<usize>,
        refined: &mut std::collections::HashMap<usize, Ranked>,
    ) -> Result<Pass> {
        let started = Instant::now();
        let mut found = retriever.retrieve(atlas, query, count)?;
        cancelled(self.cancel)?;
        seen.extend(found.iter().map(|c| c.atlas_index));
        found.retain(|candidate| !refined.contains_key(&candidate.atlas_index));
        let (list, _) = rerank(
            self.target,
            atlas,
            &found,
            self.options,
            self.options.rerank,
            self.limits,
            self.cancel,
        );
        cancelled(self.cancel)?;
        let retrieval_s = started.elapsed().as_secs_f64();
        let mut pass = if list.is_empty() {
            Pass::default()
        } else {
            self.refine_and_check(atlas, &list)?
        };
        pass.retrieval_s += retrieval_s;
        refined.extend(list.iter().map(|entry| (entry.1, *entry)));
        Ok(pass)
    }

    /// Stage 1 on every ranked candidate, stage 2 on the best `keep` (with the front, also
    /// the best few of every joint class), then the final check.
    fn refine_and_check(&self, atlas: &Atlas, ranked: &[Ranked]) -> Result<Pass> {
        let Run {
            target,
            options,
            limits,
            started,
            progress,
            cancel,
            deadline,
        } = *self;
        let check_cancel = || cancelled(cancel);
        // Seeds: each atlas mechanism moved into the working frame.
        let seeds: Vec<Seed> = ranked
            .par_iter()
            .map(|(_, index, registration)| {
                let mechanism = working_mechanism(atlas, *index, registration, target)?;
                let mechanism = if options.seed == 0 {
                    mechanism
                } else {
                    jittered(&mechanism, options.seed, *index).unwrap_or(mechanism)
                };
                let linkage = Linkage::new(&mechanism);
                let mut x: Vec<f64> = mechanism.positions().iter().flatten().copied().collect();
                if !target.closed {
                    let [start, end] = FftEngine::with_thread_local(|engine| {
                        initial_range(engine, &mechanism, &linkage, target)
                    })?;
                    x.extend([start, end]);
                }
                Some(Seed {
                    atlas_index: *index,
                    mirrored: registration.mirrored,
                    linkage,
                    mechanism,
                    start: x.clone(),
                    state: State::new(x),
                })
            })
            .flatten()
            .collect();

        // Stage 1.
        let stage1_started = Instant::now();
        let mut seeds = refine_all(
            seeds,
            target,
            options.stage1_steps,
            options.stage1_iterations,
            options,
            &limits.penalties.scaled(STAGE1_PENALTY_SCALE),
            "stage 1",
            progress,
            cancel,
            deadline,
        );
        check_cancel()?;
        let stage1_evaluations: usize = seeds.iter().map(|s| s.state.evaluations).sum();
        seeds.retain(|s| s.state.value.is_finite());
        let stage1_count = seeds.len();
        seeds.sort_by(by_value);
        // The best `keep` overall, and with the front the best few of every joint class.
        let mut per_class = [0usize; linksmith_mech::MAX_JOINTS + 1];
        let seeds: Vec<Seed> = seeds
            .into_iter()
            .enumerate()
            .filter_map(|(rank, seed)| {
                let class = seed.mechanism.joint_count().min(linksmith_mech::MAX_JOINTS);
                let take =
                    rank < options.keep || (options.front && per_class[class] < front_keep(class));
                take.then(|| {
                    per_class[class] += 1;
                    seed
                })
            })
            .collect();
        let stage1_s = stage1_started.elapsed().as_secs_f64();
        let mut anytime = Anytime::default();
        anytime.check(&seeds, target, options, limits, started, progress);

        // Stage 2.
        let stage2_started = Instant::now();
        let mut seeds = seeds;
        for seed in &mut seeds {
            seed.state.reset_objective();
        }
        let stage2_count = seeds.len();
        let evaluations_before_stage2: usize = seeds.iter().map(|s| s.state.evaluations).sum();
        let seeds = stage2(
            seeds,
            target,
            options,
            limits,
            &mut anytime,
            started,
            progress,
            cancel,
            deadline,
        )?;
        let stage2_evaluations = seeds
            .iter()
            .map(|s| s.state.evaluations)
            .sum::<usize>()
            .saturating_sub(evaluations_before_stage2);

        // Final check at 2000 angles in the user's units, certified between them.
        progress(Event::Stage {
            name: "check",
            total: seeds.len(),
        });
        let finished: Vec<std::result::Result<(f64, Solution), Rejections>> = seeds
            .par_iter()
            .map(|seed| {
                let outcome = finish(seed, target, options, limits);
                progress(Event::Advance(1));
                outcome
            })
            .collect();
        let mut rejected = Rejections::default();
        let mut solutions: Vec<(f64, Solution)> = Vec::new();
        for outcome in finished {
            match outcome {
                Ok(solution) => solutions.push(solution),
                Err(reason) => rejected.add(&reason),
            }
        }
        let verified = solutions.len();
        // A candidate checked on the way that ended worse (or refused) keeps its better form.
        for (rank, snapshot) in anytime.snapshots {
            keep_better(&mut solutions, rank, snapshot);
        }
        progress(Event::Verified {
            checked: seeds.len(),
            verified,
        });
        Ok(Pass {
            solutions,
            rejected,
            stage1: stage1_count,
            stage2: stage2_count,
            stage1_evaluations,
            stage2_evaluations,
            verified,
            retrieval_s: 0.0,
            stage1_s,
            stage2_s: stage2_started.elapsed().as_secs_f64(),
        })
    }
}

/// The joint counts present in the atlas (at most `max_joints`), fewest first.
fn joint_classes(atlas: &Atlas, max_joints: Option<usize>) -> Vec<usize> {
    let mut present = [false; linksmith_mech::MAX_JOINTS + 1];
    for index in 0..atlas.len() {
        present[atlas.joint_count(index).min(linksmith_mech::MAX_JOINTS)] = true;
    }
    (0..present.len())
        .filter(|&n| present[n] && max_joints.is_none_or(|m| n <= m))
        .collect()
}

/// A plain name for a front entry with `joints` joints ("four-bar" for 5: a four-bar with a
/// coupler point, "six-bar" for 7, ...), the same for every front end.
pub fn class_name(joints: usize) -> String {
    match joints {
        5 => "four-bar".into(),
        7 => "six-bar".into(),
        9 => "eight-bar".into(),
        11 => "ten-bar".into(),
        13 => "twelve-bar".into(),
        n => format!("{n}-joint linkage"),
    }
}

/// Atlas entry `index` moved into the working frame by its registration.
fn working_mechanism(
    atlas: &Atlas,
    index: usize,
    registration: &linksmith_curve::Registration,
    target: &Target,
) -> Option<Mechanism> {
    let mechanism = atlas.mechanism(index);
    let frame = atlas.curve_frame(index);
    let normalise = Similarity {
        translation: [
            -frame.centroid[0] / frame.scale,
            -frame.centroid[1] / frame.scale,
        ],
        scale: 1.0 / frame.scale,
        angle: 0.0,
        mirrored: false,
    };
    let to_working = normalise
        .then(&registration.inverse())
        .then(&target.registration_to_working);
    let positions = to_working.apply_all(mechanism.positions());
    mechanism.with_positions(positions).ok()
}

/// Registers every retrieved candidate onto the target at full resolution and keeps the
/// best `count`, best first: a closed target onto the whole loop (sub-point offset
/// refined), an open stroke onto the sub-arc it fits best (residual in the stroke's units). With a largest extent, candidates
/// whose registered mechanism sprawls beyond it rank lower: their residual is multiplied by
/// `(1 + excess)^2`, `excess` the relative overshoot of the extent limit.
///
/// Also returns the [`Reserve`] (none without an extent limit): the registrations the
/// first list passed over, for the rescue.
fn rerank(
    target: &Target,
    atlas: &Atlas,
    retrieved: &[linksmith_retrieve::Candidate],
    options: &SynthesisOptions,
    count: usize,
    limits: &Limits,
    cancel: &AtomicBool,
) -> (Vec<Ranked>, Option<Reserve>) {
    // An open stroke can be drawn over part of a candidate's loop (the learned retriever
    // finds candidates by such partial matches) or, retracing, over its whole loop: it is
    // registered both ways, onto the sub-arc it fits best and as its there-and-back loop onto
    // the whole loop, and the better start is kept after re-ranking. A closed target is
    // registered onto the whole loop.
    let stroke = (!target.closed).then(|| resample(&target.points, OPEN_RERANK_POINTS, false));
    // Sub-arcs of at least a quarter of the loop: a stroke drawn over a shorter piece needs
    // a mechanism far larger than the stroke and a crank turned through a few degrees (a
    // straight stroke fits a short, nearly straight piece of almost any loop).
    let sub_arc_options = linksmith_curve::SubArcOptions {
        length_fractions: (0..=9).map(|k| 0.25 + k as f64 * 0.75 / 9.0).collect(),
        refinements: 1,
    };
    // The length grid first for every candidate, its refinement round (the other half of the
    // search) only for those that can still make the list: within SUB_ARC_REFINE_MARGIN of
    // its cut-off. A refinement can lower a residual several-fold, so a few candidates
    // further out are missed (measured: docs/RESULTS.md); the reserve keeps the grid's
    // residuals of those not refined.
    let coarse_options = linksmith_curve::SubArcOptions {
        refinements: 0,
        ..sub_arc_options.clone()
    };
    let to_ranked = |found: linksmith_curve::SubArcRegistration, atlas_index: usize| -> Ranked {
        let to_traced = target
            .registration_to_working
            .then(&found.registration.transform());
        let registration = linksmith_curve::Registration {
            translation: to_traced.translation,
            scale: to_traced.scale,
            angle: to_traced.angle,
            mirrored: to_traced.mirrored,
            shift: 0,
            reversed: found.reversed,
            residual: found.residual,
        };
        (found.residual, atlas_index, registration)
    };
    // Per candidate: the grid's sub-arc registration of a stroke, and the whole-loop one.
    let first: Vec<(Option<GridSubArc>, Option<Ranked>)> = retrieved
        .par_iter()
        // The thread's FFT engine and one registration plan per task: planning computes
        // every twiddle factor, which for a fresh plan per candidate cost more than the
        // transforms.
        .map_init(
            || OrderedDistancePlan::new(target.registration_query.len()).ok(),
            |plan, candidate| {
                // Registering thousands of candidates takes seconds on a busy machine: a
                // cancelled run skips the rest (the caller then reports the cancellation).
                if cancel.load(Ordering::Relaxed) {
                    return (None, None);
                }
                // Once per candidate: a compact atlas recomputes it by simulation.
                let stored = atlas.curve(candidate.atlas_index);
                let sub_arc = stroke.as_ref().and_then(|stroke| {
                    let curve = curve_at(&stored, stored.len());
                    let found = FftEngine::with_thread_local(|engine| {
                        linksmith_curve::register_sub_arc_with(
                            engine,
                            stroke,
                            &curve,
                            &coarse_options,
                            options.allow_mirror,
                        )
                    })
                    .ok()?;
                    Some(GridSubArc {
                        searched_fraction: found.searched_fraction,
                        ranked: to_ranked(found, candidate.atlas_index),
                        curve,
                    })
                });
                let curve = curve_at(&stored, target.registration_query.len());
                let whole_loop_options = RegistrationOptions {
                    closed: true,
                    allow_mirror: options.allow_mirror,
                };
                // No plan: the query is too short to register (`register` would refuse it too).
                let whole_loop = plan
                    .as_mut()
                    .and_then(|plan| {
                        linksmith_curve::register_with_plan(
                            plan,
                            &target.registration_query,
                            &curve,
                            whole_loop_options,
                        )
                        .ok()
                    })
                    .map(|registration| {
                        (registration.residual, candidate.atlas_index, registration)
                    });
                (sub_arc, whole_loop)
            },
        )
        .collect();
    // The list is cut at `depth` entries by residual (each candidate is there up to twice).
    let depth = if options.max_extent.is_some() {
        EXTENT_WEIGHED_DEPTH
    } else {
        2
    } * count;
    let mut keys: Vec<f64> = first
        .iter()
        .flat_map(|(sub_arc, whole_loop)| {
            [
                sub_arc.as_ref().map(|s| s.ranked.0),
                whole_loop.as_ref().map(|w| w.0),
            ]
        })
        .flatten()
        .collect();
    let cutoff = if keys.len() > depth {
        *keys.select_nth_unstable_by(depth, f64::total_cmp).1
    } else {
        f64::INFINITY
    };
    // Below the floor the extent weighs in: a residual that a refinement can bring under
    // it is in contention whatever the cut-off (a straight stroke's cut-off is far below).
    let floor = if options.max_extent.is_some() {
        OPEN_RESIDUAL_FLOOR
    } else {
        0.0
    };
    let refine_below = cutoff.max(floor) * SUB_ARC_REFINE_MARGIN;
    let mut ranked: Vec<Ranked> = first
        .into_par_iter()
        .map(|(sub_arc, whole_loop)| {
            let sub_arc = sub_arc.map(|grid| match &stroke {
                Some(stroke)
                    if grid.ranked.0 <= refine_below && !cancel.load(Ordering::Relaxed) =>
                {
                    FftEngine::with_thread_local(|engine| {
                        linksmith_curve::register_sub_arc_with(
                            engine,
                            stroke,
                            &grid.curve,
                            &sub_arc_options.refined_around(grid.searched_fraction),
                            options.allow_mirror,
                        )
                    })
                    .map_or(grid.ranked, |found| to_ranked(found, grid.ranked.1))
                }
                _ => grid.ranked,
            });
            [sub_arc, whole_loop]
        })
        .flat_map_iter(|pair| pair.into_iter().flatten())
        .collect();
    ranked.sort_by(by_key);
    let mut reserve = None;
    if let Some(limit) = options.max_extent {
        // Looking deeper than `count` lets compact candidates move up; looking at all of
        // them would trade the best fits for compact poor ones. The rest wait, unweighed, in
        // the reserve.
        let rest = ranked.split_off(ranked.len().min(EXTENT_WEIGHED_DEPTH * count));
        let weighed = extent_weighed(ranked, limit, target, atlas, limits, cancel);
        ranked = weighed.clone();
        ranked.sort_by(by_key);
        reserve = Some(Reserve {
            weighed,
            rest,
            limit,
            count,
        });
    }
    let ranked = best_registrations(ranked, count, &[], target, atlas, options);
    (ranked, reserve)
}

/// How deep, in multiples of the list's length, the re-ranking weighs registrations by
/// extent (the rest wait in the reserve).
const EXTENT_WEIGHED_DEPTH: usize = 3;

/// A stroke's sub-arc registration from the length grid alone, with what its refinement
/// round needs: the candidate's loop and the grid's winning length.
struct GridSubArc {
    ranked: Ranked,
    curve: Vec<[f64; 2]>,
    searched_fraction: f64,
}

/// Lowest key first, ties by atlas index (the order of every re-ranked list).
fn by_key(a: &Ranked, b: &Ranked) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

/// Each registration's key weighed by how far its mechanism's motion overshoots the extent
/// `limit`: the residual (floored for open strokes) times `(1 + excess)^2`.
fn extent_weighed(
    entries: Vec<Ranked>,
    limit: f64,
    target: &Target,
    atlas: &Atlas,
    limits: &Limits,
    cancel: &AtomicBool,
) -> Vec<Ranked> {
    let working_diagonal = limits.target_diagonal / target.scale;
    // A simple open stroke (a line, an arc) fits a piece of many loops almost exactly,
    // mostly on mechanisms far larger than the stroke; below this residual (an RMS distance
    // of about 3 % of the stroke's RMS radius) the fit cannot tell starts apart and the
    // extent must. Closed targets are registered onto whole loops and keep their residuals.
    let floor = if target.closed {
        0.0
    } else {
        OPEN_RESIDUAL_FLOOR
    };
    entries
        .into_par_iter()
        .map(|(residual, index, registration)| {
            if cancel.load(Ordering::Relaxed) {
                return (residual, index, registration);
            }
            let factor = working_mechanism(atlas, index, &registration, target)
                .and_then(|m| motion_extent(&m))
                .map_or(4.0, |extent| {
                    let excess = (extent / working_diagonal / limit - 1.0).max(0.0);
                    (1.0 + excess) * (1.0 + excess)
                });
            (residual.max(floor) * factor, index, registration)
        })
        .collect()
}

/// The registrations the re-ranking's first list passed over, kept for the rescue: when no
/// candidate of that list passes the final check, or only poor fits do ([`POOR_FIT_CD`]),
/// up to `count` others are ranked by the same extent-weighted key over every registration
/// (not only the best fits), which favours compact ones. Weighing the rest waits until then.
struct Reserve {
    /// The registrations the first list was chosen from, weighed.
    weighed: Vec<Ranked>,
    /// The others, by residual, not yet weighed.
    rest: Vec<Ranked>,
    limit: f64,
    count: usize,
}

impl Reserve {
    /// The reserve's candidates, best first, leaving out those of `taken`.
    fn rank(
        self,
        taken: &[Ranked],
        target: &Target,
        atlas: &Atlas,
        options: &SynthesisOptions,
        limits: &Limits,
        cancel: &AtomicBool,
    ) -> Vec<Ranked> {
        let mut all = self.weighed;
        all.extend(extent_weighed(
            self.rest, self.limit, target, atlas, limits, cancel,
        ));
        all.sort_by(by_key);
        best_registrations(all, self.count, taken, target, atlas, options)
    }
}

/// The first `count` candidates of `ranked` (sorted by key) not in `taken`, each with its
/// better registration (an open stroke registers every candidate two ways), a closed
/// target's with its sub-point offset refined.
fn best_registrations(
    mut ranked: Vec<Ranked>,
    count: usize,
    taken: &[Ranked],
    target: &Target,
    atlas: &Atlas,
    options: &SynthesisOptions,
) -> Vec<Ranked> {
    let mut seen: std::collections::HashSet<usize> = taken.iter().map(|entry| entry.1).collect();
    ranked.retain(|entry| seen.insert(entry.1));
    ranked.truncate(count);
    // Whole-point shifts leave up to half a point spacing of sliding between the two
    // samplings, which biases the fitted rotation and scale; refine the sub-point offset.
    if !target.closed {
        return ranked;
    }
    let mut ranked: Vec<Ranked> = ranked
        .into_par_iter()
        .map(|(key, index, registration)| {
            let residual = registration.residual;
            let factor = key / residual.max(f64::MIN_POSITIVE);
            let curve = atlas_curve(atlas, index, target.registration_query.len());
            refine_offset(&target.registration_query, &curve, options.allow_mirror)
                .filter(|refined| refined.residual < residual)
                .map_or((key, index, registration), |refined| {
                    (refined.residual * factor, index, refined)
                })
        })
        .collect();
    ranked.sort_by(by_key);
    ranked
}

/// Points of an open stroke when it is registered onto sub-arcs of candidates' loops
/// (fewer than the objective's: this only ranks and places candidates).
const OPEN_RERANK_POINTS: usize = 100;
/// A stroke's sub-arc registration gets its refinement round when its grid residual is
/// within this factor of the re-ranked list's cut-off (or of [`OPEN_RESIDUAL_FLOOR`], below
/// which the extent ranks). On the alphabet with `fast` over five seeds it refines about
/// half of the candidates and changes 2 solutions of 130 (docs/RESULTS.md).
const SUB_ARC_REFINE_MARGIN: f64 = 2.0;

/// Residual (mean squared distance, stroke of unit RMS radius) below which sub-arc fits of
/// an open stroke count as equally good when the extent re-ranks them.
const OPEN_RESIDUAL_FLOOR: f64 = 1e-3;

/// Box diagonal of every joint over a full turn at 72 angles (atlas mechanisms turn fully);
/// `None` if it does not assemble there.
fn motion_extent(mechanism: &Mechanism) -> Option<f64> {
    let angles = CrankAngles::linspace(0.0, TAU, 72);
    let mut paths = Trajectories::default();
    if !simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &angles,
        &mut paths,
    )
    .is_full()
    {
        return None;
    }
    let mut points = Vec::with_capacity(mechanism.joint_count() * 72);
    for joint in 0..mechanism.joint_count() {
        points.extend(paths.points(joint));
    }
    let (lo, hi) = bounding_box(&points);
    Some((hi[0] - lo[0]).hypot(hi[1] - lo[1]))
}

/// Share of the candidates in each round of stage 2's successive halving.
const STAGE2_ROUND_CANDIDATES: [f64; 3] = [1.0, 0.5, 0.25];

/// Stage 2 on `seeds` by successive halving: every candidate gets the first share of the
/// iterations ([`SynthesisOptions::stage2_round_shares`]), the best half the second, the
/// best quarter the rest (always at least twice the solutions asked for, and with the front
/// the best of every joint class). Returns every candidate, the retired ones too (they
/// still go to the final check).
#[allow(clippy::too_many_arguments)]
fn stage2(
    mut seeds: Vec<Seed>,
    target: &Target,
    options: &SynthesisOptions,
    limits: &Limits,
    anytime: &mut Anytime,
    started: Instant,
    progress: &(dyn Fn(Event) + Sync),
    cancel: &AtomicBool,
    deadline: Option<Instant>,
) -> Result<Vec<Seed>> {
    let count = seeds.len();
    let mut retired: Vec<Seed> = Vec::new();
    let mut done = 0;
    let [first, second] = options.stage2_round_shares;
    let rounds = [first, second, 1.0 - first - second]
        .into_iter()
        .zip(STAGE2_ROUND_CANDIDATES);
    let last_round = STAGE2_ROUND_CANDIDATES.len() - 1;
    for (round, (share, fraction)) in rounds.enumerate() {
        let iterations = if round == last_round {
            options.stage2_iterations - done
        } else {
            ((options.stage2_iterations as f64 * share).round() as usize)
                .min(options.stage2_iterations - done)
        };
        done += iterations;
        if round > 0 {
            seeds.sort_by(by_value);
            let survivors = ((count as f64 * fraction).ceil() as usize)
                .max(options.finalists.unwrap_or(2 * options.solutions));
            let mut class_seen = [false; linksmith_mech::MAX_JOINTS + 1];
            #[allow(clippy::type_complexity)]
            let (kept, dropped): (Vec<(bool, Seed)>, Vec<(bool, Seed)>) = seeds
                .into_iter()
                .enumerate()
                .map(|(rank, seed)| {
                    let class = seed.mechanism.joint_count().min(linksmith_mech::MAX_JOINTS);
                    let first_of_class = options.front && !class_seen[class];
                    class_seen[class] = true;
                    (rank < survivors || first_of_class, seed)
                })
                .partition(|(keep, _)| *keep);
            seeds = kept.into_iter().map(|(_, seed)| seed).collect();
            retired.extend(dropped.into_iter().map(|(_, seed)| seed));
        }
        if iterations == 0 || deadline.is_some_and(|d| Instant::now() >= d) {
            continue;
        }
        let weight = crate::penalty::HARD_TRANSMISSION_SCHEDULE[round];
        let penalties = limits.penalties.with_hard_transmission_weight(weight);
        if round > 0 && penalties.hard_transmission_cos.is_some() {
            // A harder barrier is another objective: re-evaluate before going on (round 0
            // starts from the reset after stage 1).
            for seed in &mut seeds {
                seed.state.reset_objective();
            }
        }
        seeds = refine_all(
            seeds,
            target,
            options.stage2_steps,
            iterations,
            options,
            &penalties,
            "stage 2",
            progress,
            cancel,
            deadline,
        );
        if cancel.load(Ordering::Relaxed) {
            return Err(Error::Cancelled);
        }
        // After the last round the final check verifies these very candidates.
        if round < last_round {
            anytime.check(&seeds, target, options, limits, started, progress);
        }
    }
    seeds.extend(retired);
    Ok(seeds)
}

/// Candidates checked at each anytime checkpoint (the best by objective value).
const ANYTIME_CHECKED: usize = 3;

/// The anytime results: the best few candidates are checked like final solutions at each
/// checkpoint (the end of stage 1 and of every stage-2 round but the last, which the final
/// check follows), the best verified one so far
/// is sent as [`Event::Best`], and every verified snapshot is kept, so that a candidate that
/// later ends worse, or is refused, still returns its better form. The checkpoints do not
/// depend on time, so runs without a time limit stay reproducible.
#[derive(Default)]
struct Anytime {
    snapshots: Vec<(f64, Solution)>,
    best_rank: Option<f64>,
}

impl Anytime {
    fn check(
        &mut self,
        seeds: &[Seed],
        target: &Target,
        options: &SynthesisOptions,
        limits: &Limits,
        started: Instant,
        progress: &(dyn Fn(Event) + Sync),
    ) {
        let mut order: Vec<&Seed> = seeds.iter().filter(|s| s.state.value.is_finite()).collect();
        order.sort_by(|a, b| by_value(a, b));
        order.truncate(ANYTIME_CHECKED);
        let checked: Vec<(f64, Solution)> = order
            .par_iter()
            .filter_map(|seed| finish(seed, target, options, limits).ok())
            .collect();
        for (rank, solution) in checked {
            if self.best_rank.is_none_or(|best| rank < best) {
                self.best_rank = Some(rank);
                progress(Event::Best {
                    solution: Box::new(solution.clone()),
                    elapsed_s: started.elapsed().as_secs_f64(),
                });
            }
            keep_better(&mut self.snapshots, rank, solution);
        }
    }
}

/// Best objective value first, ties by atlas index (a fixed order whatever the threads did).
fn by_value(a: &Seed, b: &Seed) -> std::cmp::Ordering {
    a.state
        .value
        .total_cmp(&b.state.value)
        .then(a.atlas_index.cmp(&b.atlas_index))
}

/// Adds `solution` to `list`, or replaces the entry grown from the same atlas mechanism if
/// `rank` is better (lower); one entry per atlas mechanism.
fn keep_better(list: &mut Vec<(f64, Solution)>, rank: f64, solution: Solution) {
    match list
        .iter_mut()
        .find(|(_, s)| s.atlas_index == solution.atlas_index)
    {
        Some(kept) if kept.0 <= rank => {}
        Some(kept) => *kept = (rank, solution),
        None => list.push((rank, solution)),
    }
}

#[allow(clippy::too_many_arguments)]
fn refine_all(
    seeds: Vec<Seed>,
    target: &Target,
    steps: usize,
    iterations: usize,
    options: &SynthesisOptions,
    penalties: &Penalties,
    name: &'static str,
    progress: &(dyn Fn(Event) + Sync),
    cancel: &AtomicBool,
    deadline: Option<Instant>,
) -> Vec<Seed> {
    progress(Event::Stage {
        name,
        total: seeds.len(),
    });
    let objective = ObjectiveOptions {
        steps,
        od_weight: options.od_weight,
        chamfer_smoothing: options.chamfer_smoothing,
        oversampling: options.dense_oversampling,
    };
    // Only observed (never read back), so the results do not depend on the order in which
    // candidates finish; the lock keeps the reported values falling.
    let best = std::sync::Mutex::new(f64::INFINITY);
    seeds
        .into_par_iter()
        .map_init(
            || Scratch::new(target.dense.len()),
            |scratch, mut seed| {
                if !cancel.load(Ordering::Relaxed) {
                    let problem =
                        Problem::new(&seed.linkage, &target.dense, target.closed, objective)
                            .with_penalties(*penalties, seed.mechanism.edges());
                    bfgs::run(
                        &problem,
                        &mut seed.state,
                        iterations,
                        &options.bfgs,
                        scratch,
                        deadline,
                    );
                    if seed.state.status == bfgs::Status::Infeasible && seed.state.x != seed.start {
                        // The coarser previous stage ended where this stage's finer crank
                        // sampling finds a lock: start again from the retrieved mechanism.
                        let history = std::mem::take(&mut seed.state.history);
                        let spent = seed.state.evaluations;
                        seed.state = State::new(seed.start.clone());
                        seed.state.evaluations = spent;
                        bfgs::run(
                            &problem,
                            &mut seed.state,
                            iterations,
                            &options.bfgs,
                            scratch,
                            deadline,
                        );
                        if seed.state.history.is_empty() {
                            seed.state.history = history;
                        }
                    }
                }
                let value = seed.state.value;
                if value.is_finite() {
                    let mut best = best.lock().unwrap_or_else(|e| e.into_inner());
                    if value < *best {
                        *best = value;
                        progress(Event::Objective {
                            stage: name,
                            best: value,
                        });
                    }
                }
                progress(Event::Advance(1));
                seed
            },
        )
        .collect()
}

/// Atlas curve `index` in f64, at `points` points (resampled only if the atlas stores
/// another count).
fn atlas_curve(atlas: &Atlas, index: usize, points: usize) -> Vec<[f64; 2]> {
    curve_at(&atlas.curve(index), points)
}

/// A stored atlas curve in f64, at `points` points (resampled only if it has another count).
fn curve_at(stored: &[[f32; 2]], points: usize) -> Vec<[f64; 2]> {
    let curve: Vec<[f64; 2]> = stored
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    if curve.len() == points {
        curve
    } else {
        resample(&curve, points, true)
    }
}

/// The registration of `query` onto `curve` (closed, equidistant) resampled from a
/// sub-point offset `sigma` in `[-0.5, 0.5]` spacings, with `sigma` found by golden-section
/// search on the residual. The registration maps onto the *offset* curve, which lies on the
/// same polyline, so it is a valid placement of the query on the original curve.
fn refine_offset(
    query: &[[f64; 2]],
    curve: &[[f64; 2]],
    allow_mirror: bool,
) -> Option<linksmith_curve::Registration> {
    let n = curve.len();
    let at = |sigma: f64| -> Option<linksmith_curve::Registration> {
        let shifted: Vec<[f64; 2]> = (0..n)
            .map(|j| {
                let position = (j as f64 + sigma).rem_euclid(n as f64);
                let k = position.floor() as usize % n;
                let w = position - position.floor();
                let (a, b) = (curve[k], curve[(k + 1) % n]);
                [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
            })
            .collect();
        register(
            query,
            &shifted,
            RegistrationOptions {
                closed: true,
                allow_mirror,
            },
        )
        .ok()
    };
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (-0.5, 0.5);
    let mut c = hi - golden * (hi - lo);
    let mut d = lo + golden * (hi - lo);
    let (mut fc, mut fd) = (at(c)?.residual, at(d)?.residual);
    for _ in 0..14 {
        if fc < fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - golden * (hi - lo);
            fc = at(c)?.residual;
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + golden * (hi - lo);
            fd = at(d)?.residual;
        }
    }
    at(0.5 * (lo + hi))
}

/// The crank-angle range whose path best matches an open target: the best sub-arc of the
/// full-turn path, mapped from arc length back to crank angle.
fn initial_range(
    engine: &mut FftEngine,
    mechanism: &Mechanism,
    linkage: &Linkage,
    target: &Target,
) -> Option<[f64; 2]> {
    const SAMPLES: usize = 360;
    let angles = CrankAngles::from_angles(
        (0..=SAMPLES)
            .map(|k| TAU * k as f64 / SAMPLES as f64)
            .collect(),
    );
    let mut paths = Trajectories::default();
    if !simulate(linkage, mechanism.positions(), &angles, &mut paths).is_full() {
        return None;
    }
    let path = paths.points(mechanism.target());
    let mut cumulative = vec![0.0];
    for w in path.windows(2) {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        cumulative.push(cumulative.last().unwrap() + d);
    }
    let total = *cumulative.last().unwrap();
    if total <= 0.0 {
        return None;
    }
    // At the stroke's full 200 points: at the re-ranking's 100 the default preset's error on
    // the alphabet's strokes rose by a fifth (coarser starting ranges settle elsewhere).
    // Sub-arcs of at least a quarter of the loop, as the re-ranking placed the mechanism by
    // (the shorter ones cost most: the loop is resampled to 200 / fraction points).
    let closed_path = resample(&path[..SAMPLES], target.points.len(), true);
    let options = linksmith_curve::SubArcOptions {
        length_fractions: (5..=20).map(|k| k as f64 * 0.05).collect(),
        ..Default::default()
    };
    let arc =
        linksmith_curve::best_sub_arc_with(engine, &target.points, &closed_path, &options).ok()?;
    // Angle at an arc-length fraction (wrapping around the loop).
    let angle_at = |fraction: f64| -> f64 {
        let turns = fraction.floor();
        let s = (fraction - turns) * total;
        let k = cumulative.partition_point(|&c| c < s).clamp(1, SAMPLES);
        let (c0, c1) = (cumulative[k - 1], cumulative[k]);
        let w = if c1 > c0 { (s - c0) / (c1 - c0) } else { 0.0 };
        TAU * turns + TAU * ((k - 1) as f64 + w) / SAMPLES as f64
    };
    let (from, to) = if arc.reversed {
        (arc.start_fraction - arc.length_fraction, arc.start_fraction)
    } else {
        (arc.start_fraction, arc.start_fraction + arc.length_fraction)
    };
    let start = angle_at(from);
    let mut end = angle_at(to);
    if end <= start {
        end += TAU;
    }
    (end - start <= TAU).then_some([start, end])
}

/// The final check of one refined candidate in the user's units: it must assemble at the
/// 2000 check angles, turn between them (certified), and meet every buildability limit.
fn finish(
    seed: &Seed,
    target: &Target,
    options: &SynthesisOptions,
    limits: &Limits,
) -> std::result::Result<(f64, Solution), Rejections> {
    let locked = Rejections {
        locked: 1,
        ..Rejections::default()
    };
    if !seed.state.value.is_finite() {
        return Err(locked);
    }
    let n = seed.mechanism.joint_count();
    let x = &seed.state.x;
    let positions: Vec<[f64; 2]> = (0..n)
        .map(|j| target.to_user.apply([x[2 * j], x[2 * j + 1]]))
        .collect();
    let range = if target.closed {
        [0.0, TAU]
    } else {
        [x[2 * n], x[2 * n + 1]]
    };
    let mechanism = seed
        .mechanism
        .with_positions(positions)
        .map_err(|_| locked)?
        .with_crank_angle_range(Some(range))
        .map_err(|_| locked)?
        .with_name(Some(format!(
            "{} (atlas #{})",
            target.name, seed.atlas_index
        )))
        .with_units(options.units.clone());
    let score = score(&mechanism, &target.raw, target.closed).ok_or(locked)?;
    let motion = check_motion(
        &seed.linkage,
        mechanism.positions(),
        range,
        crate::score::CHECK_STEPS,
    );
    if !motion.turns {
        return Err(locked);
    }
    let reject = |mut r: Rejections, f: fn(&mut Rejections) -> &mut usize| {
        *f(&mut r) += 1;
        Err(r)
    };
    if motion.min_transmission_deg < limits.min_transmission_deg {
        let measured = Rejections {
            best_refused_transmission_deg: Some(motion.min_transmission_deg),
            ..Rejections::default()
        };
        return reject(measured, |r| &mut r.transmission);
    }
    let extent_ratio = motion.extent() / limits.target_diagonal;
    if limits.max_extent.is_some_and(|k| extent_ratio > k) {
        let measured = Rejections {
            least_refused_extent_ratio: Some(extent_ratio),
            ..Rejections::default()
        };
        return reject(measured, |r| &mut r.extent);
    }
    if let Some([x0, y0, x1, y1]) = limits.ground_box {
        let outside = (0..n).any(|j| {
            let p = mechanism.positions()[j];
            mechanism.ground()[j] && !(x0 <= p[0] && p[0] <= x1 && y0 <= p[1] && p[1] <= y1)
        });
        if outside {
            return reject(Rejections::default(), |r| &mut r.ground_box);
        }
    }
    let min_link_length = mechanism
        .edges()
        .iter()
        .map(|&[a, b]| {
            let (p, q) = (mechanism.positions()[a], mechanism.positions()[b]);
            (q[0] - p[0]).hypot(q[1] - p[1])
        })
        .fold(f64::INFINITY, f64::min);
    if limits.min_link.is_some_and(|l| min_link_length < l) {
        return reject(Rejections::default(), |r| &mut r.min_link);
    }
    let cd_normalized = score.cd / target.scale;
    let od_normalized = score.od / (target.scale * target.scale);
    // Rank by a floor-free Chamfer distance (point to polyline) plus the weighted OD, not by
    // the reported CD, whose floor of about half a point spacing would make near-exact
    // solutions tie at random.
    let rank = score.shape / target.scale + options.od_weight * od_normalized / TAU;
    Ok((
        rank,
        Solution {
            mechanism,
            cd: score.cd,
            od: score.od,
            cd_normalized,
            od_normalized,
            atlas_index: seed.atlas_index,
            mirrored: seed.mirrored,
            history: seed.state.history.clone(),
            min_transmission_deg: motion.min_transmission_deg,
            extent_ratio,
            min_link_length,
            rank,
        },
    ))
}

/// The mechanism moved by a small random similarity about the working frame's origin (the
/// target's centroid): turned by up to 3 degrees, scaled by up to 3 % and shifted by up to
/// 3 % of the target's RMS radius, seeded by `(seed, atlas index)`.
///
/// A similarity keeps the traced path's shape: the start stays the fit in shape that
/// retrieval found, and only its placement on the target differs, which refinement corrects
/// along its own route to a nearby optimum. Moving every joint on its own, as an earlier
/// version did, changed the link lengths and with them the cusps and retraced stretches that
/// strokes such as E, H and R are matched by, so every seed other than 0 started from worse
/// fits (the alphabet's mean CD rose from 0.021 to 0.030). A similarity also keeps the
/// certified full turn, so no check is needed.
fn jittered(mechanism: &Mechanism, seed: u64, atlas_index: usize) -> Option<Mechanism> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ atlas_index as u64,
    );
    let mut symmetric = |half_width: f64| half_width * (2.0 * rng.random::<f64>() - 1.0);
    let angle = symmetric(3f64.to_radians());
    let scale = 1.0 + symmetric(0.03);
    let translation = [symmetric(0.03), symmetric(0.03)];
    let similarity = Similarity {
        translation,
        scale,
        angle,
        mirrored: false,
    };
    mechanism
        .with_positions(similarity.apply_all(mechanism.positions()))
        .ok()
}

/// Two solutions are near-copies when they share a topology and score within a few
/// percent of each other (refinement drove them to the same mechanism).
fn near_copy(a: &Solution, b: &Solution) -> bool {
    let same_topology =
        a.mechanism.edges() == b.mechanism.edges() && a.mechanism.ground() == b.mechanism.ground();
    let close = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * x.abs().max(y.abs());
    same_topology
        && close(a.cd_normalized, b.cd_normalized, 0.02)
        && close(a.od_normalized, b.od_normalized, 0.05)
}

#[cfg(test)]
mod tests {
    use super::*;
    use linksmith_kin::random::{RandomOptions, random_mechanism};
    use rand::SeedableRng;

    #[test]
    fn alternatives_far_worse_than_the_best_are_dropped() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mechanism = random_mechanism(&mut rng, RandomOptions::default());
        let solution = |cd: f64| Solution {
            mechanism: mechanism.clone(),
            cd,
            od: cd,
            cd_normalized: cd,
            od_normalized: cd,
            atlas_index: 0,
            mirrored: false,
            history: Vec::new(),
            min_transmission_deg: 20.0,
            extent_ratio: 1.0,
            min_link_length: 1.0,
            rank: cd,
        };
        let fits = |list: &[(f64, Solution)]| -> Vec<f64> {
            list.iter().map(|(_, s)| s.cd_normalized).collect()
        };
        let kept = |cds: &[f64]| {
            let mut list: Vec<(f64, Solution)> = cds.iter().map(|&cd| (cd, solution(cd))).collect();
            drop_far_worse_alternatives(&mut list);
            fits(&list)
        };
        // The heart with `fast`: three early stops far off beside a close fit.
        assert_eq!(kept(&[0.0017, 0.082, 0.094, 0.015, 0.09]), [0.0017, 0.015]);
        // Five times the best, in rank order (not sorted by CD).
        assert_eq!(kept(&[0.02, 1.1, 0.05, 0.1, 1.3]), [0.02, 0.05, 0.1]);
        // Only poor fits: alternatives as poor as the best stay.
        assert_eq!(kept(&[0.4, 1.2, 2.5]), [0.4, 1.2]);
        assert!(kept(&[]).is_empty());
    }

    /// A seeded start is a similarity of the retrieved mechanism: every distance between two
    /// joints (links and ground alike) is scaled by one factor, so the linkage and its traced
    /// shape are the same up to placement (the crank angle is absolute, so the angle a point
    /// is reached at shifts by the rotation), and it still turns through a full turn.
    #[test]
    fn a_jittered_start_keeps_its_shape() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut tested = 0;
        while tested < 10 {
            let mechanism = random_mechanism(&mut rng, RandomOptions::default());
            let angles = CrankAngles::linspace(0.0, TAU, 2000);
            let mut paths = Trajectories::default();
            let full = simulate(
                &Linkage::new(&mechanism),
                mechanism.positions(),
                &angles,
                &mut paths,
            )
            .is_full();
            if !full {
                continue;
            }
            let moved = jittered(&mechanism, 7, tested).unwrap();
            assert_ne!(moved.positions(), mechanism.positions());
            assert!(
                simulate(
                    &Linkage::new(&moved),
                    moved.positions(),
                    &angles,
                    &mut paths
                )
                .is_full()
            );
            let (a, b) = (mechanism.positions(), moved.positions());
            let d = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
            let ratio = d(b[0], b[1]) / d(a[0], a[1]);
            assert!((ratio - 1.0).abs() <= 0.03 + 1e-9, "scaled by {ratio}");
            for i in 0..a.len() {
                for j in i + 1..a.len() {
                    let (da, db) = (d(a[i], a[j]), d(b[i], b[j]));
                    assert!((db - ratio * da).abs() <= 1e-9 * (1.0 + da), "{da} -> {db}");
                }
            }
            tested += 1;
        }
    }
}
