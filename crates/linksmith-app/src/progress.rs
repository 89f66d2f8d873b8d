//! Progress events of long work (atlas building, index building, synthesis), emitted by the
//! library and drawn by the caller.

/// One progress event.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// A stage started with `total` units of work (the previous stage, if any, is over).
    Stage { name: String, total: usize },
    /// `n` more units of the current stage are done.
    Advance(usize),
    /// A figure of the current stage changed (the training loss, the best objective so
    /// far): drawn beside the stage's bar, streamed as a point of a curve.
    Value { name: String, value: f64 },
    /// Something the user should know that is not an error ("building the default atlas
    /// once", "using the exact retriever").
    Note(String),
}

/// Turns the running totals the algorithm crates report ("done so far") into
/// [`Progress::Advance`] steps for the current stage.
pub(crate) struct RunningTotal<'a> {
    progress: &'a (dyn Fn(Progress) + Sync),
    reported: std::sync::atomic::AtomicUsize,
}

impl<'a> RunningTotal<'a> {
    pub(crate) fn new(progress: &'a (dyn Fn(Progress) + Sync)) -> Self {
        Self {
            progress,
            reported: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    /// `done` units are finished in all.
    pub(crate) fn reach(&self, done: usize) {
        let before = self
            .reported
            .swap(done, std::sync::atomic::Ordering::Relaxed);
        if done > before {
            (self.progress)(Progress::Advance(done - before));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn running_totals_become_steps() {
        let events = Mutex::new(Vec::new());
        let record = |event: Progress| events.lock().unwrap().push(event);
        let total = RunningTotal::new(&record);
        for done in [3, 3, 10, 12] {
            total.reach(done);
        }
        assert_eq!(
            *events.lock().unwrap(),
            [3, 7, 2].map(Progress::Advance).to_vec()
        );
    }
}
