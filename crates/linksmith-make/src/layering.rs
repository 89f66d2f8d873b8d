//! Layer assignment: the result type and the driver that runs the collision
//! analysis, the greedy heuristic and the MILP.

use std::time::{Duration, Instant};

use linksmith_mech::Mechanism;
use serde::{Deserialize, Serialize};

use crate::collision::{CollisionReport, collisions_of_parts};
use crate::error::{Error, Result};
use crate::greedy::{exists_layering, greedy_layering};
use crate::milp::{self, MilpOutcome};
use crate::motion::Motion;
use crate::options::LayerOptions;
use crate::plates::{Part, PartKind, bars};
use crate::problem::Problem;
use crate::tabu::tabu_layering;

/// The layer span of a free joint's pin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PinSpan {
    /// The joint.
    pub joint: usize,
    /// Lowest and highest layer the pin passes through (those of its own links).
    pub span: [usize; 2],
}

/// A layer per part (and so per link), and how it was found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layering {
    /// Number of layers used (layers are `0..layers`, 0 at the bottom).
    pub layers: usize,
    /// Layer of each link, in the mechanism's edge order (a plate's links share its layer).
    pub link_layers: Vec<usize>,
    /// The parts that were layered: plates and bars, every link in exactly one. Empty
    /// (in a layering written before plates existed) means every link is a bar.
    #[serde(default)]
    pub parts: Vec<Part>,
    /// Rigid groups that [`layer_assignment`] cut as bars because their plate's hull
    /// blocked every stacking (their links are bars in `parts`).
    #[serde(default)]
    pub split_plates: Vec<Part>,
    /// Span of every free joint's pin. Ground joints carry no pin through the stack: each
    /// link is grounded from its own side.
    pub pins: Vec<PinSpan>,
    /// True when the layer count is proven minimal (by the MILP, or because the greedy
    /// layering meets the clique lower bound).
    pub optimal: bool,
    /// True when the MILP gave up without a solution and this is the greedy layering.
    pub greedy_fallback: bool,
    /// A lower bound on the layer count (the largest set of pairwise colliding links).
    pub lower_bound: usize,
    /// Seconds spent solving (greedy and MILP; the collision analysis excluded).
    pub seconds: f64,
}

impl Layering {
    /// Builds the result from per-link layers (compacted to `0..layers`), every link a bar.
    pub fn from_link_layers(mechanism: &Mechanism, link_layers: &[usize]) -> Self {
        Self::from_part_layers(mechanism, bars(mechanism), link_layers)
    }

    /// Builds the result from `parts` (covering every link once) and a layer per part
    /// (compacted to `0..layers`).
    pub fn from_part_layers(
        mechanism: &Mechanism,
        parts: Vec<Part>,
        part_layers: &[usize],
    ) -> Self {
        let part_layers = compact(part_layers);
        let mut link_layers = vec![0; mechanism.edges().len()];
        for (part, &layer) in parts.iter().zip(&part_layers) {
            for &e in &part.links {
                link_layers[e] = layer;
            }
        }
        let layers = part_layers.iter().map(|&l| l + 1).max().unwrap_or(0);
        Self {
            layers,
            pins: pin_spans(mechanism, &link_layers),
            link_layers,
            parts,
            split_plates: Vec::new(),
            optimal: false,
            greedy_fallback: false,
            lower_bound: 0,
            seconds: 0.0,
        }
    }

    /// The layer of part `part` (an index into [`Layering::parts`]).
    pub fn part_layer(&self, part: usize) -> usize {
        self.link_layers[self.parts[part].links[0]]
    }

    /// The parts, or every link a bar when the layering lists none.
    pub fn parts_or_bars(&self, mechanism: &Mechanism) -> Vec<Part> {
        if self.parts.is_empty() {
            bars(mechanism)
        } else {
            self.parts.clone()
        }
    }

    /// The number of plates.
    pub fn plate_count(&self) -> usize {
        self.parts
            .iter()
            .filter(|p| p.kind == PartKind::Plate)
            .count()
    }

