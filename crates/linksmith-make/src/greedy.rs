//! Greedy layering: links are placed one at a time on the lowest existing layer that keeps
//! every constraint among the placed links, or on a new layer inserted wherever the pins
//! allow (inserting a layer keeps the order of all others, so nothing placed breaks). Many
//! orders are tried (degree order, seeded random orders, and iterated greedy, which
//! replaces links layer by layer); the best result seeds the MILP as an upper bound.
//!
//! The items layered are parts (bars and plates, see `crate::plates`); "link" here means a
//! part.

use crate::problem::Problem;

/// A small deterministic generator (SplitMix64), so the heuristic needs no dependency and
/// gives the same answer every run.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            items.swap(i, self.below(i + 1));
        }
    }
}

/// Per-link index of the pins it is attached to and the pins it obstructs.
struct Incidence {
    attached: Vec<Vec<usize>>,
    obstacle: Vec<Vec<usize>>,
}

impl Incidence {
    fn new(problem: &Problem) -> Self {
        let mut attached = vec![Vec::new(); problem.parts];
        let mut obstacle = vec![Vec::new(); problem.parts];
        for (p, pin) in problem.pins.iter().enumerate() {
            for &e in &pin.attached {
                attached[e].push(p);
            }
            for &e in &pin.obstacles {
                obstacle[e].push(p);
            }
        }
        Self { attached, obstacle }
    }
}

const UNSET: usize = usize::MAX;

/// Can link `x` go to candidate `c` (doubled coordinates: existing layer `l` sits at
/// `2l+1`, a new layer inserted below layer `l` at `2l`) given the placed links?
fn admissible(
    problem: &Problem,
    incidence: &Incidence,
    layer: &[usize],
    x: usize,
    c: usize,
) -> bool {
    let coord = |e: usize| 2 * layer[e] + 1;
    if c % 2 == 1 {
        let l = (c - 1) / 2;
        if (0..problem.parts).any(|y| layer[y] == l && problem.conflict[x][y]) {
            return false;
        }
    }
    for &p in &incidence.obstacle[x] {
        let pin = &problem.pins[p];
        let (mut lo, mut hi) = (usize::MAX, 0);
        for &e in pin.attached.iter().filter(|&&e| layer[e] != UNSET) {
            lo = lo.min(coord(e));
            hi = hi.max(coord(e));
        }
        if lo <= c && c <= hi {
            return false;
        }
    }
    for &p in &incidence.attached[x] {
        let pin = &problem.pins[p];
        let (mut lo, mut hi) = (c, c);
        for &e in pin.attached.iter().filter(|&&e| layer[e] != UNSET) {
            lo = lo.min(coord(e));
            hi = hi.max(coord(e));
        }
        if pin
            .obstacles
            .iter()
            .any(|&o| layer[o] != UNSET && lo <= coord(o) && coord(o) <= hi)
        {
            return false;
        }
    }
    true
}

/// Puts link `x` at candidate `c`; returns the new layer count.
fn put(layer: &mut [usize], count: usize, x: usize, c: usize) -> usize {
    if c % 2 == 1 {
        layer[x] = (c - 1) / 2;
        count
    } else {
        let at = c / 2;
        for l in layer.iter_mut() {
            if *l != UNSET && *l >= at {
                *l += 1;
            }
        }
        layer[x] = at;
        count + 1
    }
}

/// Places links in `order`; `None` when some link has no admissible place.
fn place_in_order(problem: &Problem, incidence: &Incidence, order: &[usize]) -> Option<Vec<usize>> {
    let mut layer = vec![UNSET; problem.parts];
    let mut count = 0usize;
    for &x in order {
        let join = (0..count)
            .map(|l| 2 * l + 1)
            .find(|&c| admissible(problem, incidence, &layer, x, c));
        let chosen = join.or_else(|| {
            (0..=count)
                .rev()
                .map(|l| 2 * l)
                .find(|&c| admissible(problem, incidence, &layer, x, c))
        })?;
        count = put(&mut layer, count, x, chosen);
    }
    Some(layer)
}

/// Exact feasibility by backtracking over every relative order of the links (each link
/// tries every existing layer and every insertion point). `None` when `node_limit` search
/// nodes were not enough to decide.
pub(crate) fn exists_layering(problem: &Problem, node_limit: usize) -> Option<bool> {
    fn descend(
        problem: &Problem,
        incidence: &Incidence,
        order: &[usize],
        layer: &mut Vec<usize>,
        count: usize,
        nodes: &mut usize,
        limit: usize,
    ) -> Option<bool> {
        let Some((&x, rest)) = order.split_first() else {
            return Some(true);
        };
        for c in 0..=2 * count {
            *nodes += 1;
            if *nodes > limit {
                return None;
            }
            if !admissible(problem, incidence, layer, x, c) {
                continue;
            }
            let saved = layer.clone();
            let next = put(layer, count, x, c);
            if descend(problem, incidence, rest, layer, next, nodes, limit)? {
                return Some(true);
            }
            *layer = saved;
        }
        Some(false)
    }
    let incidence = Incidence::new(problem);
    let mut order: Vec<usize> = (0..problem.parts).collect();
    order.sort_by_key(|&e| {
        std::cmp::Reverse(incidence.obstacle[e].len() + incidence.attached[e].len())
    });
    let mut layer = vec![UNSET; problem.parts];
    let mut nodes = 0;
    descend(
        problem, &incidence, &order, &mut layer, 0, &mut nodes, node_limit,
    )
}

