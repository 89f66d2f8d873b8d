//! Collision analysis over the simulated motion, between parts (bars and plates, see
//! [`crate::plates`]).
//!
//! Two kinds of obstruction decide how a mechanism can be stacked:
//!
//! - **Part contacts**: two parts that must lie on different layers. Parts that share a
//!   joint are in contact by construction (their material overlaps around the pin); parts
//!   that share no joint are in contact when their outlines meet at some analysed crank
//!   angle, touching and collinear overlap included. A bar's outline is its centre-line
//!   segment; a plate's is the convex hull of its joints, because that is the piece that is
//!   cut (so a bar passing over the inside of a triangle collides with it).
//! - **Pin obstructions**: a free joint's pin passes within `clearance` of a part it does
//!   not belong to (for a plate: of its hull, or inside it; with [`LayerOptions::sweep`],
//!   also jumping across an outline edge between two analysed angles). That part must then
//!   lie wholly above or below the pin's span of layers. Ground pins are not obstacles:
//!   each part can be grounded from its own side.

use linksmith_mech::Mechanism;
use serde::Serialize;

use crate::error::Result;
use crate::geometry::{
    Point, distance_point_polygon, distance_point_segment, distance_polygon_polygon,
    distance_segment_segment, point_crosses_moving_segment,
};
use crate::motion::{Motion, median_link_length};
use crate::options::LayerOptions;
use crate::plates::{Part, PartKind, bars, parts};

/// Segments closer than this fraction of the median link length count as intersecting
/// (so touching and collinear overlap survive rounding).
pub const CONTACT_TOLERANCE_FRACTION: f64 = 1e-9;

/// Why two parts must be on different layers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactCause {
    /// They share this joint.
    SharedJoint(usize),
    /// Their outlines meet at this analysed step (the first one).
    Intersect {
        /// Index of the crank angle.
        step: usize,
    },
}

/// Two parts (indices into [`CollisionReport::parts`], the smaller first) that may not
/// share a layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PartContact {
    /// Part indices.
    pub parts: [usize; 2],
    /// Why.
    pub cause: ContactCause,
}

/// A part that a free joint's pin passes over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PinObstruction {
    /// The free joint.
    pub joint: usize,
    /// The part it passes over (an index into [`CollisionReport::parts`]; not one of the
    /// pin's own parts).
    pub part: usize,
    /// The analysed step of the closest approach (or of the first crossing for a sweep).
    pub step: usize,
    /// The closest approach, in the mechanism's units (0 for a sweep crossing).
    pub distance: f64,
}

/// Everything the layer assignment needs to know about the motion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CollisionReport {
    /// Crank angles analysed.
    pub steps: usize,
    /// The crank-angle range analysed, radians.
    pub angle_range: [f64; 2],
    /// The pin clearance used, in the mechanism's units.
    pub clearance: f64,
    /// The median link length (the scale of the default clearance).
    pub median_link_length: f64,
    /// The parts: plates (rigid groups of links) and bars, see [`crate::plates`].
    pub parts: Vec<Part>,
    /// Part pairs that may not share a layer, sorted.
    pub contacts: Vec<PartContact>,
    /// Pins and the parts they pass over, sorted by joint then part.
    pub obstructions: Vec<PinObstruction>,
}

impl CollisionReport {
    /// True when parts `a` and `b` may not share a layer.
    pub fn in_contact(&self, a: usize, b: usize) -> bool {
        let key = [a.min(b), a.max(b)];
        self.contacts.iter().any(|c| c.parts == key)
    }

    /// The part holding link `link` (an edge index).
    pub fn part_of(&self, link: usize) -> Option<usize> {
        self.parts.iter().position(|p| p.links.contains(&link))
    }
}

/// Runs the collision analysis of `mechanism` over its crank-angle range at
/// `options.steps` angles.
pub fn collisions(mechanism: &Mechanism, options: &LayerOptions) -> Result<CollisionReport> {
    options.validate()?;
    let motion = Motion::replay(mechanism, options.steps)?;
    Ok(collisions_in_motion(mechanism, &motion, options))
}

/// [`collisions`] on an already replayed motion. The parts are the mechanism's plates and
/// bars ([`crate::plates::parts`]), or every link a bar when `options.plates` is off.
pub fn collisions_in_motion(
    mechanism: &Mechanism,
    motion: &Motion,
    options: &LayerOptions,
) -> CollisionReport {
    let parts = if options.plates {
        parts(mechanism)
    } else {
        bars(mechanism)
    };
    collisions_of_parts(mechanism, motion, parts, options)
}

/// The outline of `part` at one analysed step.
fn outline_at(part: &Part, frame: &[Point]) -> Vec<Point> {
    part.outline.iter().map(|&j| frame[j]).collect()
}