    /// The links on `layer`, as edge indices.
    pub fn links_on(&self, layer: usize) -> Vec<usize> {
        (0..self.link_layers.len())
            .filter(|&e| self.link_layers[e] == layer)
            .collect()
    }
}

/// Renumbers layers so the used ones are `0..count`, keeping their order.
fn compact(layers: &[usize]) -> Vec<usize> {
    let mut used: Vec<usize> = layers.to_vec();
    used.sort_unstable();
    used.dedup();
    layers
        .iter()
        .map(|l| used.binary_search(l).expect("present"))
        .collect()
}

/// Pin spans of every free joint under `link_layers`.
pub fn pin_spans(mechanism: &Mechanism, link_layers: &[usize]) -> Vec<PinSpan> {
    let edges = mechanism.edges();
    (0..mechanism.joint_count())
        .filter(|&j| !mechanism.ground()[j])
        .filter_map(|joint| {
            let own: Vec<usize> = (0..edges.len())
                .filter(|&e| edges[e].contains(&joint))
                .map(|e| link_layers[e])
                .collect();
            let lo = own.iter().copied().min()?;
            let hi = own.iter().copied().max()?;
            Some(PinSpan {
                joint,
                span: [lo, hi],
            })
        })
        .collect()
}

/// Runs the collision analysis and the layer-assignment MILP on `mechanism`.
///
/// Errors: [`Error::Locks`] when the mechanism cannot move through its crank-angle range,
/// [`Error::NotManufacturable`] (naming a minimal conflict) when no stacking exists,
/// [`Error::TooManyLayers`] above `options.max_layers`.
///
/// With `options.plates`, each rigid group is one plate. A plate's hull is larger than its
/// bars, so it can block every stacking (a big plate that pins of other links must cross);
/// then the plates in the blocking set are cut as bars instead and the layering is solved
/// again, down to bars only (listed in [`Layering::split_plates`]).
pub fn layer_assignment(mechanism: &Mechanism, options: &LayerOptions) -> Result<Layering> {
    options.validate()?;
    let started = Instant::now();
    let motion = Motion::replay(mechanism, options.steps)?;
    let mut parts = if options.plates {
        crate::plates::parts(mechanism)
    } else {
        bars(mechanism)
    };
    let mut split = Vec::new();
    loop {
        let report = collisions_of_parts(mechanism, &motion, parts.clone(), options);
        // Each attempt gets the full time limit: the last one, on fewer plates, is the one
        // whose result counts.
        let problem = match attempt(mechanism, &report, options, Instant::now()) {
            Attempt::Done(result) => {
                return result.map(|mut layering| {
                    layering.split_plates = split;
                    layering.seconds = started.elapsed().as_secs_f64();
                    layering
                });
            }
            Attempt::Infeasible(problem) => problem,
        };
        let (kept, minimal) = minimal_conflict(&problem, options.time_limit);
        // The plates among the conflict's parts. With none, bars alone block (the kept set
        // contains a minimal conflict even when it was not reduced in time), and cutting
        // plates as bars cannot help.
        let mut blocking: Vec<usize> = kept
            .iter()
            .flat_map(|&(joint, obstacle)| {
                let attached = problem
                    .pins
                    .iter()
                    .find(|pin| pin.joint == joint)
                    .map(|pin| pin.attached.clone())
                    .unwrap_or_default();
                attached.into_iter().chain([obstacle])
            })
            .filter(|&p| report.parts[p].kind == PartKind::Plate)
            .collect();
        if blocking.is_empty() {
            return Err(Error::NotManufacturable {
                conflict: describe_conflict(mechanism, &report, &kept, minimal),
            });
        }
        blocking.sort_unstable();
        blocking.dedup();
        let mut next = Vec::new();
        for (p, part) in parts.into_iter().enumerate() {
            if blocking.binary_search(&p).is_ok() {
                next.extend(part.links.iter().map(|&e| {
                    let [i, j] = mechanism.edges()[e];
                    crate::plates::bar(e, i, j)
                }));
                split.push(part);
            } else {
                next.push(part);
            }
        }
        next.sort_by_key(|part| part.links[0]);
        parts = next;
    }
}

