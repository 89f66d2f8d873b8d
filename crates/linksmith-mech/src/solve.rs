//! Solve order: the sequence in which free joints are placed, each from two known neighbours.

use crate::error::{Error, Result};

/// One free joint placed by circle intersection from two already-known joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolveStep {
    /// The joint being placed.
    pub joint: usize,
    /// Its two known neighbours, lower index first (the link lengths and the assembly side
    /// are measured against these two).
    pub parents: [usize; 2],
}

/// The order in which a mechanism's free joints are solved, for any joint numbering.
///
/// Known at the start: every ground joint and the crank tip (placed by the crank angle).
/// Then, repeatedly, the lowest-index unknown joint with at least two known neighbours is
/// placed from its two lowest-index known neighbours. This is the convention of the LINKS
/// solver and of the independent reference checker, so assembly sides agree with theirs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SolveOrder {
    steps: Vec<SolveStep>,
    /// For each joint: does its path depend on the crank angle?
    moves: Vec<bool>,
}

impl SolveOrder {
    /// The free joints in solving order (the crank tip is not a step: the crank places it).
    pub fn steps(&self) -> &[SolveStep] {
        &self.steps
    }

    /// Whether joint `joint`'s position changes with the crank angle.
    pub fn moves(&self, joint: usize) -> bool {
        self.moves[joint]
    }

    /// The joints the path of `target` depends on (itself, its solving parents, their
    /// parents, ... down to the crank and ground), as flags by joint index.
    pub fn ancestors(&self, target: usize, crank_pivot: usize, crank_tip: usize) -> Vec<bool> {
        let n = self.moves.len();
        let mut parents: Vec<Option<[usize; 2]>> = vec![None; n];
        for step in &self.steps {
            parents[step.joint] = Some(step.parents);
        }
        let mut needed = vec![false; n];
        let mut stack = vec![target];
        needed[target] = true;
        while let Some(joint) = stack.pop() {
            let sources: &[usize] = match &parents[joint] {
                Some(p) => p,
                None if joint == crank_tip => std::slice::from_ref(&crank_pivot),
                None => &[],
            };
            for &source in sources {
                if !needed[source] {
                    needed[source] = true;
                    stack.push(source);
                }
            }
        }
        needed
    }

    /// Computes the solve order and checks that the mechanism has exactly one degree of
    /// freedom: every free joint is solvable and every link is used exactly once (the crank,
    /// or one of the two links that place a joint).
    pub(crate) fn compute(
        joint_count: usize,
        ground: &[bool],
        edges: &[[usize; 2]],
        crank: [usize; 2],
    ) -> Result<Self> {
        let [pivot, tip] = crank;
        let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); joint_count];
        for &[i, j] in edges {
            neighbours[i].push(j);
            neighbours[j].push(i);
        }
        for list in &mut neighbours {
            list.sort_unstable();
        }
        let mut known: Vec<bool> = ground.to_vec();
        known[tip] = true;
        let mut remaining = known.iter().filter(|k| !**k).count();
        let mut steps = Vec::with_capacity(remaining);
        while remaining > 0 {
            let next = (0..joint_count).find(|&joint| {
                !known[joint] && neighbours[joint].iter().filter(|&&q| known[q]).count() >= 2
            });
            let Some(joint) = next else {
                let unsolved: Vec<usize> = (0..joint_count).filter(|&q| !known[q]).collect();
                let joint = unsolved[0];
                let known_count = neighbours[joint].iter().filter(|&&q| known[q]).count();
                let others = if unsolved.len() > 1 {
                    format!(
                        " (unsolved joints: {})",
                        unsolved
                            .iter()
                            .map(|q| q.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                } else {
                    String::new()
                };
                return Err(Error::Unsolvable {
                    joint,
                    known: known_count,
                    others,
                });
            };
            let mut parents = neighbours[joint].iter().copied().filter(|&q| known[q]);
            let first = parents.next().expect("two known neighbours were found");
            let second = parents.next().expect("two known neighbours were found");
            steps.push(SolveStep {
                joint,
                parents: [first, second],
            });
            known[joint] = true;
            remaining -= 1;
        }

        // Each link must be consumed exactly once; a left-over link constrains joints that
        // are already determined, so the mechanism would not move (or not as simulated).
        let mut used = vec![false; edges.len()];
        let find = |a: usize, b: usize| {
            edges
                .iter()
                .position(|&[i, j]| (i == a && j == b) || (i == b && j == a))
        };
        if let Some(link) = find(pivot, tip) {
            used[link] = true;
        }
        for step in &steps {
            for parent in step.parents {
                if let Some(link) = find(step.joint, parent) {
                    used[link] = true;
                }
            }
        }
        if let Some(link) = used.iter().position(|u| !u) {
            let [i, j] = edges[link];
            return Err(Error::OverConstrained { link, i, j });
        }

        let mut moves = vec![false; joint_count];
        moves[tip] = true;
        for step in &steps {
            moves[step.joint] = moves[step.parents[0]] || moves[step.parents[1]];
        }
        Ok(Self { steps, moves })
    }
}
