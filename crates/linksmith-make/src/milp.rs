//! The layer-assignment MILP, solved through `good_lp` (microlp by default, HiGHS with the
//! `highs` feature).
//!
//! The paper's constraints, in an assignment form (the paper's big-M ordering model does
//! not finish in 60 s at 20 links; this one solves 30):
//!
//! ```text
//! w[i][l] in {0,1}     link i on layer l, l < K (K = the greedy upper bound)
//! y[l]   in [0,1]      layer l used;  y[l] >= y[l+1] (used layers are a prefix),
//!                      y[l] = 1 for l below the clique lower bound
//! s[j][l] in [0,1]     layer l lies inside free pin j's span [u_j, v_j]
//! min sum_l y[l]
//! sum_l w[i][l] = 1                                   every link on one layer
//! sum_{i in Q} w[i][l] <= y[l]                        every clique Q of colliding links
//! s[j][l] >= P[a][l] + Q[b][l] - 1  for a, b in A_j   the span covers j's links, with
//!            P[a][l] = sum_{m<=l} w[a][m], Q[b][l] = sum_{m>=l} w[b][m]
//! w[i][l] + s[j][l] <= 1            for i in C_j      a link the pin passes over lies
//!                                                     wholly above or below the span
//! z[a] + 1 <= z[b] for one colliding pair (a, b)      breaks the mirror symmetry
//! ```
//!
//! `z_i = sum_l l w[i][l]`, and the spans are read back as `u_j = min z`, `v_j = max z`
//! over j's links. Colliding links on different layers is the clique constraint; the
//! disjunction "above or below the pin" is exact because `s[j][l]` is forced to 1 on every
//! layer between two of j's links.
//!
//! The items layered are parts (bars and plates, see `crate::plates`); "link" here means a
//! part.

use std::time::Duration;

use good_lp::{
    Expression, ProblemVariables, ResolutionError, Solution, SolverModel, Variable,
    WithInitialSolution, WithTimeLimit, variable,
};

use crate::error::{Error, Result};
use crate::problem::Problem;

/// What the MILP returned.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum MilpOutcome {
    /// A layering, proven optimal or not (the time limit ran out with an incumbent).
    Solved { layers: Vec<usize>, optimal: bool },
    /// No layering within `max_layers` exists.
    Infeasible,
    /// The solver stopped without a solution.
    GaveUp(String),
}

/// Name of the compiled-in backend.
pub const BACKEND: &str = if cfg!(feature = "highs") {
    "highs"
} else {
    "microlp"
};

