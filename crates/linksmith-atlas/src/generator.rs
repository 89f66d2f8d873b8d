//! The mechanism generator: random topologies, random positions placed joint by joint with a
//! cheap-to-expensive assembly check, the usefulness filters, and the final full-turn check.
//!
//! For each free joint `k` on parents `i`, `j` a position is drawn uniformly in the unit
//! square; it fixes the link lengths `a = |ki|`, `b = |kj|` and the assembly side. The joint
//! assembles at crank angle `t` exactly when the parents' distance `d(t)` lies in
//! `[|a - b|, a + b]`; it is required to lie inside that interval by a margin
//! (`margin * (a + b)`) at 10 crank angles first (most bad draws fail here, for 10 dyad
//! evaluations), then at 200. A joint that fails is drawn again (the joints before it are
//! kept: resampling starts at the first failing joint); after `tries_per_joint` draws the
//! position set is abandoned. The target path at 200 angles is then screened (size,
//! near-circle), and only the survivors are built as a validated [`Mechanism`] and simulated
//! at the full 2000 steps with `linksmith-kin`, which is the authoritative full-turn check
//! and gives the dense path the stored curve is resampled from.
//!
//! The margin is what makes the 2000-step check a formality: between two of the 200
//! samples, 1/200 of a turn apart, the parents' distance would have to move by more than
//! the margin to leave the interval. Mechanisms that nearly lock are poor synthesis seeds
//! anyway (their paths have cusps and huge sensitivities).
//!
//! Everything a chunk does depends only on `(seed, chunk index)`: its random stream is
//! ChaCha8 seeded with `seed` on stream `chunk index`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::{Mechanism, MechanismJson};

use half::f16;

use crate::format::{CURVE_POINTS, MAX_JOINTS, SCAN_STRIDE};
use crate::manifest::JointStatistics;
use crate::options::GenerateOptions;
use crate::shape::ShapeWorkspace;
use crate::topology::{Topology, random_topology};

/// Mechanisms per generator chunk: the unit of parallel work and of determinism.
pub const CHUNK_SIZE: usize = 1024;
/// Crank steps of the final full-turn check (`linspace(0, 2 pi, 2000)`).
pub const FULL_STEPS: usize = 2000;
/// What the generator accepts, by revision: 2 certifies the full turn between the check
/// angles (revision 1 checked the angles only). Part of the default atlas's directory name,
/// so a cached atlas of another revision is not reused.
pub const GENERATOR_REVISION: u32 = 2;
const COARSE: usize = 10;
const FINE: usize = 200;

/// The crank pivot and tip of every generated mechanism (crank radius 0.05).
pub const CRANK_PIVOT: [f32; 2] = [0.5, 0.5];
/// See [`CRANK_PIVOT`].
pub const CRANK_TIP: [f32; 2] = [0.55, 0.5];

/// One generated mechanism in storage form.
#[derive(Debug, Clone)]
pub(crate) struct Record {
    pub n: u8,
    pub ground: [u8; MAX_JOINTS],
    pub adjacency: [u32; MAX_JOINTS],
    pub positions: [[f32; 2]; MAX_JOINTS],
    pub curve: RecordCurve,
    pub frame: [f64; 3],
    pub hash: u64,
}

/// A record's curve: the generator's 200 points, or the scan curve a compact part stores.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum RecordCurve {
    Full(Box<[[f32; 2]]>),
    Scan(Box<[[f16; 2]]>),
}

impl RecordCurve {
    /// The compact layout's scan curve: every [`SCAN_STRIDE`]-th point in half precision.
    pub fn scan(&self) -> Vec<[f16; 2]> {
        match self {
            RecordCurve::Full(curve) => scan_of(curve),
            RecordCurve::Scan(scan) => scan.to_vec(),
        }
    }
}

/// The scan curve of a 200-point curve.
pub(crate) fn scan_of(curve: &[[f32; 2]]) -> Vec<[f16; 2]> {
    curve
        .iter()
        .step_by(SCAN_STRIDE)
        .map(|p| [f16::from_f32(p[0]), f16::from_f32(p[1])])
        .collect()
}

/// The stored curve of a mechanism, from its row, computed exactly as the generator computes
/// it: the mechanism from the `f32` positions, the 2000-step simulation, the resampling. The
/// compact layout recomputes curves with it; buffers are reused between calls.
#[derive(Debug, Clone)]
pub(crate) struct CurveRecomputer {
    angles: CrankAngles,
    paths: Trajectories,
    shape: ShapeWorkspace,
}

