//! The abstract layering problem: parts (bars and plates), which pairs may not share a
//! layer, and which parts each free pin must clear. Both the greedy heuristic and the MILP
//! work on this form.

use crate::collision::CollisionReport;

/// A free joint's pin: the parts it holds and the parts it must stay clear of.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Pin {
    /// The joint.
    pub joint: usize,
    /// Its own parts (its span must cover their layers).
    pub attached: Vec<usize>,
    /// Parts it passes over (each must lie outside its span).
    pub obstacles: Vec<usize>,
}

/// Parts `0..parts`, a symmetric conflict matrix, and the pins.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Problem {
    pub parts: usize,
    pub conflict: Vec<Vec<bool>>,
    pub pins: Vec<Pin>,
}

impl Problem {
    /// Builds the problem from a collision report on a mechanism with `ground` joints.
    pub fn new(ground: &[bool], report: &CollisionReport) -> Self {
        let parts = report.parts.len();
        let mut conflict = vec![vec![false; parts]; parts];
        for contact in &report.contacts {
            let [a, b] = contact.parts;
            conflict[a][b] = true;
            conflict[b][a] = true;
        }
        let mut pins = Vec::new();
        for joint in 0..ground.len() {
            if ground[joint] {
                continue;
            }
            let attached: Vec<usize> = (0..parts)
                .filter(|&p| report.parts[p].contains_joint(joint))
                .collect();
            let mut obstacles: Vec<usize> = report
                .obstructions
                .iter()
                .filter(|o| o.joint == joint)
                .map(|o| o.part)
                .collect();
            obstacles.sort_unstable();
            obstacles.dedup();
            pins.push(Pin {
                joint,
                attached,
                obstacles,
            });
        }
        Self {
            parts,
            conflict,
            pins,
        }
    }

    /// The same problem with only the obstructions `keep` returns true for.
    pub fn filtered(&self, mut keep: impl FnMut(usize, usize) -> bool) -> Self {
        let mut out = self.clone();
        for pin in &mut out.pins {
            let joint = pin.joint;
            pin.obstacles.retain(|&part| keep(joint, part));
        }
        out
    }

    /// All obstructions as `(joint, link)` pairs.
    pub fn obstructions(&self) -> Vec<(usize, usize)> {
        self.pins
            .iter()
            .flat_map(|p| p.obstacles.iter().map(move |&o| (p.joint, o)))
            .collect()
    }

    /// The span `[min, max]` of the layers of `pin`'s parts under `layers`.
    pub fn span(pin: &Pin, layers: &[usize]) -> [usize; 2] {
        let lo = pin.attached.iter().map(|&e| layers[e]).min().unwrap_or(0);
        let hi = pin.attached.iter().map(|&e| layers[e]).max().unwrap_or(0);
        [lo, hi]
    }

    /// True when `layers` satisfies every constraint of the problem.
    pub fn satisfied_by(&self, layers: &[usize]) -> bool {
        if layers.len() != self.parts {
            return false;
        }
        for a in 0..self.parts {
            for b in a + 1..self.parts {
                if self.conflict[a][b] && layers[a] == layers[b] {
                    return false;
                }
            }
        }
        self.pins.iter().all(|pin| {
            let [lo, hi] = Self::span(pin, layers);
            pin.obstacles
                .iter()
                .all(|&o| layers[o] < lo || layers[o] > hi)
        })
    }

    /// Size of a largest clique of the conflict graph: a lower bound on the layer count.
    pub fn clique_bound(&self) -> usize {
        let mut best = Vec::new();
        let all: Vec<usize> = (0..self.parts).collect();
        self.expand(&mut Vec::new(), all, &mut best);
        best.len().max(usize::from(self.parts > 0))
    }

    fn expand(&self, current: &mut Vec<usize>, candidates: Vec<usize>, best: &mut Vec<usize>) {
        if candidates.is_empty() {
            if current.len() > best.len() {
                *best = current.clone();
            }
            return;
        }
        let mut candidates = candidates;
        while let Some(&v) = candidates.first() {
            if current.len() + candidates.len() <= best.len() {
                return;
            }
            candidates.remove(0);
            let next: Vec<usize> = candidates
                .iter()
                .copied()
                .filter(|&u| self.conflict[v][u])
                .collect();
            current.push(v);
            self.expand(current, next, best);
            current.pop();
        }
        if current.len() > best.len() {
            *best = current.clone();
        }
    }

    /// Cliques of the conflict graph that together cover every conflicting pair (and every
    /// link): each is grown greedily from an uncovered pair.
    pub fn clique_cover(&self) -> Vec<Vec<usize>> {
        let n = self.parts;
        let mut covered = vec![vec![false; n]; n];
        let mut in_some = vec![false; n];
        let mut cliques = Vec::new();
        // Degree order makes the grown cliques large.
        let degree: Vec<usize> = (0..n)
            .map(|a| self.conflict[a].iter().filter(|&&c| c).count())
            .collect();
        let mut by_degree: Vec<usize> = (0..n).collect();
        by_degree.sort_by_key(|&a| std::cmp::Reverse(degree[a]));
        for a in 0..n {
            for b in a + 1..n {
                if !self.conflict[a][b] || covered[a][b] {
                    continue;
                }
                let mut clique = vec![a, b];
                for &c in &by_degree {
                    if !clique.contains(&c) && clique.iter().all(|&d| self.conflict[c][d]) {
                        clique.push(c);
                    }
                }
                for &x in &clique {
                    in_some[x] = true;
                    for &y in &clique {
                        covered[x][y] = true;
                    }
                }
                clique.sort_unstable();
                cliques.push(clique);
            }
        }
        for a in 0..n {
            if !in_some[a] {
                cliques.push(vec![a]);
            }
        }
        cliques
    }
}