/// [`collisions_in_motion`] with the given parts.
pub(crate) fn collisions_of_parts(
    mechanism: &Mechanism,
    motion: &Motion,
    parts: Vec<Part>,
    options: &LayerOptions,
) -> CollisionReport {
    let ground = mechanism.ground();
    let median = median_link_length(mechanism);
    let clearance = options.clearance_for(median);
    let contact_tolerance = CONTACT_TOLERANCE_FRACTION * median;

    let mut contacts = Vec::new();
    for a in 0..parts.len() {
        for b in a + 1..parts.len() {
            if let Some(joint) = parts[a].shares_joint_with(&parts[b]) {
                contacts.push(PartContact {
                    parts: [a, b],
                    cause: ContactCause::SharedJoint(joint),
                });
                continue;
            }
            let hit = match (&parts[a].outline[..], &parts[b].outline[..]) {
                // Two bars: their centre lines (the model the paper uses).
                (&[i, j], &[k, l]) => motion.frames.iter().position(|x| {
                    distance_segment_segment(x[i], x[j], x[k], x[l]) <= contact_tolerance
                }),
                _ => motion.frames.iter().position(|x| {
                    distance_polygon_polygon(&outline_at(&parts[a], x), &outline_at(&parts[b], x))
                        <= contact_tolerance
                }),
            };
            if let Some(step) = hit {
                contacts.push(PartContact {
                    parts: [a, b],
                    cause: ContactCause::Intersect { step },
                });
            }
        }
    }

    let mut obstructions = Vec::new();
    for joint in 0..mechanism.joint_count() {
        if ground[joint] {
            continue;
        }
        for (index, part) in parts.iter().enumerate() {
            if part.contains_joint(joint) {
                continue;
            }
            let distance_at = |x: &[Point]| match (part.kind, &part.outline[..]) {
                (PartKind::Bar, &[a, b]) => distance_point_segment(x[joint], x[a], x[b]),
                _ => distance_point_polygon(x[joint], &outline_at(part, x)),
            };
            let (step, closest) = motion
                .frames
                .iter()
                .enumerate()
                .map(|(t, x)| (t, distance_at(x)))
                .min_by(|p, q| p.1.total_cmp(&q.1))
                .expect("at least one step");
            if closest < clearance {
                obstructions.push(PinObstruction {
                    joint,
                    part: index,
                    step,
                    distance: closest,
                });
                continue;
            }
            if options.sweep {
                // Across any outline edge (a bar's one segment, a plate's hull sides).
                let n = part.outline.len();
                let sides: Vec<[usize; 2]> = if n == 2 {
                    vec![[part.outline[0], part.outline[1]]]
                } else {
                    (0..n)
                        .map(|k| [part.outline[k], part.outline[(k + 1) % n]])
                        .collect()
                };
                let crossing = motion.frames.windows(2).position(|w| {
                    sides.iter().any(|&[a, b]| {
                        point_crosses_moving_segment(
                            w[0][joint],
                            w[1][joint],
                            w[0][a],
                            w[0][b],
                            w[1][a],
                            w[1][b],
                        )
                    })
                });
                if let Some(step) = crossing {
                    obstructions.push(PinObstruction {
                        joint,
                        part: index,
                        step,
                        distance: 0.0,
                    });
                }
            }
        }
    }
    CollisionReport {
        steps: motion.steps(),
        angle_range: mechanism.crank_angle_range(),
        clearance,
        median_link_length: median,
        parts,
        contacts,
        obstructions,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A triangle plate on the crank (joints 0, 1, 2) with the bar 3-5 lying inside it.
    const BAR_INSIDE_A_PLATE: &str = r#"{
        "positions": [[0, 0], [10, 0], [0, 10], [2, 2], [-3, 8], [3, 4], [-5, 12]],
        "ground": [true, false, false, true, false, false, true],
        "edges": [[0, 1], [1, 2], [0, 2], [2, 4], [4, 6], [4, 5], [3, 5]],
        "crank": [0, 1], "target": 5, "crank_angle_range": [0, 0.05]}"#;

    #[test]
    fn a_bar_inside_a_plate_collides_with_it() {
        let mechanism = Mechanism::from_json_str(BAR_INSIDE_A_PLATE, "test").unwrap();
        let report = collisions(&mechanism, &LayerOptions::default()).unwrap();
        let plate = report.part_of(0).unwrap();
        assert_eq!(report.parts[plate].kind, PartKind::Plate);
        assert_eq!(report.parts[plate].links, [0, 1, 2]);
        let bar = report.part_of(6).unwrap();
        let contact = report
            .contacts
            .iter()
            .find(|c| c.parts == [plate.min(bar), plate.max(bar)])
            .expect("the hull covers the bar");
        assert_eq!(contact.cause, ContactCause::Intersect { step: 0 });
        // The pin of joint 5 lies inside the plate.
        assert!(
            report
                .obstructions
                .iter()
                .any(|o| o.joint == 5 && o.part == plate && o.distance == 0.0)
        );
        // As bars, link 3-5 meets none of the triangle's links.
        let options = LayerOptions {
            plates: false,
            ..LayerOptions::default()
        };
        let bars = collisions(&mechanism, &options).unwrap();
        assert_eq!(bars.parts.len(), 7);
        for e in 0..3 {
            assert!(!bars.in_contact(e, 6), "link {e}");
        }
    }
}
