//! A design job: synthesis for one target, then (optionally) the best buildable solutions
//! with their layerings, and the versioned JSON form of the result.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use linksmith_atlas::Atlas;
use linksmith_make::{LayerOptions, Layering, layer_assignment, verify};
use linksmith_synth::{
    Event, Solution, SynthesisOptions, SynthesisResult, Target, class_name, synthesize,
};
use rayon::prelude::*;
use serde::Serialize;

use crate::retrievers::Retrievers;
use crate::{CandidatePreview, Progress};

/// Version of the JSON form ([`Design::to_json`]); raised when a field changes meaning or
/// goes away (new fields do not raise it).
pub const JSON_SCHEMA: u32 = 1;

/// Everything a design job needs besides the target, the atlas and the retrievers; checked
/// by [`DesignOptions::validate`] before any work.
#[derive(Debug, Clone, Default, Serialize)]
pub struct DesignOptions {
    /// The pipeline's options (defaults: [`SynthesisOptions::default`]).
    pub synthesis: SynthesisOptions,
    /// Return only solutions that can be built from flat parts on layers: solutions are
    /// checked best first and the best buildable ones kept.
    pub manufacturable: bool,
    /// With `manufacturable` (implied when set): at most this many layers.
    pub max_layers: Option<usize>,
}

impl DesignOptions {
    /// Refuses out-of-range options, naming the option and its range.
    pub fn validate(&self) -> anyhow::Result<()> {
        self.synthesis.validate()?;
        if self.max_layers == Some(0) {
            return Err(linksmith_synth::Error::Options {
                option: "max_layers",
                message: "max_layers must be at least 1".into(),
            }
            .into());
        }
        Ok(())
    }

    /// The options of the named preset ([`SynthesisOptions::PRESETS`]) with some fields set by
    /// name: any field of [`SynthesisOptions`] as its JSON form names it (`"max_extent":
    /// null` lifts the extent limit; a nested object such as `bfgs` is merged field by
    /// field), plus `manufacturable` and `max_layers`. What the Python package's keyword
    /// arguments become; validated like any other options.
    pub fn from_overrides(
        preset: &str,
        overrides: &serde_json::Map<String, serde_json::Value>,
    ) -> anyhow::Result<Self> {
        let base = SynthesisOptions::preset(preset).ok_or_else(|| {
            let names: Vec<&str> = SynthesisOptions::PRESETS.iter().map(|p| p.0).collect();
            anyhow::anyhow!(
                "unknown preset {preset:?}; the presets are {}",
                names.join(", ")
            )
        })?;
        let serde_json::Value::Object(mut fields) = serde_json::to_value(&base)? else {
            unreachable!("options serialise to an object");
        };
        let base_fields = fields.clone();
        let mut options = DesignOptions::default();
        for (key, value) in overrides {
            match (key.as_str(), fields.get_mut(key)) {
                ("manufacturable", _) => {
                    options.manufacturable = value.as_bool().ok_or_else(|| {
                        anyhow::anyhow!("manufacturable must be true or false, got {value}")
                    })?;
                }
                ("max_layers", _) => {
                    options.max_layers = match value {
                        serde_json::Value::Null => None,
                        _ => Some(
                            value
                                .as_u64()
                                .and_then(|n| usize::try_from(n).ok())
                                .ok_or_else(|| {
                                    anyhow::anyhow!(
                                        "max_layers must be a whole number, got {value}"
                                    )
                                })?,
                        ),
                    };
                }
                (_, Some(serde_json::Value::Object(inner))) if value.is_object() => {
                    for (k, v) in value.as_object().into_iter().flatten() {
                        anyhow::ensure!(
                            inner.contains_key(k),
                            "unknown option {key}.{k}; {key} has {}",
                            inner.keys().cloned().collect::<Vec<_>>().join(", ")
                        );
                        inner.insert(k.clone(), v.clone());
                    }
                }
                (_, Some(slot)) => *slot = value.clone(),
                (_, None) => {
                    let mut names: Vec<&str> = fields.keys().map(String::as_str).collect();
                    names.extend(["manufacturable", "max_layers"]);
                    anyhow::bail!(
                        "unknown option {key:?}; the options are {}",
                        names.join(", ")
                    );
                }
            }
        }
        options.synthesis = match serde_json::from_value(serde_json::Value::Object(fields.clone()))
        {
            Ok(synthesis) => synthesis,
            Err(error) => {
                // serde does not say which field: try them one at a time to name it.
                let culprit = overrides.keys().find(|key| {
                    let mut one = base_fields.clone();
                    one.insert((*key).clone(), fields[key.as_str()].clone());
                    serde_json::from_value::<SynthesisOptions>(serde_json::Value::Object(one))
                        .is_err()
                });
                match culprit {
                    Some(key) => anyhow::bail!("option {key}: {error} (got {})", overrides[key]),
                    None => anyhow::bail!("invalid option value: {error}"),
                }
            }
        };
        options.validate()?;
        Ok(options)
    }