impl Default for CurveRecomputer {
    fn default() -> Self {
        Self {
            angles: CrankAngles::linspace(0.0, std::f64::consts::TAU, FULL_STEPS),
            paths: Trajectories::default(),
            shape: ShapeWorkspace::default(),
        }
    }
}

impl CurveRecomputer {
    /// Fills `curve` (200 points) for the row; the error says why the row has no curve
    /// (only rows altered after writing fail).
    pub fn curve(
        &mut self,
        n: usize,
        ground: &[u8],
        adjacency: &[u32],
        positions: &[[f32; 2]],
        curve: &mut [[f32; 2]],
    ) -> std::result::Result<(), String> {
        let mechanism =
            mechanism_from_row(n, ground, adjacency, positions).map_err(|e| e.to_string())?;
        let linkage = Linkage::new(&mechanism);
        if !simulate(
            &linkage,
            mechanism.positions(),
            &self.angles,
            &mut self.paths,
        )
        .is_full()
        {
            return Err("the mechanism does not turn fully".into());
        }
        final_curve(&self.paths, n - 1, &mut self.shape, curve)
            .map(|_| ())
            .ok_or_else(|| "the target path has zero size".into())
    }
}

/// The stored curve from the full-turn paths: the target's path without the repeated last
/// point (the last angle is 2 pi, the first point again), resampled and normalised.
fn final_curve(
    paths: &Trajectories,
    target: usize,
    shape: &mut ShapeWorkspace,
    curve: &mut [[f32; 2]],
) -> Option<crate::shape::Shape> {
    let (x, y) = paths.path(target);
    let last = FULL_STEPS - 1;
    shape.process(&x[..last], &y[..last], curve)
}

/// A chunk's mechanisms and the counters of the work that made them.
#[derive(Debug, Clone)]
pub(crate) struct ChunkOutput {
    pub records: Vec<Record>,
    pub stats: [JointStatistics; MAX_JOINTS + 1],
}

/// Builds a validated mechanism from a stored row (crank 0 -> 1, target the last joint).
pub(crate) fn mechanism_from_row(
    n: usize,
    ground: &[u8],
    adjacency: &[u32],
    positions: &[[f32; 2]],
) -> linksmith_mech::Result<Mechanism> {
    let n = n.min(MAX_JOINTS);
    let mut edges = Vec::with_capacity(2 * n);
    for (i, row) in adjacency.iter().enumerate().take(n) {
        for j in (i + 1)..n {
            if row & (1 << j) != 0 {
                edges.push([i, j]);
            }
        }
    }
    Mechanism::new(MechanismJson {
        name: None,
        units: None,
        positions: positions[..n]
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect(),
        ground: ground[..n].iter().map(|&g| g != 0).collect(),
        edges,
        crank: [0, 1],
        target: n.saturating_sub(1),
        crank_angle_range: None,
        extra: Default::default(),
    })
}

/// Per-thread buffers, reused across chunks.
pub(crate) struct Worker {
    coarse_cos: [f64; COARSE],
    coarse_sin: [f64; COARSE],
    fine_cos: Vec<f64>,
    fine_sin: Vec<f64>,
    /// Joint-major paths of the mechanism being built at the coarse and fine angles.
    cx: Vec<f64>,
    cy: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    full_angles: CrankAngles,
    paths: Trajectories,
    shape: ShapeWorkspace,
    curve: Vec<[f32; 2]>,
}

impl Default for Worker {
    fn default() -> Self {
        let angle = |k: usize, of: usize| std::f64::consts::TAU * k as f64 / of as f64;
        let mut coarse_cos = [0.0; COARSE];
        let mut coarse_sin = [0.0; COARSE];
        for k in 0..COARSE {
            (coarse_sin[k], coarse_cos[k]) = angle(k, COARSE).sin_cos();
        }
        let (fine_sin, fine_cos) = (0..FINE).map(|k| angle(k, FINE).sin_cos()).unzip();
        Self {
            coarse_cos,
            coarse_sin,
            fine_cos,
            fine_sin,
            cx: vec![0.0; MAX_JOINTS * COARSE],
            cy: vec![0.0; MAX_JOINTS * COARSE],
            fx: vec![0.0; MAX_JOINTS * FINE],
            fy: vec![0.0; MAX_JOINTS * FINE],
            full_angles: CrankAngles::linspace(0.0, std::f64::consts::TAU, FULL_STEPS),
            paths: Trajectories::default(),
            shape: ShapeWorkspace::default(),
            curve: vec![[0.0; 2]; CURVE_POINTS],
        }
    }
}

