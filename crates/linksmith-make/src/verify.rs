//! An independent replay check of a layering, written apart from the collision analysis,
//! the plate detection and the MILP (its own geometric predicates, its own convex hulls,
//! no shared model code): it re-simulates the motion and tests every pair of parts and
//! every pin against the assignment.
//!
//! Rules, matching `lsref.py check_layering` for bars and adding physical ones:
//! - every link has a layer and is in exactly one part (bar or plate); a plate's links
//!   share one layer, and its joints keep their mutual distances over the whole motion
//!   (it really is one rigid body, whatever the layering claims);
//! - a free joint's pin span covers the layers of its parts;
//! - parts that share a joint are on different layers (their material overlaps at the pin);
//! - parts on the same layer that share no joint never meet: bars as centre-line segments,
//!   plates as the convex hull of their joints at each crank angle;
//! - no other part whose layer is inside a free pin's span passes within `tolerance` of
//!   that joint (lsref: `1e-6` times the median link length); for a plate, its hull.

use linksmith_mech::Mechanism;

use crate::layering::Layering;
use crate::motion::{Motion, median_link_length};

/// lsref's tolerance: a pin closer than this fraction of the median link length to a link
/// inside its span is a violation.
pub const VERIFY_TOLERANCE_FRACTION: f64 = 1e-6;

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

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

/// Convex hull of `points`, counter-clockwise, by gift wrapping (collinear points left out;
/// two points when all lie on one line).
fn hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = points.len();
    let Some(start) = (0..n).min_by(|&a, &b| {
        points[a][0]
            .total_cmp(&points[b][0])
            .then(points[a][1].total_cmp(&points[b][1]))
    }) else {
        return Vec::new();
    };
    let dist2 = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let mut out = Vec::new();
    let mut p = start;
    while out.len() <= n {
        out.push(points[p]);
        let mut q = p;
        for r in 0..n {
            if points[r] == points[p] {
                continue;
            }
            // Keep the candidate that leaves every other point on its left.
            let o = if points[q] == points[p] {
                -1.0
            } else {
                orient(points[p], points[q], points[r])
            };
            if o < 0.0 || (o == 0.0 && dist2(points[p], points[r]) > dist2(points[p], points[q])) {
                q = r;
            }
        }
        if points[q] == points[p] || points[q] == points[start] {
            break;
        }
        p = q;
    }
    out
}