    /// Whether buildable solutions are asked for.
    pub fn wants_layering(&self) -> bool {
        self.manufacturable || self.max_layers.is_some()
    }

    /// The pipeline's options as run: with layering, a deeper list to pick from.
    pub fn run_options(&self) -> SynthesisOptions {
        let mut options = self.synthesis.clone();
        if self.wants_layering() {
            options.solutions = (4 * self.synthesis.solutions).max(20);
        }
        options
    }
}

/// The layering found for a kept solution.
#[derive(Debug, Clone)]
pub struct LayerInfo {
    pub layering: Layering,
    /// Whether an independent replay of the motion confirmed it (no collisions).
    pub verified: bool,
}

/// The outcome of [`design`].
#[derive(Debug, Clone)]
pub struct Design {
    /// The target's name and whether it was treated as closed.
    pub target_name: String,
    pub closed: bool,
    /// Solutions best first (by the floor-free Chamfer distance plus the weighted ordered
    /// distance), the front, timings and counts.
    pub result: SynthesisResult,
    /// With layering: one per solution.
    pub layers: Option<Vec<LayerInfo>>,
    /// With layering: how many solutions were checked, and the seconds it took.
    pub layering_checked: Option<usize>,
    pub layering_seconds: Option<f64>,
    /// The options as asked.
    pub options: DesignOptions,
    /// The atlas directory and its size.
    pub atlas: PathBuf,
    pub atlas_size: usize,
    /// Which retriever found the starting mechanisms: "exact", "learned" or "learned-ann"
    /// (the learned one through its ANN graph), followed by ", then exact" where the
    /// learned one's fits were poor and the exact search's candidates were refined too.
    pub retriever: String,
}

