//! Train / validation / test split by a stable hash of the mechanism id (the generation
//! index, or the source row for imports), so the split does not depend on shard layout,
//! thread count or atlas size: a mechanism keeps its split when the atlas grows.

use serde::{Deserialize, Serialize};

use crate::manifest::SplitRule;

/// Which set a mechanism belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// For training (about 98%).
    Train,
    /// For model selection (about 1%).
    Validation,
    /// Held out (about 1%); [`crate::Atlas::test_subset`] draws the "atlas test subset" here.
    Test,
}

/// The splitmix64 finaliser: a fast, well-mixed, stable 64-bit hash step.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The split of mechanism `id` under `rule`.
pub fn split_of(id: u64, rule: &SplitRule) -> Split {
    let bucket = (mix64(id ^ rule.salt) % 10_000) as u32;
    if bucket < rule.test_per_10000 {
        Split::Test
    } else if bucket < rule.test_per_10000 + rule.validation_per_10000 {
        Split::Validation
    } else {
        Split::Train
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_are_about_one_percent() {
        let rule = SplitRule::default();
        let mut counts = [0usize; 3];
        for id in 0..200_000u64 {
            counts[match split_of(id, &rule) {
                Split::Train => 0,
                Split::Validation => 1,
                Split::Test => 2,
            }] += 1;
        }
        assert!((1700..2300).contains(&counts[1]), "{counts:?}");
        assert!((1700..2300).contains(&counts[2]), "{counts:?}");
    }

    #[test]
    fn split_is_stable() {
        // Pinned (computed independently from the splitmix64 definition): changing the hash
        // or the salt would silently move mechanisms between train and test.
        let rule = SplitRule::default();
        let first: Vec<u64> = (0..100_000u64)
            .filter(|&id| split_of(id, &rule) == Split::Test)
            .take(3)
            .collect();
        assert_eq!(first, vec![100, 234, 307]);
    }
}
