//! Random topologies grown joint by joint, the LINKS way.
//!
//! Joint 0 is the crank pivot (ground), joint 1 the crank tip, joint 2 a ground joint. Each
//! further joint is either a new ground joint (with probability `ground_probability`, only
//! once the previous ground joint has a child) or a free joint linked to exactly two earlier
//! joints, never two ground ones. Parents are drawn so that every joint ends up with a
//! child: following children from any joint climbs to the last joint, so the target's path
//! depends on every joint (no redundant joints). With one crank and a dyad per free joint the
//! mechanism has one degree of freedom by construction (the model's validation checks it
//! again for every stored mechanism).

use rand::Rng;

use crate::format::MAX_JOINTS;

/// A topology: per joint, ground or the two parents it is placed from (lower index first).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Topology {
    pub n: usize,
    pub ground: [bool; MAX_JOINTS],
    /// For free joints `k >= 2`: `[i, j]` with `i < j < k`. Joint 1's entry is `[0, 0]`.
    pub parents: [[u8; 2]; MAX_JOINTS],
}

impl Topology {
    /// Adjacency rows as bit masks (bit `j` of row `i`: a link joins `i` and `j`).
    pub fn adjacency(&self) -> [u32; MAX_JOINTS] {
        let mut rows = [0u32; MAX_JOINTS];
        let mut link = |a: usize, b: usize| {
            rows[a] |= 1 << b;
            rows[b] |= 1 << a;
        };
        link(0, 1);
        for k in 2..self.n {
            if !self.ground[k] {
                let [i, j] = self.parents[k];
                link(i as usize, k);
                link(j as usize, k);
            }
        }
        rows
    }

    /// Number of ground joints.
    #[cfg(test)]
    pub fn ground_count(&self) -> usize {
        self.ground[..self.n].iter().filter(|g| **g).count()
    }
}

/// Grows a random topology with `n` joints (`4 <= n <= 20`).
pub(crate) fn random_topology(rng: &mut impl Rng, n: usize, ground_probability: f64) -> Topology {
    assert!((4..=MAX_JOINTS).contains(&n));
    let mut ground = [false; MAX_JOINTS];
    let mut parents = [[0u8; 2]; MAX_JOINTS];
    ground[0] = true;
    ground[2] = true;
    // Joints without a child yet (the crank pivot has the tip). At most one of them is a
    // ground joint: a new ground joint comes only once the previous one has a child.
    let mut open: Vec<usize> = vec![1, 2];
    let mut last_ground = 2usize;
    let mut open_mask = [false; MAX_JOINTS];
    open_mask[1] = true;
    open_mask[2] = true;
    for k in 3..n {
        let remaining = n - k; // joints still to add, this one included
        let ground_used = !open_mask[last_ground];
        // A new ground joint must leave enough free joints to give every open joint a child:
        // with r free joints to come, at most r + 1 open joints can be closed.
        if remaining >= 2
            && ground_used
            && open.len() + 1 < remaining + 1
            && rng.random_bool(ground_probability)
        {
            ground[k] = true;
            last_ground = k;
            open.push(k);
            open_mask[k] = true;
            continue;
        }
        let last = remaining == 1;
        // Open joints this one must close: all of them for the last joint, else enough that
        // the rest can still close the others (U - c + 1 <= remaining).
        let must = if last {
            open.len()
        } else {
            (open.len() + 1).saturating_sub(remaining)
        };
        debug_assert!(must <= 2 && must <= open.len());
        let (first, second) = match must {
            2 => (open[0], open[1]),
            1 => {
                let a = open[rng.random_range(0..open.len())];
                (a, any_partner(rng, k, a, &ground))
            }
            _ => {
                let a = rng.random_range(1..k);
                (a, any_partner(rng, k, a, &ground))
            }
        };
        debug_assert!(!(ground[first] && ground[second]) && first != second);
        let (i, j) = if first < second {
            (first, second)
        } else {
            (second, first)
        };
        parents[k] = [i as u8, j as u8];
        for p in [i, j] {
            if open_mask[p] {
                open_mask[p] = false;
                open.retain(|&q| q != p);
            }
        }
        open.push(k);
        open_mask[k] = true;
    }
    Topology { n, ground, parents }
}

/// A second parent for a joint `k` whose first parent is `a`: any earlier joint but the crank
/// pivot, distinct from `a`, not ground when `a` is.
fn any_partner(rng: &mut impl Rng, k: usize, a: usize, ground: &[bool; MAX_JOINTS]) -> usize {
    loop {
        let b = rng.random_range(1..k);
        if b != a && !(ground[a] && ground[b]) {
            return b;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Every joint but the last has a child; no two ground parents; parents below the joint.
    pub(crate) fn check(t: &Topology) {
        let mut has_child = [false; MAX_JOINTS];
        has_child[0] = true;
        for k in 2..t.n {
            if t.ground[k] {
                continue;
            }
            let [i, j] = t.parents[k].map(usize::from);
            assert!(i < j && j < k, "{t:?}");
            assert!(i >= 1, "crank pivot used as a parent: {t:?}");
            assert!(!(t.ground[i] && t.ground[j]), "{t:?}");
            has_child[i] = true;
            has_child[j] = true;
        }
        assert!(!t.ground[t.n - 1]);
        for (joint, has) in has_child.iter().enumerate().take(t.n - 1) {
            assert!(*has, "joint {joint} has no child: {t:?}");
        }
    }

    #[test]
    fn topologies_have_no_redundant_joints() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in 4..=20 {
            for _ in 0..500 {
                check(&random_topology(&mut rng, n, 0.25));
            }
        }
    }

    #[test]
    fn ground_joints_appear() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mean: f64 = (0..1000)
            .map(|_| random_topology(&mut rng, 14, 0.25).ground_count() as f64)
            .sum::<f64>()
            / 1000.0;
        assert!(mean > 2.5 && mean < 6.0, "{mean}");
    }
}