/// Designs mechanisms for `target`: retrieval from `atlas`, refinement, the final check,
/// and with [`DesignOptions::wants_layering`] the best buildable solutions.
pub fn design(
    target: &Target,
    atlas: &Atlas,
    retrievers: &Retrievers,
    options: &DesignOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<Design> {
    options.validate()?;
    let run_options = options.run_options();
    let retriever = retrievers.for_target(atlas, target.closed, progress, cancel)?;
    let second_opinion = retrievers.second_opinion(retriever);
    let on_event = |event: Event| {
        progress(match event {
            Event::Stage { name, total } => Progress::Stage {
                name: name.to_string(),
                total,
            },
            Event::Advance(n) => Progress::Advance(n),
            Event::Candidates(views) => candidates_progress(target, &views),
            Event::Objective { best, .. } => Progress::Value {
                name: "best objective".into(),
                value: best,
            },
            Event::Verified { checked, verified } => Progress::Verified { checked, verified },
            Event::Best {
                solution,
                elapsed_s,
            } => {
                let mut json = SolutionJson::new(&solution, None, None);
                json.history.clear();
                Progress::Best {
                    elapsed_s,
                    traced: crate::motion::traced_path(&solution.mechanism, 400),
                    solution: Box::new(json),
                }
            }
        })
    };
    let mut result = synthesize(
        target,
        atlas,
        retriever,
        second_opinion,
        &run_options,
        &on_event,
        cancel,
    )?;
    let (mut layers, mut layering_checked, mut layering_seconds) = (None, None, None);
    if options.wants_layering() {
        progress(Progress::Stage {
            name: "layering".into(),
            total: 1,
        });
        let started = Instant::now();
        let layer_options = LayerOptions {
            max_layers: options.max_layers,
            ..LayerOptions::default()
        };
        let (kept, checked) = first_buildable(
            std::mem::take(&mut result.solutions),
            options.synthesis.solutions,
            &layer_options,
        );
        if kept.is_empty() {
            anyhow::bail!(
                "no buildable solution: none of the {checked} solutions checked has a layering{}",
                options
                    .max_layers
                    .map(|n| format!(" with at most {n} layer{}", if n == 1 { "" } else { "s" }))
                    .unwrap_or_default()
            );
        }
        let (solutions, infos): (Vec<Solution>, Vec<LayerInfo>) = kept.into_iter().unzip();
        result.solutions = solutions;
        let seconds = started.elapsed().as_secs_f64();
        progress(Progress::Advance(1));
        progress(Progress::Note(format!(
            "layering: checked {checked} solutions, kept {} buildable ones ({seconds:.2} s)",
            result.solutions.len()
        )));
        layers = Some(infos);
        layering_checked = Some(checked);
        layering_seconds = Some(seconds);
    }
    let retriever = match second_opinion {
        Some(other) if result.counts.second_opinion > 0 => {
            format!("{}, then {}", retriever.name(), other.name())
        }
        _ => retriever.name().to_string(),
    };
    Ok(Design {
        target_name: target.name.clone(),
        closed: target.closed,
        result,
        layers,
        layering_checked,
        layering_seconds,
        options: options.clone(),
        atlas: atlas.dir().to_path_buf(),
        atlas_size: atlas.len(),
        retriever,
    })
}

/// The retrieved candidates as [`Progress::Candidates`]: in the target's units, as the
/// report draws them (each candidate's curve moved onto the target).
fn candidates_progress(target: &Target, views: &[linksmith_synth::CandidateView]) -> Progress {
    let to_user = &target.to_user;
    Progress::Candidates {
        target: to_user.apply_all(&target.points),
        candidates: views
            .iter()
            .map(|view| CandidatePreview {
                atlas_index: view.atlas_index,
                mirrored: view.mirrored,
                residual: view.residual,
                traced: to_user.apply_all(&view.traced),
            })
            .collect(),
    }
}

/// The best `wanted` solutions (best first) that have a layering, with it, and how many
/// were checked. Solutions are layered on their final optimised positions, one per thread
/// at a time, stopping once enough are found.
pub fn first_buildable(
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

/// One solution in the JSON form.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolutionJson {
    /// The mechanism JSON (positions, ground, edges, crank, target, crank_angle_range, ...).
    pub mechanism: serde_json::Value,
    pub cd: f64,
    pub od: f64,
    pub cd_normalized: f64,
    pub od_normalized: f64,
    pub joints: usize,
    pub atlas_index: usize,
    pub mirrored: bool,
    /// Objective after each BFGS iteration (working frame), both stages.
    pub history: Vec<f64>,
    /// Smallest transmission angle over the motion and every dyad, degrees (0 = collinear).
    pub min_transmission_deg: f64,
    /// Box of every joint over the motion, diagonal / the target box's diagonal.
    pub extent_ratio: f64,
    /// Shortest link, in the target's units.
    pub min_link_length: f64,
    /// The ranking key, lower first (floor-free Chamfer plus weighted OD, normalised).
    pub rank: f64,
    /// What it is, for front entries ("four-bar", "six-bar", ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    /// Layers needed to build it (only with layering).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layers: Option<usize>,
    /// Whether an independent replay confirmed the layering (only with layering).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layering_verified: Option<bool>,
}

impl SolutionJson {
    fn new(s: &Solution, class: Option<String>, layers: Option<&LayerInfo>) -> Self {
        Self {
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
            rank: s.rank,
            class,
            layers: layers.map(|i| i.layering.layers),
            layering_verified: layers.map(|i| i.verified),
        }
    }
}

/// The JSON form of a [`Design`] (what `synth --json` prints).
#[derive(Debug, Clone, Serialize)]
pub struct DesignJson<'a> {
    /// [`JSON_SCHEMA`].
    pub schema: u32,
    pub target: &'a str,
    pub closed: bool,
    pub solutions: Vec<SolutionJson>,
    /// With the front option: the best solution at each joint count, fewest joints first.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub front: Option<Vec<SolutionJson>>,
    pub timings: linksmith_synth::Timings,
    pub counts: linksmith_synth::StageCounts,
    pub options: &'a SynthesisOptions,
    pub atlas: String,
    pub retriever: &'a str,
}

