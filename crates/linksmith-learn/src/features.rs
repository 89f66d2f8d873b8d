//! Model inputs built from atlas rows and query curves, in plain `f32` arrays.
//!
//! Curves enter the encoders as rotation-invariant per-point features: each point's position
//! in the local tangent frame (`p·t`, `p·n`) plus its radius and turning angle. Two curves
//! that differ by a rotation give identical features, so the small CPU model does not spend
//! capacity learning rotation invariance from augmentation (the paper rotates at random);
//! mirroring and reversal change the features, and queries try those variants explicitly.
//!
//! Mechanisms enter as dense padded graphs (20 nodes) in a canonical frame: crank pivot at
//! the origin, crank along `+x`, lengths in units of the traced curve's RMS radius.

use rand::Rng;

/// Points per curve fed to the encoders (the atlas's curve resolution).
pub const CURVE_POINTS: usize = 200;
/// Feature channels per curve point.
pub const CURVE_CHANNELS: usize = 4;
/// Node slots of a mechanism graph.
pub const MAX_NODES: usize = 20;
/// Features per node: ground, actuated, target, x, y.
pub const NODE_FEATURES: usize = 5;

/// Resamples to `n` arc-length-equidistant points (`linksmith_curve`'s convention).
pub use linksmith_curve::resample;

/// Centres at the centroid and scales to unit RMS radius; `None` for a zero-size curve.
pub fn normalized(points: &[[f64; 2]]) -> Option<Vec<[f64; 2]>> {
    linksmith_curve::preprocess::center_and_scale(points)
        .ok()
        .map(|n| n.points)
}

/// Rotation-invariant features of a normalised equidistant curve, channel-major
/// `[CURVE_CHANNELS][n]`: `p·t`, `p·n`, `|p|`, and the turning angle scaled by `n / 2π`
/// (about 1 on a circle whatever the resolution).
pub fn curve_features(points: &[[f64; 2]], closed: bool, out: &mut [f32]) {
    let n = points.len();
    debug_assert_eq!(out.len(), CURVE_CHANNELS * n);
    let at = |i: isize| -> [f64; 2] {
        if closed {
            points[i.rem_euclid(n as isize) as usize]
        } else {
            points[i.clamp(0, n as isize - 1) as usize]
        }
    };
    let turning_scale = n as f64 / std::f64::consts::TAU;
    for i in 0..n {
        let ii = i as isize;
        let prev = at(ii - 1);
        let here = points[i];
        let next = at(ii + 1);
        let mut t = [next[0] - prev[0], next[1] - prev[1]];
        let tl = (t[0] * t[0] + t[1] * t[1]).sqrt();
        if tl > 0.0 {
            t = [t[0] / tl, t[1] / tl];
        } else {
            t = [1.0, 0.0];
        }
        let normal = [-t[1], t[0]];
        let d0 = [here[0] - prev[0], here[1] - prev[1]];
        let d1 = [next[0] - here[0], next[1] - here[1]];
        let cross = d0[0] * d1[1] - d0[1] * d1[0];
        let dot = d0[0] * d1[0] + d0[1] * d1[1];
        let turning = if cross == 0.0 && dot == 0.0 {
            0.0
        } else {
            cross.atan2(dot)
        };
        out[i] = (here[0] * t[0] + here[1] * t[1]) as f32;
        out[n + i] = (here[0] * normal[0] + here[1] * normal[1]) as f32;
        out[2 * n + i] = (here[0].hypot(here[1])) as f32;
        out[3 * n + i] = (turning * turning_scale) as f32;
    }
}

/// A curve transformed for a query variant: reversed traversal and/or mirrored (`x -> -x`).
pub fn variant(points: &[[f64; 2]], reversed: bool, mirrored: bool) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = points
        .iter()
        .map(|p| if mirrored { [-p[0], p[1]] } else { *p })
        .collect();
    if reversed {
        out.reverse();
    }
    out
}

