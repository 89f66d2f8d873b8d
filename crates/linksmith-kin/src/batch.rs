//! Many mechanisms at once: any mix of sizes and topologies, in parallel over mechanisms.

use std::sync::Arc;

use linksmith_mech::Mechanism;
use rayon::prelude::*;

use crate::linkage::Linkage;
use crate::solver::{Adjoint, Assembly, CrankAngles, Trajectories, simulate, value_and_gradient};

/// How a batch is spread over threads. Both give bit-identical results.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Parallelism {
    /// On the calling thread (cheapest for small batches).
    Sequential,
    /// Over the current rayon pool, one mechanism per task.
    #[default]
    Rayon,
}

/// One member of a [`Batch`]: a topology (shared between members with the same one) and
/// joint positions.
#[derive(Debug, Clone)]
pub struct BatchItem {
    /// The compiled topology.
    pub linkage: Arc<Linkage>,
    /// Joint positions, by joint index.
    pub positions: Vec<[f64; 2]>,
}

/// A batch of mechanisms to simulate together.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// The members.
    pub items: Vec<BatchItem>,
}

impl Batch {
    /// A batch of validated mechanisms at their stored positions.
    pub fn from_mechanisms(mechanisms: &[Mechanism]) -> Self {
        Self {
            items: mechanisms
                .iter()
                .map(|m| BatchItem {
                    linkage: Arc::new(Linkage::new(m)),
                    positions: m.positions().to_vec(),
                })
                .collect(),
        }
    }

    /// Number of members.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// Simulates every member over `angles` and returns its paths.
pub fn simulate_batch(
    batch: &Batch,
    angles: &CrankAngles,
    parallelism: Parallelism,
) -> Vec<(Trajectories, Assembly)> {
    simulate_batch_map(batch, angles, parallelism, |_, paths, assembly| {
        (paths.clone(), assembly)
    })
}

/// Simulates every member and maps its paths through `f` (member index, paths, outcome),
/// reusing one path buffer per thread: the way to score many mechanisms without keeping
/// or reallocating their full trajectories.
pub fn simulate_batch_map<R, F>(
    batch: &Batch,
    angles: &CrankAngles,
    parallelism: Parallelism,
    f: F,
) -> Vec<R>
where
    R: Send,
    F: Fn(usize, &Trajectories, Assembly) -> R + Sync,
{
    let run = |out: &mut Trajectories, (index, item): (usize, &BatchItem)| {
        let assembly = simulate(&item.linkage, &item.positions, angles, out);
        f(index, out, assembly)
    };
    match parallelism {
        Parallelism::Sequential => {
            let mut out = Trajectories::default();
            batch
                .items
                .iter()
                .enumerate()
                .map(|pair| run(&mut out, pair))
                .collect()
        }
        Parallelism::Rayon => batch
            .items
            .par_iter()
            .enumerate()
            .map_init(Trajectories::default, run)
            .collect(),
    }
}

/// Loss value and gradient with respect to every joint position for every member. `loss`
/// gets the member's index, its paths and the adjoint to fill with `dL/dX`. A member that
/// locks gives `None`.
pub fn gradient_batch<F>(
    batch: &Batch,
    angles: &CrankAngles,
    parallelism: Parallelism,
    loss: F,
) -> Vec<Option<(f64, Vec<[f64; 2]>)>>
where
    F: Fn(usize, &Trajectories, &mut Adjoint) -> f64 + Sync,
{
    let run = |scratch: &mut (Trajectories, Adjoint), (index, item): (usize, &BatchItem)| {
        let (out, adjoint) = scratch;
        let mut gradient = vec![[0.0; 2]; item.positions.len()];
        value_and_gradient(
            &item.linkage,
            &item.positions,
            angles,
            out,
            adjoint,
            &mut gradient,
            |paths, adjoint| loss(index, paths, adjoint),
        )
        .map(|value| (value, gradient))
    };
    match parallelism {
        Parallelism::Sequential => {
            let mut scratch = Default::default();
            batch
                .items
                .iter()
                .enumerate()
                .map(|pair| run(&mut scratch, pair))
                .collect()
        }
        Parallelism::Rayon => batch
            .items
            .par_iter()
            .enumerate()
            .map_init(Default::default, run)
            .collect(),
    }
}
