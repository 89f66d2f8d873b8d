//! Tabu search that tries to squeeze a layering into fewer layers (TabuCol-style, with the
//! pin constraints counted as violations): with `k` layers, links move one at a time to
//! the layer that lowers the number of violated constraints most, recently left layers are
//! tabu for a while, and a layering with no violation is a feasible layering in `k` layers.
//!
//! The items layered are parts (bars and plates, see `crate::plates`); "link" here means a
//! part.

use std::time::Instant;

use crate::problem::Problem;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

struct Search<'a> {
    problem: &'a Problem,
    neighbours: Vec<Vec<usize>>,
    attached_to: Vec<Vec<usize>>,
    obstacle_of: Vec<Vec<usize>>,
}

impl<'a> Search<'a> {
    fn new(problem: &'a Problem) -> Self {
        let n = problem.parts;
        let neighbours = (0..n)
            .map(|a| (0..n).filter(|&b| problem.conflict[a][b]).collect())
            .collect();
        let mut attached_to = vec![Vec::new(); n];
        let mut obstacle_of = vec![Vec::new(); n];
        for (p, pin) in problem.pins.iter().enumerate() {
            if pin.obstacles.is_empty() {
                continue;
            }
            for &e in &pin.attached {
                attached_to[e].push(p);
            }
            for &e in &pin.obstacles {
                obstacle_of[e].push(p);
            }
        }
        Self {
            problem,
            neighbours,
            attached_to,
            obstacle_of,
        }
    }

    /// Obstacles of pin `p` inside its span when link `moved` sits on `layer`.
    fn pin_violations(&self, p: usize, z: &[usize], moved: usize, layer: usize) -> usize {
        let at = |e: usize| if e == moved { layer } else { z[e] };
        let pin = &self.problem.pins[p];
        let lo = pin.attached.iter().map(|&e| at(e)).min().unwrap_or(0);
        let hi = pin.attached.iter().map(|&e| at(e)).max().unwrap_or(0);
        pin.obstacles
            .iter()
            .filter(|&&o| (lo..=hi).contains(&at(o)))
            .count()
    }

    /// Violations touching link `x` if it sat on `layer`.
    fn local_cost(&self, z: &[usize], x: usize, layer: usize) -> usize {
        let conflicts = self.neighbours[x]
            .iter()
            .filter(|&&y| z[y] == layer)
            .count();
        let pins: usize = self.attached_to[x]
            .iter()
            .chain(&self.obstacle_of[x])
            .map(|&p| self.pin_violations(p, z, x, layer))
            .sum();
        conflicts + pins
    }

    fn total_cost(&self, z: &[usize]) -> usize {
        let n = self.problem.parts;
        let mut cost = 0;
        for a in 0..n {
            cost += self.neighbours[a]
                .iter()
                .filter(|&&b| b > a && z[b] == z[a])
                .count();
        }
        for p in 0..self.problem.pins.len() {
            if !self.problem.pins[p].obstacles.is_empty() {
                cost += self.pin_violations(p, z, usize::MAX, 0);
            }
        }
        cost
    }
}

/// Tries to find a layering in `k` layers starting from `start` (values clamped below `k`),
/// until `deadline` or `max_iterations`. Returns one with no violation, if found.
pub(crate) fn tabu_layering(
    problem: &Problem,
    k: usize,
    start: &[usize],
    deadline: Instant,
    max_iterations: usize,
    seed: u64,
) -> Option<Vec<usize>> {
    let n = problem.parts;
    if n == 0 || k == 0 {
        return (n == 0).then(Vec::new);
    }
    let search = Search::new(problem);
    let mut rng = Rng(seed | 1);
    let mut z: Vec<usize> = start
        .iter()
        .map(|&l| if l < k { l } else { rng.below(k) })
        .collect();
    let mut cost = search.total_cost(&z);
    let mut best_cost = cost;
    let mut tabu = vec![vec![0usize; k]; n];
    for iteration in 1..=max_iterations {
        if cost == 0 {
            return Some(z);
        }
        if iteration % 64 == 0 && Instant::now() >= deadline {
            break;
        }
        let mut best_move: Option<(isize, usize, usize)> = None;
        let mut ties = 0usize;
        for x in 0..n {
            let here = search.local_cost(&z, x, z[x]);
            if here == 0 {
                continue;
            }
            for layer in 0..k {
                if layer == z[x] {
                    continue;
                }
                let delta = search.local_cost(&z, x, layer) as isize - here as isize;
                let aspirated = (cost as isize + delta) < best_cost as isize;
                if tabu[x][layer] > iteration && !aspirated {
                    continue;
                }
                match best_move {
                    Some((d, _, _)) if delta > d => {}
                    Some((d, _, _)) if delta == d => {
                        ties += 1;
                        if rng.below(ties + 1) == 0 {
                            best_move = Some((delta, x, layer));
                        }
                    }
                    _ => {
                        ties = 0;
                        best_move = Some((delta, x, layer));
                    }
                }
            }
        }
        let Some((delta, x, layer)) = best_move else {
            // Everything tabu: a random move.
            let x = rng.below(n);
            z[x] = rng.below(k);
            cost = search.total_cost(&z);
            continue;
        };
        tabu[x][z[x]] = iteration + 4 + rng.below(8) + cost / 2;
        z[x] = layer;
        cost = (cost as isize + delta) as usize;
        best_cost = best_cost.min(cost);
    }
    (cost == 0).then_some(z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::Pin;

    #[test]
    fn recolours_an_even_cycle_with_two_layers() {
        let n = 6;
        let mut conflict = vec![vec![false; n]; n];
        for a in 0..n {
            let b = (a + 1) % n;
            conflict[a][b] = true;
            conflict[b][a] = true;
        }
        let problem = Problem {
            parts: n,
            conflict,
            pins: vec![Pin {
                joint: 0,
                attached: vec![0, 1],
                obstacles: vec![3],
            }],
        };
        let start: Vec<usize> = (0..n).collect();
        let deadline = Instant::now() + std::time::Duration::from_secs(5);
        let z = tabu_layering(&problem, 3, &start, deadline, 100_000, 9).unwrap();
        assert!(problem.satisfied_by(&z), "{z:?}");
    }
}
