//! Collision analysis over the simulated motion.
//!
//! Two kinds of obstruction decide how a mechanism can be stacked:
//!
//! - **Link contacts**: two links that must lie on different layers. Links that share a
//!   joint are in contact by construction (their ends overlap around the pin); links that
//!   share no joint are in contact when their centre-line segments intersect at some
//!   analysed crank angle, touching and collinear overlap included.
//! - **Pin obstructions**: a free joint's pin passes within `clearance` of a link it does
//!   not belong to (or, with [`LayerOptions::sweep`], jumps across it between two analysed
//!   angles). That link must then lie wholly above or below the pin's span of layers.
//!   Ground pins are not obstacles: each link can be grounded from its own side.

use linksmith_mech::Mechanism;
use serde::Serialize;

use crate::error::Result;
use crate::geometry::{
    distance_point_segment, distance_segment_segment, point_crosses_moving_segment,
};
use crate::layering::LayerOptions;
use crate::motion::{Motion, median_link_length};

/// Segments closer than this fraction of the median link length count as intersecting
/// (so touching and collinear overlap survive rounding).
pub const CONTACT_TOLERANCE_FRACTION: f64 = 1e-9;

/// Why two links must be on different layers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactCause {
    /// They share this joint.
    SharedJoint(usize),
    /// Their segments intersect at this analysed step (the first one).
    Intersect {
        /// Index of the crank angle.
        step: usize,
    },
}

/// Two links (edge indices, the smaller first) that may not share a layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinkContact {
    /// Edge indices.
    pub links: [usize; 2],
    /// Why.
    pub cause: ContactCause,
}

/// A link that a free joint's pin passes over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PinObstruction {
    /// The free joint.
    pub joint: usize,
    /// The edge index of the link it passes over (not one of its own links).
    pub link: usize,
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
    /// Link pairs that may not share a layer, sorted.
    pub contacts: Vec<LinkContact>,
    /// Pins and the links they pass over, sorted by joint then link.
    pub obstructions: Vec<PinObstruction>,
}

impl CollisionReport {
    /// True when links `a` and `b` (edge indices) may not share a layer.
    pub fn in_contact(&self, a: usize, b: usize) -> bool {
        let key = [a.min(b), a.max(b)];
        self.contacts.iter().any(|c| c.links == key)
    }
}

/// Runs the collision analysis of `mechanism` over its crank-angle range at
/// `options.steps` angles.
pub fn collisions(mechanism: &Mechanism, options: &LayerOptions) -> Result<CollisionReport> {
    options.validate()?;
    let motion = Motion::replay(mechanism, options.steps)?;
    Ok(collisions_in_motion(mechanism, &motion, options))
}

/// [`collisions`] on an already replayed motion.
pub fn collisions_in_motion(
    mechanism: &Mechanism,
    motion: &Motion,
    options: &LayerOptions,
) -> CollisionReport {
    let edges = mechanism.edges();
    let ground = mechanism.ground();
    let median = median_link_length(mechanism);
    let clearance = options.clearance_for(median);
    let contact_tolerance = CONTACT_TOLERANCE_FRACTION * median;

    let mut contacts = Vec::new();
    for a in 0..edges.len() {
        for b in a + 1..edges.len() {
            let [i, j] = edges[a];
            let [k, l] = edges[b];
            let shared = [i, j].into_iter().find(|&x| x == k || x == l);
            if let Some(joint) = shared {
                contacts.push(LinkContact {
                    links: [a, b],
                    cause: ContactCause::SharedJoint(joint),
                });
                continue;
            }
            let hit = motion.frames.iter().position(|x| {
                distance_segment_segment(x[i], x[j], x[k], x[l]) <= contact_tolerance
            });
            if let Some(step) = hit {
                contacts.push(LinkContact {
                    links: [a, b],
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
        for (link, &[a, b]) in edges.iter().enumerate() {
            if a == joint || b == joint {
                continue;
            }
            let (step, closest) = motion
                .frames
                .iter()
                .enumerate()
                .map(|(t, x)| (t, distance_point_segment(x[joint], x[a], x[b])))
                .min_by(|p, q| p.1.total_cmp(&q.1))
                .expect("at least one step");
            if closest < clearance {
                obstructions.push(PinObstruction {
                    joint,
                    link,
                    step,
                    distance: closest,
                });
                continue;
            }
            if options.sweep {
                let crossing = motion.frames.windows(2).position(|w| {
                    point_crosses_moving_segment(
                        w[0][joint],
                        w[1][joint],
                        w[0][a],
                        w[0][b],
                        w[1][a],
                        w[1][b],
                    )
                });
                if let Some(step) = crossing {
                    obstructions.push(PinObstruction {
                        joint,
                        link,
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
        contacts,
        obstructions,
    }
}
