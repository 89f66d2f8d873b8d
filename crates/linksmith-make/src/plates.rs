//! Parts: the rigid pieces a maker cuts. Links whose joints keep fixed mutual distances
//! because they are triangulated are one rigid body, so they become one **plate** (one
//! part, on one layer, pins through it); every other link is a **bar**.
//!
//! Rigid groups are found by merging rigid clusters, starting from one cluster per link
//! and one for the frame (all ground joints, which are fixed to each other):
//!
//! - two clusters that share two or more joints are one rigid body;
//! - three clusters that pairwise share one joint, the three joints distinct, form a
//!   triangle of bodies, which is rigid (a triangle of links is the simplest case).
//!
//! Mechanisms here are built by placing each free joint from two known neighbours, and for
//! such graphs these two rules find every rigid group (a rigid subgraph is itself built by
//! attaching each joint to two joints of a rigid cluster, which the triangle rule merges).
//!
//! Links that merge with the frame do not move at all (a joint placed from two ground
//! joints stays put): they are split into pieces connected through free joints, each one
//! part held by its ground posts. Links between two ground joints would be part of the
//! frame; `Mechanism` rejects them, so they never reach this module from a mechanism.

use linksmith_mech::Mechanism;
use serde::{Deserialize, Serialize};

use crate::geometry::convex_hull;

/// What kind of part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartKind {
    /// One link: a rounded bar with a hole at each end.
    Bar,
    /// Several links forming one rigid body: the convex hull of its joints, a hole at each.
    Plate,
}

/// One part: a bar or a plate.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Part {
    /// Bar or plate.
    pub kind: PartKind,
    /// Its links (edge indices, ascending).
    pub links: Vec<usize>,
    /// Its joints (ascending): one hole each.
    pub joints: Vec<usize>,
    /// The joints on its outline in the stored configuration: a bar's two joints, a plate's
    /// convex hull counter-clockwise (two joints when all of them lie on one line). The
    /// body is rigid, so the same joints bound it at every crank angle.
    pub outline: Vec<usize>,
}

impl Part {
    /// True when the part has a hole at `joint`.
    pub fn contains_joint(&self, joint: usize) -> bool {
        self.joints.binary_search(&joint).is_ok()
    }

    /// A joint where both parts have a hole (the lowest), if any.
    pub fn shares_joint_with(&self, other: &Part) -> Option<usize> {
        self.joints
            .iter()
            .copied()
            .find(|&j| other.contains_joint(j))
    }

    /// A short name: `link (i, j)` for a bar, `plate (joints a, b, c)` for a plate.
    pub fn describe(&self, edges: &[[usize; 2]]) -> String {
        match self.kind {
            PartKind::Bar => {
                let [i, j] = edges[self.links[0]];
                format!("link ({i}, {j})")
            }
            PartKind::Plate => {
                let joints: Vec<String> = self.joints.iter().map(usize::to_string).collect();
                format!("plate (joints {})", joints.join(", "))
            }
        }
    }
}

/// Every link its own bar (part `e` is link `e`).
pub fn bars(mechanism: &Mechanism) -> Vec<Part> {
    mechanism
        .edges()
        .iter()
        .enumerate()
        .map(|(e, &[i, j])| bar(e, i, j))
        .collect()
}

pub(crate) fn bar(e: usize, i: usize, j: usize) -> Part {
    Part {
        kind: PartKind::Bar,
        links: vec![e],
        joints: vec![i.min(j), i.max(j)],
        outline: vec![i, j],
    }
}

/// The parts of `mechanism`: a plate per rigid group of two or more links, a bar for
/// every other link, ordered by their lowest link (so without plates part `e` is link `e`).
pub fn parts(mechanism: &Mechanism) -> Vec<Part> {
    let edges = mechanism.edges();
    let positions = mechanism.positions();
    rigid_groups(mechanism.joint_count(), edges, mechanism.ground())
        .into_iter()
        .map(|links| {
            if let [e] = links[..] {
                let [i, j] = edges[e];
                return bar(e, i, j);
            }
            let mut joints: Vec<usize> = links.iter().flat_map(|&e| edges[e]).collect();
            joints.sort_unstable();
            joints.dedup();
            let points: Vec<[f64; 2]> = joints.iter().map(|&j| positions[j]).collect();
            let outline = convex_hull(&points)
                .into_iter()
                .map(|k| joints[k])
                .collect();
            Part {
                kind: PartKind::Plate,
                links,
                joints,
                outline,
            }
        })
        .collect()
}

/// A rigid cluster being merged: its joints (ascending), links, and whether it holds the
/// frame.
struct Cluster {
    joints: Vec<usize>,
    links: Vec<usize>,
    frame: bool,
}

fn shared(a: &[usize], b: &[usize]) -> Vec<usize> {
    a.iter()
        .copied()
        .filter(|j| b.binary_search(j).is_ok())
        .collect()
}