/// Solves `problem` with at most `max_layers` layers and at least `lower_bound`, optionally
/// seeded with `initial` (a valid layering using at most `max_layers` layers).
pub(crate) fn solve(
    problem: &Problem,
    max_layers: usize,
    lower_bound: usize,
    initial: Option<&[usize]>,
    time_limit: Duration,
    minimise: bool,
) -> Result<MilpOutcome> {
    let n = problem.parts;
    let k = max_layers;
    if n == 0 {
        return Ok(MilpOutcome::Solved {
            layers: Vec::new(),
            optimal: true,
        });
    }
    if k == 0 || lower_bound > k {
        return Ok(MilpOutcome::Infeasible);
    }
    let mut vars = ProblemVariables::new();
    let w: Vec<Vec<Variable>> = (0..n)
        .map(|_| (0..k).map(|_| vars.add(variable().binary())).collect())
        .collect();
    let y: Vec<Variable> = (0..k)
        .map(|l| {
            let v = variable()
                .min(if l < lower_bound { 1.0 } else { 0.0 })
                .max(1.0);
            vars.add(v)
        })
        .collect();
    let pins: Vec<usize> = (0..problem.pins.len())
        .filter(|&p| !problem.pins[p].obstacles.is_empty())
        .collect();
    let s: Vec<Vec<Variable>> = pins
        .iter()
        .map(|_| {
            (0..k)
                .map(|_| vars.add(variable().min(0.0).max(1.0)))
                .collect()
        })
        .collect();

    let objective: Expression = if minimise {
        y.iter().copied().sum()
    } else {
        Expression::from(0.0)
    };
    let mut constraints = Vec::new();
    for row in &w {
        let sum: Expression = row.iter().copied().sum();
        constraints.push(sum.eq(1.0));
    }
    for clique in problem.clique_cover() {
        for l in 0..k {
            let sum: Expression = clique.iter().map(|&i| w[i][l]).sum();
            constraints.push(sum.leq(y[l]));
        }
    }
    for l in 1..k {
        constraints.push(Expression::from(y[l]).leq(y[l - 1]));
    }
    let prefix = |a: usize, l: usize| -> Expression { (0..=l).map(|m| w[a][m]).sum() };
    let suffix = |b: usize, l: usize| -> Expression { (l..k).map(|m| w[b][m]).sum() };
    for (q, &p) in pins.iter().enumerate() {
        let pin = &problem.pins[p];
        for l in 0..k {
            for &a in &pin.attached {
                for &b in &pin.attached {
                    let bound = if a == b {
                        Expression::from(w[a][l])
                    } else {
                        prefix(a, l) + suffix(b, l) - 1.0
                    };
                    constraints.push(Expression::from(s[q][l]).geq(bound));
                }
            }
            for &o in &pin.obstacles {
                constraints.push((w[o][l] + s[q][l]).leq(1.0));
            }
        }
    }
    // Mirror symmetry: reversing the used layers maps solutions to solutions, so one
    // colliding pair may be ordered.
    if let Some((a, b)) = (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .find(|&(a, b)| problem.conflict[a][b])
    {
        let z = |i: usize| -> Expression { (0..k).map(|l| (l as f64) * w[i][l]).sum() };
        constraints.push((z(a) + 1.0).leq(z(b)));
    }

    let mut hint = Vec::new();
    if let Some(layers) = initial {
        let mut layers = layers.to_vec();
        // Apply the same mirror convention to the hint.
        if let Some((a, b)) = (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
            .find(|&(a, b)| problem.conflict[a][b])
            && layers[a] > layers[b]
        {
            let top = layers.iter().copied().max().unwrap_or(0);
            for l in layers.iter_mut() {
                *l = top - *l;
            }
        }
        let used = layers.iter().copied().max().map_or(0, |m| m + 1);
        for i in 0..n {
            for l in 0..k {
                hint.push((w[i][l], f64::from(u8::from(layers[i] == l))));
            }
        }
        for (l, &v) in y.iter().enumerate() {
            hint.push((v, f64::from(u8::from(l < used.max(lower_bound)))));
        }
        for (q, &p) in pins.iter().enumerate() {
            let [lo, hi] = Problem::span(&problem.pins[p], &layers);
            for l in 0..k {
                hint.push((s[q][l], f64::from(u8::from(lo <= l && l <= hi))));
            }
        }
    }

    let seconds = time_limit.as_secs_f64().max(0.01);
    let unsolved = vars.minimise(objective);
    #[cfg(feature = "highs")]
    let mut model = unsolved.using(good_lp::solvers::highs::highs);
    #[cfg(not(feature = "highs"))]
    let mut model = unsolved.using(good_lp::solvers::microlp::microlp);
    for c in constraints {
        model.add_constraint(c);
    }
    let model = model.with_time_limit(seconds);
    let model = if hint.is_empty() {
        model
    } else {
        model.with_initial_solution(hint)
    };
    match model.solve() {
        Ok(solution) => {
            let optimal = matches!(solution.status(), good_lp::solvers::SolutionStatus::Optimal);
            let layers: Vec<usize> = w
                .iter()
                .map(|row| {
                    row.iter()
                        .enumerate()
                        .max_by(|p, q| solution.value(*p.1).total_cmp(&solution.value(*q.1)))
                        .map_or(0, |(l, _)| l)
                })
                .collect();
            Ok(MilpOutcome::Solved { layers, optimal })
        }
        Err(ResolutionError::Infeasible) => Ok(MilpOutcome::Infeasible),
        Err(ResolutionError::Other(text)) => Ok(MilpOutcome::GaveUp(text.to_string())),
        Err(ResolutionError::Str(text)) if text.contains("ime limit") => {
            Ok(MilpOutcome::GaveUp(text))
        }
        Err(other) => Err(Error::Solver(other.to_string())),
    }
}