/// [`layer_assignment`] on an existing collision report of `mechanism`.
///
/// The parts are the report's as they are: no plate is split when they block every
/// stacking (see [`layer_assignment`]).
pub fn layer_assignment_for(
    mechanism: &Mechanism,
    report: &CollisionReport,
    options: &LayerOptions,
) -> Result<Layering> {
    options.validate()?;
    match attempt(mechanism, report, options, Instant::now()) {
        Attempt::Done(result) => result,
        Attempt::Infeasible(problem) => {
            let (kept, minimal) = minimal_conflict(&problem, options.time_limit);
            Err(Error::NotManufacturable {
                conflict: describe_conflict(mechanism, report, &kept, minimal),
            })
        }
    }
}

/// The outcome of one layering attempt on fixed parts.
enum Attempt {
    /// A layering, or an error other than infeasibility.
    Done(Result<Layering>),
    /// No stacking of these parts exists.
    Infeasible(Problem),
}

fn attempt(
    mechanism: &Mechanism,
    report: &CollisionReport,
    options: &LayerOptions,
    started: Instant,
) -> Attempt {
    match solve(mechanism, report, options, started) {
        Ok(Ok(layering)) => Attempt::Done(Ok(layering)),
        Ok(Err(problem)) => Attempt::Infeasible(problem),
        Err(error) => Attempt::Done(Err(error)),
    }
}

/// The layering of the report's parts; `Ok(Err(problem))` when none exists.
fn solve(
    mechanism: &Mechanism,
    report: &CollisionReport,
    options: &LayerOptions,
    started: Instant,
) -> Result<Result<Layering, Problem>> {
    let problem = Problem::new(mechanism.ground(), report);
    let lower_bound = problem.clique_bound();
    let greedy = greedy_layering(&problem, options.greedy_rounds, 0x5eed);
    let finish = |layers: &[usize], optimal: bool, fallback: bool| -> Result<Layering> {
        let mut layering = Layering::from_part_layers(mechanism, report.parts.clone(), layers);
        layering.optimal = optimal || layering.layers <= lower_bound;
        layering.greedy_fallback = fallback;
        layering.lower_bound = lower_bound;
        layering.seconds = started.elapsed().as_secs_f64();
        if let Some(max) = options.max_layers
            && layering.layers > max
        {
            return Err(Error::TooManyLayers {
                max_layers: max,
                needed: if layering.optimal {
                    layering.layers
                } else {
                    lower_bound.max(max + 1)
                },
            });
        }
        Ok(layering)
    };
    let greedy = improve(
        &problem,
        greedy,
        lower_bound,
        started + options.time_limit / 4,
    );
    let upper = greedy
        .as_ref()
        .map(|g| g.iter().map(|&l| l + 1).max().unwrap_or(0));
    if let (Some(g), Some(ub)) = (&greedy, upper)
        && ub <= lower_bound
    {
        return finish(g, true, false).map(Ok);
    }
    let k = upper.unwrap_or(problem.parts);
    let outcome = milp::solve(
        &problem,
        k,
        lower_bound,
        greedy.as_deref(),
        options.time_limit,
        true,
    )?;
    match (outcome, greedy) {
        (MilpOutcome::Solved { layers, optimal }, greedy) => {
            if problem.satisfied_by(&layers) {
                finish(&layers, optimal, false).map(Ok)
            } else if let Some(g) = greedy {
                // A solver answer that fails the model's own constraints (rounding) is not
                // trusted.
                finish(&g, false, true).map(Ok)
            } else {
                Err(Error::Solver(
                    "the MILP returned an invalid layering".into(),
                ))
            }
        }
        (MilpOutcome::Infeasible, Some(g)) => {
            // Cannot happen with the greedy layering as a feasible point; keep it.
            finish(&g, false, true).map(Ok)
        }
        (MilpOutcome::Infeasible, None) => Ok(Err(problem)),
        (MilpOutcome::GaveUp(_), Some(g)) => finish(&g, false, true).map(Ok),
        (MilpOutcome::GaveUp(reason), None) => Err(Error::Solver(format!(
            "{reason} (no greedy layering either; raise the time limit)"
        ))),
    }
}