/// The rigid groups of links (edge indices, each group ascending, groups ordered by their
/// lowest link): every link is in exactly one group, and a group of one is a plain bar.
pub fn rigid_groups(joint_count: usize, edges: &[[usize; 2]], ground: &[bool]) -> Vec<Vec<usize>> {
    let mut clusters: Vec<Cluster> = edges
        .iter()
        .enumerate()
        .map(|(e, &[i, j])| Cluster {
            joints: vec![i.min(j), i.max(j)],
            links: vec![e],
            frame: false,
        })
        .collect();
    let fixed: Vec<usize> = (0..joint_count).filter(|&j| ground[j]).collect();
    if fixed.len() >= 2 {
        clusters.push(Cluster {
            joints: fixed,
            links: Vec::new(),
            frame: true,
        });
    }
    while let Some(group) = find_merge(&clusters) {
        // Indices ascending: remove from the back so the others stay valid.
        let mut merged = Cluster {
            joints: Vec::new(),
            links: Vec::new(),
            frame: false,
        };
        for &c in group.iter().rev() {
            let cluster = clusters.swap_remove(c);
            merged.joints.extend(cluster.joints);
            merged.links.extend(cluster.links);
            merged.frame |= cluster.frame;
        }
        merged.joints.sort_unstable();
        merged.joints.dedup();
        merged.links.sort_unstable();
        clusters.push(merged);
    }
    let mut groups = Vec::new();
    for cluster in clusters {
        if cluster.frame {
            groups.extend(split_at_free_joints(&cluster.links, edges, ground));
        } else {
            groups.push(cluster.links);
        }
    }
    groups.sort_by_key(|g| g[0]);
    groups
}

/// Clusters (indices, ascending) that the rules merge next, if any.
fn find_merge(clusters: &[Cluster]) -> Option<Vec<usize>> {
    let n = clusters.len();
    for a in 0..n {
        for b in a + 1..n {
            if shared(&clusters[a].joints, &clusters[b].joints).len() >= 2 {
                return Some(vec![a, b]);
            }
        }
    }
    // No two clusters share two joints now, so each pair below shares at most one.
    for a in 0..n {
        for b in a + 1..n {
            let [x] = shared(&clusters[a].joints, &clusters[b].joints)[..] else {
                continue;
            };
            for c in b + 1..n {
                let (Some(&y), Some(&z)) = (
                    shared(&clusters[b].joints, &clusters[c].joints).first(),
                    shared(&clusters[a].joints, &clusters[c].joints).first(),
                ) else {
                    continue;
                };
                if x != y && y != z && x != z {
                    return Some(vec![a, b, c]);
                }
            }
        }
    }
    None
}

/// The immobile links, split into pieces connected through free joints (the frame itself
/// is not a part: each piece stands on its own ground posts).
fn split_at_free_joints(links: &[usize], edges: &[[usize; 2]], ground: &[bool]) -> Vec<Vec<usize>> {
    let mut pieces: Vec<Vec<usize>> = Vec::new();
    for &e in links {
        let free: Vec<usize> = edges[e].iter().copied().filter(|&j| !ground[j]).collect();
        let touching: Vec<usize> = (0..pieces.len())
            .filter(|&p| {
                pieces[p]
                    .iter()
                    .any(|&f| edges[f].iter().any(|j| free.contains(j)))
            })
            .collect();
        let mut piece = vec![e];
        for &p in touching.iter().rev() {
            piece.extend(pieces.swap_remove(p));
        }
        piece.sort_unstable();
        pieces.push(piece);
    }
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;

    fn groups(joints: usize, edges: &[[usize; 2]], ground: &[usize]) -> Vec<Vec<usize>> {
        let ground: Vec<bool> = (0..joints).map(|j| ground.contains(&j)).collect();
        rigid_groups(joints, edges, &ground)
    }

    #[test]
    fn a_triangle_is_one_plate() {
        assert_eq!(
            groups(3, &[[0, 1], [1, 2], [0, 2]], &[]),
            vec![vec![0, 1, 2]]
        );
    }

    #[test]
    fn two_triangles_sharing_an_edge_are_one_plate() {
        let edges = [[0, 1], [1, 2], [0, 2], [0, 3], [1, 3]];
        assert_eq!(groups(4, &edges, &[]), vec![vec![0, 1, 2, 3, 4]]);
    }

    #[test]
    fn two_triangles_sharing_a_joint_are_two_plates() {
        let edges = [[0, 1], [1, 2], [0, 2], [2, 3], [3, 4], [2, 4]];
        assert_eq!(groups(5, &edges, &[]), vec![vec![0, 1, 2], vec![3, 4, 5]]);
    }

    #[test]
    fn a_four_bar_has_no_plate() {
        // Ground 0 and 3; crank 0-1, coupler 1-2, rocker 2-3.
        let edges = [[0, 1], [1, 2], [2, 3]];
        assert_eq!(groups(4, &edges, &[0, 3]), vec![vec![0], vec![1], vec![2]]);
    }

    #[test]
    fn a_quadrilateral_with_one_diagonal_is_one_plate() {
        let edges = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]];
        assert_eq!(groups(4, &edges, &[]), vec![vec![0, 1, 2, 3, 4]]);
    }

    #[test]
    fn a_chain_of_triangles_through_bodies_is_one_plate() {
        // Bodies {0,1,2} and {2,3,4} pinned at 2, joined by the link 1-4: a triangle of
        // bodies (pins 2, 1, 4), rigid as a whole.
        let edges = [[0, 1], [1, 2], [0, 2], [2, 3], [3, 4], [2, 4], [1, 4]];
        assert_eq!(groups(5, &edges, &[]), vec![vec![0, 1, 2, 3, 4, 5, 6]]);
    }

    #[test]
    fn the_frame_fixes_a_joint_placed_from_two_ground_joints() {
        // Joint 2 hangs from ground 0 and 1: immobile, one piece with both links. The crank
        // 0-3 and the dyad 3-4-2 move.
        let edges = [[0, 2], [1, 2], [0, 3], [3, 4], [2, 4]];
        assert_eq!(
            groups(5, &edges, &[0, 1]),
            vec![vec![0, 1], vec![2], vec![3], vec![4]]
        );
        // A crank with a triangle on it: a plate turning about one ground joint.
        let edges = [[0, 1], [1, 2], [0, 2], [2, 3], [3, 4]];
        assert_eq!(
            groups(5, &edges, &[0, 4]),
            vec![vec![0, 1, 2], vec![3], vec![4]]
        );
    }
}