/// A random contiguous arc of a closed equidistant curve covering `fraction` of its
/// length from point `start`, resampled to [`CURVE_POINTS`] equidistant points and
/// normalised.
pub fn partial_arc(curve: &[[f64; 2]], start: usize, fraction: f64) -> Vec<[f64; 2]> {
    let n = curve.len();
    let span = ((fraction * n as f64).round() as usize).clamp(2, n);
    let mut arc: Vec<[f64; 2]> = (0..=span.min(n - 1))
        .map(|k| curve[(start + k) % n])
        .collect();
    if span == n {
        arc.push(curve[start % n]);
    }
    normalized(&resample(&arc, CURVE_POINTS, false))
        .or_else(|| normalized(&resample(curve, CURVE_POINTS, true)))
        .unwrap_or_else(|| curve.to_vec())
}

/// One atlas mechanism as a dense graph in the canonical frame.
#[derive(Debug, Clone)]
pub struct Graph {
    /// `[MAX_NODES][NODE_FEATURES]`, zero for padding.
    pub nodes: Vec<f32>,
    /// `[MAX_NODES][MAX_NODES]` 0/1 adjacency without self loops.
    pub adjacency: Vec<f32>,
    /// `[MAX_NODES]`: 1 for real joints.
    pub mask: Vec<f32>,
}

/// Builds the graph of a mechanism with `joints` joints, crank `[0, 1]`, target the last
/// joint (the atlas's convention), from its adjacency bit rows. The frame: crank pivot at
/// the origin, crank tip on `+x`, lengths in units of `length_unit`: the RMS radius of the
/// traced curve, the unit the normalised curve is in. (Measured: dividing by the joints' own
/// RMS spread instead made the mechanism-curve loss fall more slowly.)
pub fn mechanism_graph(
    joints: usize,
    positions: &[[f32; 2]],
    ground: &[u8],
    adjacency_bits: &[u32],
    length_unit: f64,
) -> Graph {
    let mut g = Graph {
        nodes: vec![0.0; MAX_NODES * NODE_FEATURES],
        adjacency: vec![0.0; MAX_NODES * MAX_NODES],
        mask: vec![0.0; MAX_NODES],
    };
    let joints = joints.min(MAX_NODES);
    let at = |i: usize| [f64::from(positions[i][0]), f64::from(positions[i][1])];
    let pivot = at(0);
    let tip = at(1);
    let angle = (tip[1] - pivot[1]).atan2(tip[0] - pivot[0]);
    let (s, c) = (-angle).sin_cos();
    let unit = if length_unit > 0.0 { length_unit } else { 1.0 };
    for i in 0..joints {
        let dx = at(i)[0] - pivot[0];
        let dy = at(i)[1] - pivot[1];
        let x = (c * dx - s * dy) / unit;
        let y = (s * dx + c * dy) / unit;
        let row = &mut g.nodes[i * NODE_FEATURES..(i + 1) * NODE_FEATURES];
        row[0] = f32::from(ground[i] != 0);
        row[1] = f32::from(i == 1);
        row[2] = f32::from(i + 1 == joints);
        row[3] = x as f32;
        row[4] = y as f32;
        g.mask[i] = 1.0;
        for j in 0..joints {
            if j != i && adjacency_bits[i] & (1 << j) != 0 {
                g.adjacency[i * MAX_NODES + j] = 1.0;
            }
        }
    }
    g
}

