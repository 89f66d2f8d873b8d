//! An independent replay check of a layering, written apart from the collision analysis
//! and the MILP (its own geometric predicates, no shared model code): it re-simulates the
//! motion and tests every pair of links and every pin against the assignment.
//!
//! Rules, matching `lsref.py check_layering` and adding two physical ones:
//! - every link has a layer; a free joint's pin span covers the layers of its links;
//! - links that share a joint are on different layers (their ends overlap at the pin);
//! - links on the same layer that share no joint never cross or overlap;
//! - no other link whose layer is inside a free pin's span passes within `tolerance` of
//!   that joint (lsref: `1e-6` times the median link length).

use linksmith_mech::Mechanism;

use crate::layering::Layering;
use crate::motion::{Motion, median_link_length};

/// lsref's tolerance: a pin closer than this fraction of the median link length to a link
/// inside its span is a violation.
pub const VERIFY_TOLERANCE_FRACTION: f64 = 1e-6;

fn orient(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn near_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// Do closed segments `pq` and `rs` meet (proper crossing, or one end within `eps` of the
/// other segment, which covers touching and collinear overlap)?
fn meet(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2], eps: f64) -> bool {
    let (d1, d2) = (orient(r, s, p), orient(r, s, q));
    let (d3, d4) = (orient(p, q, r), orient(p, q, s));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return true;
    }
    near_segment(p, r, s) <= eps
        || near_segment(q, r, s) <= eps
        || near_segment(r, p, q) <= eps
        || near_segment(s, p, q) <= eps
}

/// Violations of `layering` on `mechanism`, replayed at `steps` crank angles over its
/// crank-angle range with lsref's tolerance; empty when the layering is valid.
pub fn verify(mechanism: &Mechanism, layering: &Layering, steps: usize) -> Vec<String> {
    let tolerance = VERIFY_TOLERANCE_FRACTION * median_link_length(mechanism);
    verify_with_tolerance(mechanism, layering, steps, tolerance)
}

/// [`verify`] with an explicit pin tolerance in the mechanism's units (for example the
/// clearance the layering was designed with).
pub fn verify_with_tolerance(
    mechanism: &Mechanism,
    layering: &Layering,
    steps: usize,
    tolerance: f64,
) -> Vec<String> {
    let edges = mechanism.edges();
    let name = |e: usize| format!("({}, {})", edges[e][0], edges[e][1]);
    if layering.link_layers.len() != edges.len() {
        return vec![format!(
            "{} layers for {} links",
            layering.link_layers.len(),
            edges.len()
        )];
    }
    let motion = match Motion::replay(mechanism, steps.max(2)) {
        Ok(motion) => motion,
        Err(error) => return vec![error.to_string()],
    };
    let layer = &layering.link_layers;
    let contact_eps = 1e-9 * median_link_length(mechanism);
    let mut bad = Vec::new();
    if let Some(&top) = layer.iter().max()
        && top >= layering.layers
    {
        bad.push(format!(
            "layer {top} used but the layering claims {} layers",
            layering.layers
        ));
    }
    for a in 0..edges.len() {
        for b in a + 1..edges.len() {
            if layer[a] != layer[b] {
                continue;
            }
            let [i, j] = edges[a];
            let [k, l] = edges[b];
            if i == k || i == l || j == k || j == l {
                bad.push(format!(
                    "links {} and {} share a joint on layer {}",
                    name(a),
                    name(b),
                    layer[a]
                ));
                continue;
            }
            if let Some(t) = motion
                .frames
                .iter()
                .position(|x| meet(x[i], x[j], x[k], x[l], contact_eps))
            {
                bad.push(format!(
                    "links {} and {} meet on layer {} at crank angle {:.6}",
                    name(a),
                    name(b),
                    layer[a],
                    motion.angles[t]
                ));
            }
        }
    }
    for joint in 0..mechanism.joint_count() {
        if mechanism.ground()[joint] {
            continue;
        }
        let own: Vec<usize> = (0..edges.len())
            .filter(|&e| edges[e].contains(&joint))
            .collect();
        let lo = own.iter().map(|&e| layer[e]).min().unwrap_or(0);
        let hi = own.iter().map(|&e| layer[e]).max().unwrap_or(0);
        let [u, v] = layering
            .pins
            .iter()
            .find(|p| p.joint == joint)
            .map_or([lo, hi], |p| p.span);
        if lo < u || hi > v {
            bad.push(format!(
                "pin {joint} span [{u}, {v}] does not cover its links' layers [{lo}, {hi}]"
            ));
        }
        for e in 0..edges.len() {
            if own.contains(&e) || layer[e] < u || layer[e] > v {
                continue;
            }
            let [a, b] = edges[e];
            if let Some(t) = motion
                .frames
                .iter()
                .position(|x| near_segment(x[joint], x[a], x[b]) < tolerance)
            {
                bad.push(format!(
                    "link {} on layer {} passes over pin {joint} (span [{u}, {v}]) at crank angle {:.6}",
                    name(e),
                    layer[e],
                    motion.angles[t]
                ));
            }
        }
    }
    for pin in &layering.pins {
        if pin.joint >= mechanism.joint_count() || mechanism.ground()[pin.joint] {
            bad.push(format!(
                "pin entry for joint {} which is not a free joint",
                pin.joint
            ));
        }
    }
    bad
}
