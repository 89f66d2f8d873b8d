//! BFGS with a Wolfe line search that refuses locking configurations, run on many
//! candidates in parallel (each candidate's run is sequential and independent, so results
//! do not depend on the thread count).

use crate::objective::{Problem, Scratch};

/// Settings of the BFGS refinement.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BfgsOptions {
    /// Sufficient-decrease constant of the Wolfe conditions.
    pub c1: f64,
    /// Curvature constant of the Wolfe conditions.
    pub c2: f64,
    /// Stop a candidate once the gradient's largest component falls below this.
    pub gradient_tolerance: f64,
    /// Largest coordinate change of the very first step (working frame: the target has
    /// unit RMS radius), before any curvature is known.
    pub initial_step: f64,
    /// Objective evaluations allowed per line search.
    pub max_line_search: usize,
}

impl Default for BfgsOptions {
    fn default() -> Self {
        Self {
            c1: 1e-4,
            c2: 0.9,
            gradient_tolerance: 1e-9,
            initial_step: 0.02,
            max_line_search: 20,
        }
    }
}

/// Why a candidate stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Still improving when its iterations ran out.
    Running,
    /// Gradient below tolerance.
    Converged,
    /// No step along the search direction decreased the objective.
    Stalled,
    /// The starting point itself locks or is invalid.
    Infeasible,
}

/// One candidate's optimiser state, kept between stages.
#[derive(Debug, Clone)]
pub struct State {
    /// Current variables.
    pub x: Vec<f64>,
    /// Objective at `x` (infinite when infeasible).
    pub value: f64,
    gradient: Vec<f64>,
    /// Inverse Hessian approximation, row-major; empty until initialised.
    inverse_hessian: Vec<f64>,
    /// Objective after each iteration (the first entry is the start).
    pub history: Vec<f64>,
    /// Why it stopped (or `Running`).
    pub status: Status,
    /// Objective evaluations spent.
    pub evaluations: usize,
}

impl State {
    /// A fresh state at `x`.
    pub fn new(x: Vec<f64>) -> Self {
        Self {
            x,
            value: f64::INFINITY,
            gradient: Vec::new(),
            inverse_hessian: Vec::new(),
            history: Vec::new(),
            status: Status::Running,
            evaluations: 0,
        }
    }