/// Tabu search from the greedy layering (or from scratch when the greedy got stuck) for a
/// layering with fewer layers, down to the lower bound or until `deadline`.
fn improve(
    problem: &Problem,
    greedy: Option<Vec<usize>>,
    lower_bound: usize,
    deadline: Instant,
) -> Option<Vec<usize>> {
    const ITERATIONS: usize = 200_000;
    let mut best = match greedy {
        Some(g) => g,
        None => {
            let start = vec![0; problem.parts];
            tabu_layering(problem, problem.parts, &start, deadline, ITERATIONS, 11)?
        }
    };
    loop {
        let count = best.iter().map(|&l| l + 1).max().unwrap_or(0);
        if count <= lower_bound || Instant::now() >= deadline {
            return Some(best);
        }
        match tabu_layering(
            problem,
            count - 1,
            &best,
            deadline,
            ITERATIONS,
            count as u64,
        ) {
            Some(z) => best = z,
            None => return Some(best),
        }
    }
}

/// Feasibility of a problem: greedy first, the MILP when the greedy gets stuck.
fn feasible(problem: &Problem, time_limit: Duration) -> Option<bool> {
    if greedy_layering(problem, 60, 7).is_some() {
        return Some(true);
    }
    if let Some(answer) = exists_layering(problem, 200_000) {
        return Some(answer);
    }
    match milp::solve(problem, problem.parts, 1, None, time_limit, false) {
        Ok(MilpOutcome::Solved { .. }) => Some(true),
        Ok(MilpOutcome::Infeasible) => Some(false),
        _ => None,
    }
}

/// A minimal set of pin obstructions `(joint, part)` that cannot all be avoided (a deletion
/// filter: drop each obstruction in turn and keep it dropped if the rest stays
/// infeasible), and whether it was reduced to a minimal one within `time_limit`.
fn minimal_conflict(problem: &Problem, time_limit: Duration) -> (Vec<(usize, usize)>, bool) {
    let deadline = Instant::now() + time_limit;
    let mut kept = problem.obstructions();
    let mut minimal = true;
    let mut index = 0;
    while index < kept.len() {
        let now = Instant::now();
        if now >= deadline {
            minimal = false;
            break;
        }
        let candidate: Vec<(usize, usize)> = kept
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != index)
            .map(|(_, &o)| o)
            .collect();
        let sub = problem.filtered(|j, l| candidate.contains(&(j, l)));
        match feasible(&sub, deadline - now) {
            Some(false) => kept = candidate,
            Some(true) => index += 1,
            None => {
                minimal = false;
                break;
            }
        }
    }
    (kept, minimal)
}

/// A conflict from [`minimal_conflict`] in words.
fn describe_conflict(
    mechanism: &Mechanism,
    report: &CollisionReport,
    kept: &[(usize, usize)],
    minimal: bool,
) -> String {
    let edges = mechanism.edges();
    let name = |p: usize| report.parts[p].describe(edges);
    let mut parts = Vec::new();
    for &(joint, obstacle) in kept {
        let own: Vec<String> = (0..report.parts.len())
            .filter(|&p| report.parts[p].contains_joint(joint))
            .map(name)
            .collect();
        parts.push(format!(
            "the pin of joint {joint} (holding {}) passes over {}",
            own.join(", "),
            name(obstacle)
        ));
    }
    let mut text = parts.join("; ");
    text.push_str(if minimal {
        " (these cannot all be cleared by any stacking order)"
    } else {
        " (not reduced to a minimal set within the time limit)"
    });
    text
}

/// The first candidate, in the given order (best first), that has a layering, with its
/// index; candidates that lock, cannot be stacked or need more than `max_layers` are
/// skipped. Pass the final optimised positions: a layering of an earlier stage of the
/// optimisation says nothing about the result.
pub fn first_manufacturable<'a>(
    candidates: impl IntoIterator<Item = &'a Mechanism>,
    options: &LayerOptions,
) -> Option<(usize, Layering)> {
    candidates
        .into_iter()
        .enumerate()
        .find_map(|(index, mechanism)| {
            layer_assignment(mechanism, options)
                .ok()
                .map(|layering| (index, layering))
        })
}