/// Unit axes to project on for the separating-axis test: each side's normal, and for a
/// segment also its direction (a segment is a rectangle of zero width).
fn axes(polygon: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = polygon.len();
    let sides = match n {
        0 | 1 => 0,
        2 => 1,
        _ => n,
    };
    let mut out = Vec::new();
    for k in 0..sides {
        let (a, b) = (polygon[k], polygon[(k + 1) % n]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let length = dx.hypot(dy);
        if length > 0.0 {
            out.push([-dy / length, dx / length]);
            if n == 2 {
                out.push([dx / length, dy / length]);
            }
        }
    }
    out
}

/// Do the convex polygons `a` and `b` overlap or come within `eps` (no separating axis)?
fn overlap(a: &[[f64; 2]], b: &[[f64; 2]], eps: f64) -> bool {
    let range = |polygon: &[[f64; 2]], axis: [f64; 2]| {
        polygon
            .iter()
            .map(|p| p[0] * axis[0] + p[1] * axis[1])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    axes(a).into_iter().chain(axes(b)).all(|axis| {
        let (a_lo, a_hi) = range(a, axis);
        let (b_lo, b_hi) = range(b, axis);
        a_hi >= b_lo - eps && b_hi >= a_lo - eps
    })
}

/// Distance from `p` to the convex polygon `polygon` (counter-clockwise): zero inside.
fn near_polygon(p: [f64; 2], polygon: &[[f64; 2]]) -> f64 {
    let n = polygon.len();
    if n >= 3 && (0..n).all(|k| orient(polygon[k], polygon[(k + 1) % n], p) >= 0.0) {
        return 0.0;
    }
    (0..n)
        .map(|k| near_segment(p, polygon[k], polygon[(k + 1) % n]))
        .fold(f64::INFINITY, f64::min)
}

/// A part as the checker sees it: its links, joints, and whether it is a plate.
struct Body {
    name: String,
    links: Vec<usize>,
    joints: Vec<usize>,
    plate: bool,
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
    let median = median_link_length(mechanism);
    let contact_eps = 1e-9 * median;
    let mut bad = Vec::new();
    if let Some(&top) = layer.iter().max()
        && top >= layering.layers
    {
        bad.push(format!(
            "layer {top} used but the layering claims {} layers",
            layering.layers
        ));
    }

    // The bodies: the listed parts (every link a bar when none are listed).
    let bodies: Vec<Body> = if layering.parts.is_empty() {
        (0..edges.len())
            .map(|e| Body {
                name: format!("link {}", name(e)),
                links: vec![e],
                joints: edges[e].to_vec(),
                plate: false,
            })
            .collect()
    } else {
        layering
            .parts
            .iter()
            .map(|part| {
                let mut joints: Vec<usize> = part
                    .links
                    .iter()
                    .filter(|&&e| e < edges.len())
                    .flat_map(|&e| edges[e])
                    .collect();
                joints.sort_unstable();
                joints.dedup();
                let plate = part.links.len() > 1;
                let label: Vec<String> = joints.iter().map(usize::to_string).collect();
                Body {
                    name: if plate {
                        format!("plate (joints {})", label.join(", "))
                    } else {
                        format!(
                            "link {}",
                            part.links.first().map_or(String::new(), |&e| name(e))
                        )
                    },
                    links: part.links.clone(),
                    joints,
                    plate,
                }
            })
            .collect()
    };
    let mut owner = vec![Vec::new(); edges.len()];
    for (b, body) in bodies.iter().enumerate() {
        if body.links.is_empty() {
            bad.push(format!("part {b} has no links"));
        }
        for &e in &body.links {
            match owner.get_mut(e) {
                Some(list) => list.push(b),
                None => bad.push(format!(
                    "{} lists link {e}, which does not exist",
                    body.name
                )),
            }
        }
    }
    for (e, list) in owner.iter().enumerate() {
        if list.len() != 1 {
            bad.push(format!(
                "link {} is in {} parts, not one",
                name(e),
                list.len()
            ));
        }
    }
    if !bad.is_empty() {
        return bad;
    }
    let body_layer: Vec<usize> = bodies.iter().map(|b| layer[b.links[0]]).collect();
    let rigid_eps = VERIFY_TOLERANCE_FRACTION * median;
    for (b, body) in bodies.iter().enumerate() {
        if let Some(&e) = body.links.iter().find(|&&e| layer[e] != body_layer[b]) {
            bad.push(format!(
                "{} has links on layers {} and {} (link {})",
                body.name,
                body_layer[b],
                layer[e],
                name(e)
            ));
        }
        if !body.plate {
            continue;
        }
        // A plate is one rigid piece: its joints must keep every mutual distance.
        'pairs: for (m, &i) in body.joints.iter().enumerate() {
            for &k in &body.joints[m + 1..] {
                let rest = distance(motion.frames[0][i], motion.frames[0][k]);
                if let Some(t) = motion
                    .frames
                    .iter()
                    .position(|x| (distance(x[i], x[k]) - rest).abs() > rigid_eps)
                {
                    bad.push(format!(
                        "{} is not rigid: joints {i} and {k} are {rest:.6} apart at the start and {:.6} at crank angle {:.6}",
                        body.name,
                        distance(motion.frames[t][i], motion.frames[t][k]),
                        motion.angles[t]
                    ));
                    break 'pairs;
                }
            }
        }
    }
    // Outlines per body per analysed angle: a bar's segment, a plate's hull.
    let outlines: Vec<Vec<Vec<[f64; 2]>>> = bodies
        .iter()
        .map(|body| {
            motion
                .frames
                .iter()
                .map(|x| {
                    let points: Vec<[f64; 2]> = body.joints.iter().map(|&j| x[j]).collect();
                    if body.plate { hull(&points) } else { points }
                })
                .collect()
        })
        .collect();

    for a in 0..bodies.len() {
        for b in a + 1..bodies.len() {
            if body_layer[a] != body_layer[b] {
                continue;
            }
            let (p, q) = (&bodies[a], &bodies[b]);
            if let Some(&joint) = p.joints.iter().find(|j| q.joints.contains(j)) {
                bad.push(if p.plate || q.plate {
                    format!(
                        "{} and {} share a joint ({joint}) on layer {}",
                        p.name, q.name, body_layer[a]
                    )
                } else {
                    format!(
                        "links {} and {} share a joint on layer {}",
                        name(p.links[0]),
                        name(q.links[0]),
                        body_layer[a]
                    )
                });
                continue;
            }
            let hit = if p.plate || q.plate {
                (0..motion.steps())
                    .position(|t| overlap(&outlines[a][t], &outlines[b][t], contact_eps))
            } else {
                let ([i, j], [k, l]) = (edges[p.links[0]], edges[q.links[0]]);
                motion
                    .frames
                    .iter()
                    .position(|x| meet(x[i], x[j], x[k], x[l], contact_eps))
            };
            if let Some(t) = hit {
                bad.push(if p.plate || q.plate {
                    format!(
                        "{} and {} meet on layer {} at crank angle {:.6}",
                        p.name, q.name, body_layer[a], motion.angles[t]
                    )
                } else {
                    format!(
                        "links {} and {} meet on layer {} at crank angle {:.6}",
                        name(p.links[0]),
                        name(q.links[0]),
                        body_layer[a],
                        motion.angles[t]
                    )
                });
            }
        }
    }
    for joint in 0..mechanism.joint_count() {
        if mechanism.ground()[joint] {
            continue;
        }
        let own: Vec<usize> = (0..bodies.len())
            .filter(|&b| bodies[b].joints.contains(&joint))
            .collect();
        let lo = own.iter().map(|&b| body_layer[b]).min().unwrap_or(0);
        let hi = own.iter().map(|&b| body_layer[b]).max().unwrap_or(0);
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
        for b in 0..bodies.len() {
            if own.contains(&b) || body_layer[b] < u || body_layer[b] > v {
                continue;
            }
            let hit = if bodies[b].plate {
                (0..motion.steps()).position(|t| {
                    near_polygon(motion.frames[t][joint], &outlines[b][t]) < tolerance
                })
            } else {
                let [a, c] = edges[bodies[b].links[0]];
                motion
                    .frames
                    .iter()
                    .position(|x| near_segment(x[joint], x[a], x[c]) < tolerance)
            };
            if let Some(t) = hit {
                bad.push(format!(
                    "{} on layer {} passes over pin {joint} (span [{u}, {v}]) at crank angle {:.6}",
                    bodies[b].name, body_layer[b], motion.angles[t]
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
