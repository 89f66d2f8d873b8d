//! [`Linkage`]: the topology of a mechanism, laid out for the solver.

use linksmith_mech::Mechanism;

/// One free joint's solve step in storage slots: `slots = [k, i, j]` places slot `k` from
/// slots `i` and `j`. Slot order is solve order, so `k > i` and `k > j` always hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SlotStep {
    pub slots: [usize; 3],
    pub joints: [usize; 3],
}

/// A mechanism's topology compiled for simulation: which joints are fixed, how the crank
/// moves, and the solve steps. Positions are not part of it: the same `Linkage` is
/// simulated at any joint positions (that is what the optimiser varies).
///
/// Storage slots: ground joints first (by index), then the crank tip, then the free joints
/// in solve order. Each joint's path lives in one slot of [`crate::Trajectories`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Linkage {
    pub(crate) joint_count: usize,
    pub(crate) pivot: usize,
    pub(crate) tip: usize,
    pub(crate) target: usize,
    /// Ground joints, by index; ground joint `ground[s]` lives in slot `s`.
    pub(crate) ground: Vec<usize>,
    pub(crate) steps: Vec<SlotStep>,
    /// Slot of each joint.
    pub(crate) slot_of: Vec<usize>,
    /// Joint in each slot.
    pub(crate) joint_of: Vec<usize>,
}

impl Linkage {
    /// Compiles a validated mechanism's topology.
    pub fn new(mechanism: &Mechanism) -> Self {
        let n = mechanism.joint_count();
        let ground: Vec<usize> = (0..n).filter(|&j| mechanism.ground()[j]).collect();
        let crank = mechanism.crank();
        let mut joint_of = ground.clone();
        joint_of.push(crank.tip);
        joint_of.extend(mechanism.solve_order().steps().iter().map(|s| s.joint));
        let mut slot_of = vec![usize::MAX; n];
        for (slot, &joint) in joint_of.iter().enumerate() {
            slot_of[joint] = slot;
        }
        let steps = mechanism
            .solve_order()
            .steps()
            .iter()
            .map(|step| {
                let [i, j] = step.parents;
                SlotStep {
                    slots: [slot_of[step.joint], slot_of[i], slot_of[j]],
                    joints: [step.joint, i, j],
                }
            })
            .collect();
        Self {
            joint_count: n,
            pivot: crank.pivot,
            tip: crank.tip,
            target: mechanism.target(),
            ground,
            steps,
            slot_of,
            joint_of,
        }
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.joint_count
    }

    /// Number of free joints placed by circle intersection (all but ground and crank tip).
    pub fn free_joint_count(&self) -> usize {
        self.steps.len()
    }

    /// The target joint of the mechanism this was compiled from.
    pub fn target(&self) -> usize {
        self.target
    }

    /// Every dyad in solve order as `[k, i, j]`: joint `k` placed from joints `i` and `j`.
    pub fn dyads(&self) -> impl ExactSizeIterator<Item = [usize; 3]> + '_ {
        self.steps.iter().map(|step| step.joints)
    }

    /// Whether `joint` is fixed to the frame.
    pub fn is_ground(&self, joint: usize) -> bool {
        self.ground.binary_search(&joint).is_ok()
    }

    /// `[pivot, tip]` of the crank.
    pub fn crank(&self) -> [usize; 2] {
        [self.pivot, self.tip]
    }
}