fn layer_count(layers: &[usize]) -> usize {
    layers.iter().map(|&l| l + 1).max().unwrap_or(0)
}

/// The best greedy layering found over `rounds` orders (seeded, deterministic); `None` when
/// every order got stuck.
pub(crate) fn greedy_layering(problem: &Problem, rounds: usize, seed: u64) -> Option<Vec<usize>> {
    let n = problem.parts;
    if n == 0 {
        return Some(Vec::new());
    }
    let incidence = Incidence::new(problem);
    let mut rng = SplitMix(seed);
    let weight: Vec<usize> = (0..n)
        .map(|e| {
            problem.conflict[e].iter().filter(|&&c| c).count()
                + 2 * (incidence.obstacle[e].len() + incidence.attached[e].len())
        })
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&e| std::cmp::Reverse(weight[e]));
    let mut best = place_in_order(problem, &incidence, &order);
    for round in 0..rounds {
        let mut order: Vec<usize> = (0..n).collect();
        match &best {
            // Iterated greedy: take the best layering's layers as blocks, in a random block
            // order (or reversed), links shuffled within a block.
            Some(layers) if round % 2 == 1 => {
                let count = layer_count(layers);
                let mut blocks: Vec<usize> = (0..count).collect();
                if round % 4 == 1 {
                    blocks.reverse();
                } else {
                    rng.shuffle(&mut blocks);
                }
                let mut rank = vec![0; count];
                for (r, &b) in blocks.iter().enumerate() {
                    rank[b] = r;
                }
                rng.shuffle(&mut order);
                order.sort_by_key(|&e| rank[layers[e]]);
            }
            _ => rng.shuffle(&mut order),
        }
        if let Some(layers) = place_in_order(problem, &incidence, &order) {
            let better = best
                .as_ref()
                .is_none_or(|b| layer_count(&layers) < layer_count(b));
            if better {
                best = Some(layers);
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::Pin;

    fn problem(links: usize, pairs: &[[usize; 2]], pins: Vec<Pin>) -> Problem {
        let mut conflict = vec![vec![false; links]; links];
        for &[a, b] in pairs {
            conflict[a][b] = true;
            conflict[b][a] = true;
        }
        Problem {
            parts: links,
            conflict,
            pins,
        }
    }

    #[test]
    fn colours_a_triangle_with_three_layers() {
        let p = problem(3, &[[0, 1], [1, 2], [0, 2]], vec![]);
        let layers = greedy_layering(&p, 10, 1).unwrap();
        assert!(p.satisfied_by(&layers));
        assert_eq!(layer_count(&layers), 3);
    }

    #[test]
    fn respects_pin_order_constraints() {
        // Pin holds links 0 and 1; link 2 must lie outside their span.
        let pins = vec![Pin {
            joint: 0,
            attached: vec![0, 1],
            obstacles: vec![2],
        }];
        let p = problem(3, &[[0, 1]], pins);
        let layers = greedy_layering(&p, 10, 1).unwrap();
        assert!(p.satisfied_by(&layers), "{layers:?}");
    }

    #[test]
    fn exhaustive_search_decides_small_problems() {
        let pins = vec![Pin {
            joint: 0,
            attached: vec![0, 1],
            obstacles: vec![2],
        }];
        let p = problem(3, &[[0, 1]], pins);
        assert_eq!(exists_layering(&p, 10_000), Some(true));
    }

    #[test]
    fn gets_stuck_on_an_impossible_order() {
        // Links 0,1,2 pairwise on pins; each must avoid the span of the other two.
        let pins = vec![
            Pin {
                joint: 0,
                attached: vec![0, 1],
                obstacles: vec![2],
            },
            Pin {
                joint: 1,
                attached: vec![1, 2],
                obstacles: vec![0],
            },
            Pin {
                joint: 2,
                attached: vec![0, 2],
                obstacles: vec![1],
            },
        ];
        let p = problem(3, &[[0, 1], [1, 2], [0, 2]], pins);
        assert_eq!(greedy_layering(&p, 50, 3), None);
        assert_eq!(exists_layering(&p, 10_000), Some(false));
    }
}