    /// Forgets the gradient (and curvature) so the next run re-evaluates at `x`: needed
    /// when the objective changes between stages (another sample count).
    pub fn reset_objective(&mut self) {
        self.gradient.clear();
        if self.status != Status::Infeasible {
            self.status = Status::Running;
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Runs up to `iterations` BFGS iterations on one candidate, stopping early (still
/// `Running`) once `deadline` has passed.
pub fn run(
    problem: &Problem<'_>,
    state: &mut State,
    iterations: usize,
    options: &BfgsOptions,
    scratch: &mut Scratch,
    deadline: Option<std::time::Instant>,
) {
    let m = problem.dimension();
    assert_eq!(state.x.len(), m);
    if state.status == Status::Infeasible {
        return;
    }
    if state.gradient.len() != m {
        state.gradient = vec![0.0; m];
        match problem.evaluate(&state.x, Some(&mut state.gradient), scratch) {
            Some(value) => state.value = value,
            None => {
                state.value = f64::INFINITY;
                state.status = Status::Infeasible;
                return;
            }
        }
        state.evaluations += 1;
        if state.history.is_empty() {
            state.history.push(state.value);
        }
    }
    let mut direction = vec![0.0; m];
    let mut trial = vec![0.0; m];
    let mut trial_gradient = vec![0.0; m];
    let mut best_trial = vec![0.0; m];
    let mut best_trial_gradient = vec![0.0; m];
    for _ in 0..iterations {
        if state.status != Status::Running
            || deadline.is_some_and(|d| std::time::Instant::now() >= d)
        {
            break;
        }
        let g_max = state.gradient.iter().fold(0.0_f64, |a, g| a.max(g.abs()));
        if g_max < options.gradient_tolerance {
            state.status = Status::Converged;
            break;
        }
        let first = state.inverse_hessian.is_empty();
        if first {
            identity(&mut state.inverse_hessian, m, options.initial_step / g_max);
        }
        // A failed line search along a direction built from curvature retries once from a
        // scaled steepest-descent step: curvature gathered where a steep penalty dominated
        // misleads elsewhere, and stopping there left a third of stage 2's candidates on the
        // alphabet's strokes stalled in its first round (9 % of the hardest letters'
        // error, docs/RESULTS.md).
        // The same restart serves a direction that does not descend (curvature information
        // went bad); from the identity every direction with a nonzero gradient descends.
        let mut fresh = first;
        let accepted = loop {
            let slope = descent_direction(state, &mut direction, m);
            let accepted = (slope < 0.0)
                .then(|| {
                    line_search(
                        problem,
                        state,
                        &direction,
                        slope,
                        options,
                        scratch,
                        (&mut trial, &mut trial_gradient),
                        (&mut best_trial, &mut best_trial_gradient),
                    )
                })
                .flatten();
            if accepted.is_some() || fresh {
                break accepted;
            }
            identity(&mut state.inverse_hessian, m, options.initial_step / g_max);
            fresh = true;
        };
        let Some(value) = accepted else {
            state.status = Status::Stalled;
            break;
        };

        // s = x_new - x, y = g_new - g; skip the update unless y's is safely positive.
        let s: Vec<f64> = best_trial
            .iter()
            .zip(&state.x)
            .map(|(a, b)| a - b)
            .collect();
        let y: Vec<f64> = best_trial_gradient
            .iter()
            .zip(&state.gradient)
            .map(|(a, b)| a - b)
            .collect();
        let ys = dot(&y, &s);
        let yy = dot(&y, &y);
        let ss = dot(&s, &s);
        if ys > 1e-12 * (yy * ss).sqrt() && ys > 0.0 {
            if first {
                identity(&mut state.inverse_hessian, m, ys / yy);
            }
            bfgs_update(&mut state.inverse_hessian, &s, &y, ys, m);
        }
        state.x.copy_from_slice(&best_trial);
        state.gradient.copy_from_slice(&best_trial_gradient);
        state.value = value;
        state.history.push(value);
    }
}

/// `direction = -H g`; returns the slope `g . direction`.
fn descent_direction(state: &State, direction: &mut [f64], m: usize) -> f64 {
    mat_vec(&state.inverse_hessian, &state.gradient, direction, m);
    direction.iter_mut().for_each(|d| *d = -*d);
    dot(&state.gradient, direction)
}

/// Backtracking with expansion along `direction` from `state.x`: halve on failure (or lock),
/// double while the curvature condition says the step is too short. The accepted point and
/// its gradient are left in `best`; returns its value, `None` when no step decreased the
/// objective enough.
#[allow(clippy::too_many_arguments)]
fn line_search(
    problem: &Problem<'_>,
    state: &mut State,
    direction: &[f64],
    slope: f64,
    options: &BfgsOptions,
    scratch: &mut Scratch,
    (trial, trial_gradient): (&mut [f64], &mut [f64]),
    (best_trial, best_trial_gradient): (&mut [f64], &mut [f64]),
) -> Option<f64> {
    let mut alpha = 1.0;
    let mut accepted = None;
    let mut expansions = 0;
    for _ in 0..options.max_line_search {
        for ((t, x), d) in trial.iter_mut().zip(&state.x).zip(direction) {
            *t = x + alpha * d;
        }
        state.evaluations += 1;
        match problem.evaluate(trial, Some(trial_gradient), scratch) {
            Some(f) if f <= state.value + options.c1 * alpha * slope => {
                best_trial.copy_from_slice(trial);
                best_trial_gradient.copy_from_slice(trial_gradient);
                accepted = Some(f);
                let new_slope = dot(trial_gradient, direction);
                if new_slope < options.c2 * slope && expansions < 4 {
                    expansions += 1;
                    alpha *= 2.0;
                    continue;
                }
                break;
            }
            _ => {
                if accepted.is_some() {
                    break;
                }
                alpha *= 0.5;
            }
        }
    }
    accepted
}

fn identity(h: &mut Vec<f64>, m: usize, scale: f64) {
    h.clear();
    h.resize(m * m, 0.0);
    for i in 0..m {
        h[i * m + i] = scale;
    }
}

fn mat_vec(h: &[f64], v: &[f64], out: &mut [f64], m: usize) {
    for i in 0..m {
        out[i] = dot(&h[i * m..(i + 1) * m], v);
    }
}

/// `H <- (I - rho s y^T) H (I - rho y s^T) + rho s s^T`, `rho = 1 / y's`.
fn bfgs_update(h: &mut [f64], s: &[f64], y: &[f64], ys: f64, m: usize) {
    let rho = 1.0 / ys;
    let mut hy = vec![0.0; m];
    mat_vec(h, y, &mut hy, m);
    let yhy = dot(y, &hy);
    let factor = (1.0 + rho * yhy) * rho;
    for i in 0..m {
        for j in 0..m {
            h[i * m + j] += factor * s[i] * s[j] - rho * (hy[i] * s[j] + s[i] * hy[j]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::ObjectiveOptions;
    use linksmith_kin::random::{RandomOptions, random_mechanism};
    use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
    use rand::SeedableRng;

    #[test]
    fn a_failed_line_search_retries_from_steepest_descent() {
        // Regression: a line search along a direction from misleading curvature (gathered
        // where a steep penalty dominated) failed and stopped the candidate for good; on
        // the alphabet's strokes a third of stage 2's candidates stalled so in its first
        // round. Here the curvature is poisoned on purpose: an inverse Hessian 1e9 times too
        // large puts every trial of the line search far out.
        let mechanism = (0..)
            .map(|seed| {
                random_mechanism(
                    &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
                    RandomOptions {
                        joints: 7,
                        margin: 0.05,
                        ..Default::default()
                    },
                )
            })
            .find(|m| {
                let mut paths = Trajectories::default();
                let angles = CrankAngles::linspace(0.0, std::f64::consts::TAU, 120);
                simulate(&Linkage::new(m), m.positions(), &angles, &mut paths).is_full()
            })
            .unwrap();
        let linkage = Linkage::new(&mechanism);
        let mut paths = Trajectories::default();
        simulate(
            &linkage,
            mechanism.positions(),
            &CrankAngles::linspace(0.0, std::f64::consts::TAU, 64),
            &mut paths,
        );
        // The mechanism's own path, moved: a fit with room to improve.
        let target: Vec<[f64; 2]> = paths.points(mechanism.target())[..63]
            .iter()
            .map(|p| [1.1 * p[0] + 0.05, 0.9 * p[1]])
            .collect();
        let dense = linksmith_curve::resample(
            &target,
            crate::objective::OD_OVERSAMPLING * target.len(),
            true,
        );
        let problem = Problem::new(
            &linkage,
            &dense,
            true,
            ObjectiveOptions {
                steps: 120,
                od_weight: 0.25,
                chamfer_smoothing: 0.01,
                ..ObjectiveOptions::default()
            },
        );
        let options = BfgsOptions::default();
        let mut scratch = Scratch::new(dense.len());
        let x: Vec<f64> = mechanism.positions().iter().flatten().copied().collect();
        let mut state = State::new(x);
        run(&problem, &mut state, 3, &options, &mut scratch, None);
        assert_eq!(state.status, Status::Running);
        state.inverse_hessian.iter_mut().for_each(|h| *h *= 1e9);
        let before = state.value;
        let m = problem.dimension();
        let mut direction = vec![0.0; m];
        let slope = descent_direction(&state, &mut direction, m);
        let (mut t, mut tg, mut b, mut bg) =
            (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        let mut probe = state.clone();
        assert!(
            line_search(
                &problem,
                &mut probe,
                &direction,
                slope,
                &options,
                &mut scratch,
                (&mut t, &mut tg),
                (&mut b, &mut bg),
            )
            .is_none(),
            "the poisoned direction must fail its line search"
        );
        run(&problem, &mut state, 1, &options, &mut scratch, None);
        assert_eq!(state.status, Status::Running);
        assert!(state.value < before, "{} -> {}", before, state.value);
    }

    #[test]
    fn update_satisfies_the_secant_equation() {
        let m = 3;
        let mut h = vec![0.0; 9];
        identity(&mut h, m, 1.0);
        let s = [0.3, -0.2, 0.5];
        let y = [0.4, 0.1, 0.6];
        bfgs_update(&mut h, &s, &y, dot(&s, &y), m);
        let mut hy = vec![0.0; 3];
        mat_vec(&h, &y, &mut hy, m);
        for k in 0..3 {
            assert!((hy[k] - s[k]).abs() < 1e-12);
        }
    }
}