/// Settings derived once from the options.
pub(crate) struct Plan {
    options: GenerateOptions,
    /// Cumulative weights over `options.joints`.
    cumulative: Vec<f64>,
}

impl Plan {
    pub fn new(options: &GenerateOptions) -> Self {
        let span = options.joints.end() - options.joints.start() + 1;
        let weights: Vec<f64> = match &options.joint_weights {
            Some(w) => w.clone(),
            None => vec![1.0; span],
        };
        let mut total = 0.0;
        let cumulative = weights
            .iter()
            .map(|w| {
                total += w;
                total
            })
            .collect();
        Self {
            options: options.clone(),
            cumulative,
        }
    }

    fn draw_joints(&self, rng: &mut impl Rng) -> usize {
        let total = *self.cumulative.last().expect("a non-empty range");
        let u = rng.random::<f64>() * total;
        let k = self
            .cumulative
            .iter()
            .position(|&c| u < c)
            .unwrap_or(self.cumulative.len() - 1);
        self.options.joints.start() + k
    }

    /// Generates the first `len` mechanisms of chunk `chunk`.
    pub fn chunk(&self, chunk: u64, len: usize, worker: &mut Worker) -> ChunkOutput {
        let mut rng = ChaCha8Rng::seed_from_u64(self.options.seed);
        rng.set_stream(chunk);
        let mut stats = [JointStatistics::default(); MAX_JOINTS + 1];
        let mut records = Vec::with_capacity(len);
        let o = &self.options;
        while records.len() < len {
            let n = self.draw_joints(&mut rng);
            let topology = random_topology(&mut rng, n, o.ground_probability);
            let s = &mut stats[n];
            s.topologies += 1;
            let mut produced = 0;
            let mut failures = 0;
            while produced < o.positions_per_topology
                && failures < o.failures_per_topology
                && records.len() < len
            {
                s.position_sets += 1;
                match worker.attempt(&topology, o, &mut rng, s) {
                    Some(record) => {
                        records.push(record);
                        produced += 1;
                    }
                    None => failures += 1,
                }
            }
        }
        ChunkOutput { records, stats }
    }
}

impl Worker {
    /// One position set for `topology`: a stored record, or `None` (counted in `stats`).
    fn attempt(
        &mut self,
        topology: &Topology,
        o: &GenerateOptions,
        rng: &mut impl Rng,
        stats: &mut JointStatistics,
    ) -> Option<Record> {
        let n = topology.n;
        let mut positions = [[0.0f32; 2]; MAX_JOINTS];
        positions[0] = CRANK_PIVOT;
        positions[1] = CRANK_TIP;
        let p64 = |p: [f32; 2]| [f64::from(p[0]), f64::from(p[1])];
        let mut pos = [[0.0f64; 2]; MAX_JOINTS];
        pos[0] = p64(CRANK_PIVOT);
        pos[1] = p64(CRANK_TIP);
        self.set_fixed(0, pos[0]);
        self.set_crank(pos[0], pos[1]);
        for k in 2..n {
            if topology.ground[k] {
                stats.joint_samples += 1;
                positions[k] = random_point(rng);
                pos[k] = p64(positions[k]);
                self.set_fixed(k, pos[k]);
                continue;
            }
            let [i, j] = topology.parents[k].map(usize::from);
            let mut placed = false;
            for _ in 0..o.tries_per_joint {
                stats.joint_samples += 1;
                let p = random_point(rng);
                if self.try_place(k, i, j, pos[i], pos[j], p64(p), o.margin) {
                    positions[k] = p;
                    pos[k] = p64(p);
                    placed = true;
                    break;
                }
            }
            if !placed {
                stats.unplaceable += 1;
                return None;
            }
        }
        let target = n - 1;
        // Screen the target path at 200 angles before paying for the full check.
        let fine = target * FINE..(target + 1) * FINE;
        let shape = self
            .shape
            .process(&self.fx[fine.clone()], &self.fy[fine], &mut self.curve);
        if !self.useful(shape, o, stats) {
            return None;
        }

        let ground: [u8; MAX_JOINTS] =
            std::array::from_fn(|k| u8::from(k >= n || topology.ground[k]));
        let adjacency = topology.adjacency();
        let Ok(mechanism) = mechanism_from_row(n, &ground, &adjacency, &positions) else {
            stats.invalid += 1;
            return None;
        };
        let linkage = Linkage::new(&mechanism);
        if !simulate(
            &linkage,
            mechanism.positions(),
            &self.full_angles,
            &mut self.paths,
        )
        .is_full()
        {
            stats.locked += 1;
            return None;
        }
        // A dyad can pass a dead centre between two of the check angles: certify the whole
        // turn (cheap for the few mechanisms that reach this point).
        if !linksmith_kin::turns_fully(
            &linkage,
            mechanism.positions(),
            [0.0, std::f64::consts::TAU],
            &self.paths,
        ) {
            stats.locked += 1;
            return None;
        }
        let shape = final_curve(&self.paths, target, &mut self.shape, &mut self.curve);
        if !self.useful(shape, o, stats) {
            return None;
        }
        let frame = shape.expect("checked by useful").frame;
        let hash = if o.deduplicate {
            self.shape
                .duplicate_hash(&self.curve, o.duplicate_resolution)
        } else {
            0
        };
        Some(Record {
            n: n as u8,
            ground,
            adjacency,
            positions,
            curve: RecordCurve::Full(self.curve.clone().into_boxed_slice()),
            frame: [frame.centroid[0], frame.centroid[1], frame.scale],
            hash,
        })
    }

