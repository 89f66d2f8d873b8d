//! Progress events of long work (atlas building, index building, synthesis), emitted by the
//! library and drawn by the caller (the CLI's bars, the web server's event stream).

use serde::Serialize;

/// One progress event. Its JSON form (the web server streams it) is tagged by `"type"`:
/// `{"type": "stage", "name": "stage 1", "total": 300}`, `{"type": "advance", "n": 1}`,
/// `{"type": "value", "name": "best objective", "value": 0.12}`, `{"type": "note",
/// "message": "..."}`, `{"type": "candidates", "target": [[x, y], ...], "candidates":
/// [...]}`, `{"type": "verified", "checked": 60, "verified": 41}`.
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
    /// Synthesis: the best retrieved candidates after registration, in the target's units,
    /// and the target as registered over each of them (one curve for all).
    Candidates {
        target: Vec<[f64; 2]>,
        candidates: Vec<CandidatePreview>,
    },
    /// Synthesis: the final check is over; `verified` of the `checked` refined candidates
    /// passed it.
    Verified { checked: usize, verified: usize },
    /// Synthesis: a better verified solution than any sent before, while refinement goes
    /// on (the run returns it or a better one): `elapsed_s` since the run started, the
    /// solution in its JSON form (without its objective history) and its traced path in the
    /// target's units.
    Best {
        elapsed_s: f64,
        solution: Box<crate::design::SolutionJson>,
        traced: Vec<[f64; 2]>,
    },
}

/// A retrieved candidate as a live view shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidatePreview {
    /// The atlas entry.
    pub atlas_index: usize,
    /// Whether its mirror image matched.
    pub mirrored: bool,
    /// Registration residual (mean squared, unit-RMS target).
    pub residual: f64,
    /// Its traced curve moved onto the target, in the target's units.
    pub traced: Vec<[f64; 2]>,
}

/// The wire form: struct variants only, so that serde's internal tagging applies.
#[derive(Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
enum Tagged<'a> {
    Stage {
        name: &'a str,
        total: usize,
    },
    Advance {
        n: usize,
    },
    Value {
        name: &'a str,
        value: f64,
    },
    Note {
        message: &'a str,
    },
    Candidates {
        target: &'a [[f64; 2]],
        candidates: &'a [CandidatePreview],
    },
    Verified {
        checked: usize,
        verified: usize,
    },
    Best {
        elapsed_s: f64,
        solution: &'a crate::design::SolutionJson,
        traced: &'a [[f64; 2]],
    },
}

impl Serialize for Progress {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            Progress::Stage { name, total } => Tagged::Stage {
                name,
                total: *total,
            },
            Progress::Advance(n) => Tagged::Advance { n: *n },
            Progress::Value { name, value } => Tagged::Value {
                name,
                value: *value,
            },
            Progress::Note(message) => Tagged::Note { message },
            Progress::Candidates { target, candidates } => {
                Tagged::Candidates { target, candidates }
            }
            Progress::Verified { checked, verified } => Tagged::Verified {
                checked: *checked,
                verified: *verified,
            },
            Progress::Best {
                elapsed_s,
                solution,
                traced,
            } => Tagged::Best {
                elapsed_s: *elapsed_s,
                solution,
                traced,
            },
        }
        .serialize(serializer)
    }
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
    fn events_serialise_tagged_by_type() {
        let json = |event: Progress| serde_json::to_value(event).unwrap();
        assert_eq!(
            json(Progress::Stage {
                name: "stage 1".into(),
                total: 3
            }),
            serde_json::json!({"type": "stage", "name": "stage 1", "total": 3})
        );
        assert_eq!(
            json(Progress::Advance(2)),
            serde_json::json!({"type": "advance", "n": 2})
        );
        assert_eq!(
            json(Progress::Note("hi".into())),
            serde_json::json!({"type": "note", "message": "hi"})
        );
        let candidates = json(Progress::Candidates {
            target: vec![[0.0, 1.0]],
            candidates: vec![CandidatePreview {
                atlas_index: 4,
                mirrored: true,
                residual: 0.5,
                traced: vec![[2.0, 3.0]],
            }],
        });
        assert_eq!(candidates["type"], "candidates");
        assert_eq!(candidates["candidates"][0]["atlas_index"], 4);
        assert_eq!(candidates["target"][0][1], 1.0);
        assert_eq!(
            json(Progress::Verified {
                checked: 5,
                verified: 2
            }),
            serde_json::json!({"type": "verified", "checked": 5, "verified": 2})
        );
    }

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