impl Design {
    /// The versioned JSON form.
    pub fn to_json(&self) -> DesignJson<'_> {
        let solutions = self
            .result
            .solutions
            .iter()
            .enumerate()
            .map(|(rank, s)| SolutionJson::new(s, None, self.layers.as_ref().map(|l| &l[rank])))
            .collect();
        let front = self.options.synthesis.front.then(|| {
            self.result
                .front
                .iter()
                .map(|s| SolutionJson::new(s, Some(class_name(s.joints())), None))
                .collect()
        });
        DesignJson {
            schema: JSON_SCHEMA,
            target: &self.target_name,
            closed: self.closed,
            solutions,
            front,
            timings: self.result.timings,
            counts: self.result.counts,
            options: &self.options.synthesis,
            atlas: self.atlas.display().to_string(),
            retriever: &self.retriever,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn overrides(value: serde_json::Value) -> anyhow::Result<DesignOptions> {
        DesignOptions::from_overrides("default", value.as_object().unwrap())
    }

    #[test]
    fn overrides_set_fields_by_name_over_the_preset() {
        let options = overrides(json!({
            "seed": 3,
            "max_extent": null,
            "stage2_iterations": 40,
            "bfgs": {"initial_step": 0.05},
            "max_layers": 4,
        }))
        .unwrap();
        let default = SynthesisOptions::default();
        assert_eq!(options.synthesis.seed, 3);
        assert_eq!(options.synthesis.max_extent, None);
        assert_eq!(options.synthesis.stage2_iterations, 40);
        assert_eq!(options.synthesis.retrieve, default.retrieve);
        assert_eq!(options.synthesis.bfgs.initial_step, 0.05);
        assert_eq!(options.synthesis.bfgs.c2, default.bfgs.c2);
        assert_eq!(options.max_layers, Some(4));
        assert!(options.wants_layering());
        let reference = DesignOptions::from_overrides("reference", &Default::default()).unwrap();
        assert_eq!(reference.synthesis.keep, SynthesisOptions::reference().keep);
    }

    #[test]
    fn bad_overrides_are_named() {
        let message = |value| overrides(value).unwrap_err().to_string();
        assert!(message(json!({"sead": 1})).contains("unknown option \"sead\""));
        assert!(message(json!({"retrieve": "many"})).contains("option retrieve"));
        assert!(message(json!({"od_weight": -1.0})).contains("od_weight"));
        assert!(message(json!({"bfgs": {"nope": 1}})).contains("unknown option bfgs.nope"));
        assert!(message(json!({"max_layers": 0})).contains("max_layers"));
        let preset = DesignOptions::from_overrides("quick", &Default::default()).unwrap_err();
        assert!(preset.to_string().contains("unknown preset"), "{preset}");
    }
}