    fn useful(
        &self,
        shape: Option<crate::shape::Shape>,
        o: &GenerateOptions,
        stats: &mut JointStatistics,
    ) -> bool {
        match shape {
            Some(s) if s.frame.scale < o.min_size => {
                stats.too_small += 1;
                false
            }
            None => {
                stats.too_small += 1;
                false
            }
            Some(s) if s.circle_deviation < o.circle_tolerance => {
                stats.near_circle += 1;
                false
            }
            Some(_) => true,
        }
    }

    fn set_fixed(&mut self, k: usize, p: [f64; 2]) {
        self.cx[k * COARSE..(k + 1) * COARSE].fill(p[0]);
        self.cy[k * COARSE..(k + 1) * COARSE].fill(p[1]);
        self.fx[k * FINE..(k + 1) * FINE].fill(p[0]);
        self.fy[k * FINE..(k + 1) * FINE].fill(p[1]);
    }

    fn set_crank(&mut self, pivot: [f64; 2], tip: [f64; 2]) {
        let r = (tip[0] - pivot[0]).hypot(tip[1] - pivot[1]);
        for t in 0..COARSE {
            self.cx[COARSE + t] = pivot[0] + r * self.coarse_cos[t];
            self.cy[COARSE + t] = pivot[1] + r * self.coarse_sin[t];
        }
        for t in 0..FINE {
            self.fx[FINE + t] = pivot[0] + r * self.fine_cos[t];
            self.fy[FINE + t] = pivot[1] + r * self.fine_sin[t];
        }
    }

    /// Checks joint `k` at `p` on parents `i < j` at the coarse then the fine angles and, if
    /// it assembles with the margin everywhere, stores its paths.
    #[allow(clippy::too_many_arguments)]
    fn try_place(
        &mut self,
        k: usize,
        i: usize,
        j: usize,
        pi: [f64; 2],
        pj: [f64; 2],
        p: [f64; 2],
        margin: f64,
    ) -> bool {
        let a2 = (p[0] - pi[0]).powi(2) + (p[1] - pi[1]).powi(2);
        let b2 = (p[0] - pj[0]).powi(2) + (p[1] - pj[1]).powi(2);
        let (a, b) = (a2.sqrt(), b2.sqrt());
        let slack = margin * (a + b);
        let low = (a - b).abs() + slack;
        let high = a + b - slack;
        if low >= high {
            return false;
        }
        let (low2, high2) = (low * low, high * high);
        let cross = (pj[0] - pi[0]) * (p[1] - pi[1]) - (pj[1] - pi[1]) * (p[0] - pi[0]);
        let dyad = Dyad {
            a2,
            half_q: 0.5 * (a2 - b2),
            side: if cross < 0.0 { -1.0 } else { 1.0 },
            low2,
            high2,
        };
        if !solve_rows(&mut self.cx, &mut self.cy, COARSE, k, i, j, &dyad) {
            return false;
        }
        solve_rows(&mut self.fx, &mut self.fy, FINE, k, i, j, &dyad)
    }
}