/// Training augmentation of a closed atlas curve: a random cyclic start and a random
/// traversal direction (a crank can turn either way), as `f64` points.
pub fn augment_closed(curve: &[[f32; 2]], rng: &mut impl Rng) -> Vec<[f64; 2]> {
    let n = curve.len();
    let shift = rng.random_range(0..n);
    let reversed = rng.random_bool(0.5);
    (0..n)
        .map(|k| {
            let i = if reversed {
                (shift + n - k) % n
            } else {
                (shift + k) % n
            };
            [f64::from(curve[i][0]), f64::from(curve[i][1])]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ellipse(n: usize, phase: f64) -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| {
                let t = phase + std::f64::consts::TAU * i as f64 / n as f64;
                [2.0 * t.cos() + 0.3 * (2.0 * t).sin(), t.sin()]
            })
            .collect()
    }

    #[test]
    fn features_are_rotation_invariant() {
        let a = normalized(&resample(&ellipse(500, 0.0), CURVE_POINTS, true)).unwrap();
        let (s, c) = 0.7f64.sin_cos();
        let b: Vec<[f64; 2]> = a
            .iter()
            .map(|p| [c * p[0] - s * p[1], s * p[0] + c * p[1]])
            .collect();
        let mut fa = vec![0.0; CURVE_CHANNELS * CURVE_POINTS];
        let mut fb = fa.clone();
        curve_features(&a, true, &mut fa);
        curve_features(&b, true, &mut fb);
        for (x, y) in fa.iter().zip(&fb) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
        // Mirroring changes them (the sign of p·n and of the turning angle).
        let m = variant(&a, false, true);
        let mut fm = fa.clone();
        curve_features(&m, true, &mut fm);
        assert!(fm.iter().zip(&fa).any(|(x, y)| (x - y).abs() > 1e-2));
    }

    #[test]
    fn turning_angle_of_a_circle_is_one() {
        let circle: Vec<[f64; 2]> = (0..CURVE_POINTS)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / CURVE_POINTS as f64;
                [t.cos(), t.sin()]
            })
            .collect();
        let mut f = vec![0.0; CURVE_CHANNELS * CURVE_POINTS];
        curve_features(&circle, true, &mut f);
        for i in 0..CURVE_POINTS {
            assert!((f[3 * CURVE_POINTS + i] - 1.0).abs() < 1e-3);
            assert!((f[2 * CURVE_POINTS + i] - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn partial_arc_of_full_fraction_is_the_closed_curve_opened() {
        let c = normalized(&resample(&ellipse(400, 0.0), CURVE_POINTS, true)).unwrap();
        let half = partial_arc(&c, 17, 0.5);
        assert_eq!(half.len(), CURVE_POINTS);
        let full = partial_arc(&c, 0, 1.0);
        let d = ((full[0][0] - full[CURVE_POINTS - 1][0]).powi(2)
            + (full[0][1] - full[CURVE_POINTS - 1][1]).powi(2))
        .sqrt();
        assert!(d < 1e-9, "a full arc ends where it starts: {d}");
    }

    #[test]
    fn graph_frame_puts_the_crank_on_the_x_axis() {
        let positions = [[1.0f32, 1.0], [1.0, 2.0], [3.0, 1.0], [2.5, 3.0]];
        let ground = [1u8, 0, 1, 0];
        let adjacency = [0b0010u32, 0b1001, 0b1000, 0b0110];
        let g = mechanism_graph(4, &positions, &ground, &adjacency, 2.0);
        assert!((g.nodes[NODE_FEATURES + 3] - 0.5).abs() < 1e-6);
        // Joint 2 at (3, 1) is (2, 0) from the pivot; turned by -90 degrees: (0, -2), / 2.
        assert!(g.nodes[2 * NODE_FEATURES + 3].abs() < 1e-6);
        assert!((g.nodes[2 * NODE_FEATURES + 4] + 1.0).abs() < 1e-6);
        assert!(g.nodes[NODE_FEATURES + 4].abs() < 1e-6);
        assert_eq!(g.nodes[NODE_FEATURES + 1], 1.0);
        assert_eq!(g.nodes[3 * NODE_FEATURES + 2], 1.0);
        assert_eq!(g.mask[..5], [1.0, 1.0, 1.0, 1.0, 0.0]);
        assert_eq!(g.adjacency[MAX_NODES], 1.0);
        assert_eq!(g.adjacency[1], 1.0);
    }
}
