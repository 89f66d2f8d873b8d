//! Seeded random valid mechanisms, for tests and benchmarks.
//!
//! Topology grown joint by joint (LINKS style): joint 0 the crank pivot, 1 the crank tip, 2 a
//! ground joint; each further joint is either a new ground joint or a free joint linked to
//! two earlier joints (never two ground ones; a new ground joint is used by the next free
//! joint). Positions are uniform in the unit square with the pivot at the centre; each free
//! joint is resampled until its dyad assembles at every checked angle with a margin, so the
//! result turns fully. The atlas generator is the production version of this.

use linksmith_mech::{Mechanism, MechanismJson};
use rand::Rng;

use crate::linkage::Linkage;
use crate::solver::{CrankAngles, Trajectories, simulate};

/// Options for [`random_mechanism`].
#[derive(Debug, Clone, Copy)]
pub struct RandomOptions {
    /// Number of joints (4..=20).
    pub joints: usize,
    /// Crank angles checked for a full turn.
    pub check_steps: usize,
    /// Required slack in each dyad's triangle inequality, relative to the link lengths,
    /// so the mechanism is not near a singular position anywhere on the turn.
    pub margin: f64,
    /// Probability that a new joint is a ground joint.
    pub ground_probability: f64,
}

impl Default for RandomOptions {
    fn default() -> Self {
        Self {
            joints: 8,
            check_steps: 200,
            margin: 0.02,
            ground_probability: 0.25,
        }
    }
}

/// A random mechanism with `options.joints` joints that turns fully, target = last joint.
pub fn random_mechanism(rng: &mut impl Rng, options: RandomOptions) -> Mechanism {
    assert!((4..=linksmith_mech::MAX_JOINTS).contains(&options.joints));
    let angles = CrankAngles::linspace(0.0, std::f64::consts::TAU, options.check_steps);
    'restart: loop {
        let n = options.joints;
        let mut ground = vec![true, false, true];
        let mut positions = vec![[0.5, 0.5], [0.5 + rng.random_range(0.03..0.12), 0.5]];
        positions.push(random_point(rng));
        let mut edges = vec![[0usize, 1usize]];
        let mut unused_ground = Some(2usize);
        let mut paths = Trajectories::default();
        while positions.len() < n {
            let k = positions.len();
            let remaining = n - k;
            if remaining >= 2
                && unused_ground.is_none()
                && rng.random_bool(options.ground_probability)
            {
                ground.push(true);
                positions.push(random_point(rng));
                unused_ground = Some(k);
                continue;
            }
            let moving: Vec<usize> = (1..k).filter(|&j| !ground[j]).collect();
            let first = match unused_ground.take() {
                Some(g) => g,
                None => {
                    let candidates: Vec<usize> = (0..k).filter(|&j| j != 0).collect();
                    candidates[rng.random_range(0..candidates.len())]
                }
            };
            let second = loop {
                let pool: &[usize] = if ground[first] { &moving } else { &[] };
                let pick = if pool.is_empty() {
                    rng.random_range(1..k)
                } else {
                    pool[rng.random_range(0..pool.len())]
                };
                if pick != first && !(ground[pick] && ground[first]) {
                    break pick;
                }
            };
            ground.push(false);
            edges.push([first, k]);
            edges.push([second, k]);
            positions.push([0.0, 0.0]);
            let mut placed = false;
            for _ in 0..200 {
                positions[k] = random_point(rng);
                let spec = MechanismJson {
                    name: None,
                    units: None,
                    positions: positions.clone(),
                    ground: ground.clone(),
                    edges: edges.clone(),
                    crank: [0, 1],
                    target: k,
                    crank_angle_range: None,
                    extra: Default::default(),
                };
                let Ok(mechanism) = Mechanism::new(spec) else {
                    continue;
                };
                let linkage = Linkage::new(&mechanism);
                if simulate(&linkage, &positions, &angles, &mut paths).is_full()
                    && has_margin(&paths, &positions, first, second, k, options.margin)
                {
                    placed = true;
                    break;
                }
            }
            if !placed {
                continue 'restart;
            }
        }
        let spec = MechanismJson {
            name: None,
            units: None,
            positions,
            ground,
            edges,
            crank: [0, 1],
            target: n - 1,
            crank_angle_range: None,
            extra: Default::default(),
        };
        match Mechanism::new(spec) {
            Ok(mechanism) => return mechanism,
            Err(_) => continue 'restart,
        }
    }
}

fn random_point(rng: &mut impl Rng) -> [f64; 2] {
    [rng.random::<f64>(), rng.random::<f64>()]
}

/// The dyad of joint `k` on parents `i`, `j` stays away from its singular positions.
fn has_margin(
    paths: &Trajectories,
    positions: &[[f64; 2]],
    i: usize,
    j: usize,
    k: usize,
    margin: f64,
) -> bool {
    let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let gi = dist(positions[k], positions[i]);
    let gj = dist(positions[k], positions[j]);
    let slack = margin * (gi + gj);
    (0..paths.steps()).all(|t| {
        let d = dist(paths.point(i, t), paths.point(j, t));
        d > (gi - gj).abs() + slack && d < gi + gj - slack
    })
}