/// The constants of one dyad: squared link length to parent `i`, half the difference of the
/// squared lengths, the assembly side, and the allowed range of the parents' squared distance.
struct Dyad {
    a2: f64,
    half_q: f64,
    side: f64,
    low2: f64,
    high2: f64,
}

/// Places joint `k` from `i` and `j` at `steps` angles (rows of length `steps` in joint-major
/// buffers); returns whether the parents' distance stayed inside the allowed range at all.
/// The same construction as the simulator (law of cosines without trigonometry).
fn solve_rows(
    xs: &mut [f64],
    ys: &mut [f64],
    steps: usize,
    k: usize,
    i: usize,
    j: usize,
    dyad: &Dyad,
) -> bool {
    let (below_x, above_x) = xs.split_at_mut(k * steps);
    let (below_y, above_y) = ys.split_at_mut(k * steps);
    let (xi, yi) = (
        &below_x[i * steps..][..steps],
        &below_y[i * steps..][..steps],
    );
    let (xj, yj) = (
        &below_x[j * steps..][..steps],
        &below_y[j * steps..][..steps],
    );
    let (xk, yk) = (&mut above_x[..steps], &mut above_y[..steps]);
    let mut ok = true;
    for t in 0..steps {
        let dx = xj[t] - xi[t];
        let dy = yj[t] - yi[t];
        let d2 = dx * dx + dy * dy;
        ok &= d2 > dyad.low2 && d2 < dyad.high2;
        let inv = 1.0 / d2;
        let a = 0.5 + dyad.half_q * inv;
        let h2 = dyad.a2 * inv - a * a;
        let h = dyad.side * h2.max(0.0).sqrt();
        xk[t] = xi[t] + a * dx - h * dy;
        yk[t] = yi[t] + a * dy + h * dx;
    }
    ok
}

fn random_point(rng: &mut impl Rng) -> [f32; 2] {
    [rng.random::<f32>(), rng.random::<f32>()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_are_deterministic_and_valid() {
        let options = GenerateOptions {
            joints: 4..=12,
            ..GenerateOptions::default()
        };
        let plan = Plan::new(&options);
        let mut worker = Worker::default();
        let a = plan.chunk(5, 40, &mut worker);
        let b = plan.chunk(5, 40, &mut Worker::default());
        assert_eq!(a.records.len(), 40);
        for (ra, rb) in a.records.iter().zip(&b.records) {
            assert_eq!(ra.positions, rb.positions);
            assert_eq!(ra.curve, rb.curve);
        }
        for r in &a.records {
            let m =
                mechanism_from_row(r.n as usize, &r.ground, &r.adjacency, &r.positions).unwrap();
            assert!(m.redundant_joints().is_empty());
        }
    }

    #[test]
    fn recomputed_curves_are_the_generated_ones_bit_for_bit() {
        let plan = Plan::new(&GenerateOptions::default());
        let chunk = plan.chunk(3, 60, &mut Worker::default());
        let mut recomputer = CurveRecomputer::default();
        let mut curve = vec![[0.0f32; 2]; CURVE_POINTS];
        for r in &chunk.records {
            recomputer
                .curve(
                    r.n as usize,
                    &r.ground,
                    &r.adjacency,
                    &r.positions,
                    &mut curve,
                )
                .unwrap();
            let RecordCurve::Full(stored) = &r.curve else {
                panic!("the generator keeps full curves");
            };
            let bits = |c: &[[f32; 2]]| c.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&curve), bits(stored));
            let scan = r.curve.scan();
            assert_eq!(scan.len(), crate::format::SCAN_POINTS);
            assert_eq!(
                scan[1][0].to_f32(),
                f16::from_f32(stored[SCAN_STRIDE][0]).to_f32()
            );
        }
        // A row altered after writing has no curve, and says why.
        let r = &chunk.records[0];
        let mut broken = r.positions;
        broken[r.n as usize - 1] = [f32::NAN, 0.0];
        let error = recomputer
            .curve(r.n as usize, &r.ground, &r.adjacency, &broken, &mut curve)
            .unwrap_err();
        assert!(!error.is_empty());
    }
}
