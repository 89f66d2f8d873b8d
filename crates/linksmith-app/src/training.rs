//! Training the learned retrieval model, with the training's events as [`Progress`]: a
//! stage "train" over the steps, the smoothed loss as a value, validations and the model's
//! size as notes.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use linksmith_atlas::Atlas;
use linksmith_learn::model::ModelConfig;
use linksmith_learn::train::{TrainEvent, TrainOptions, TrainSummary, train};

use crate::Progress;
use crate::progress::RunningTotal;

/// Trains `config` on `atlas` into `out` (resuming a run there), reporting progress.
pub fn train_model(
    atlas: &Atlas,
    out: &Path,
    config: &ModelConfig,
    options: &TrainOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<TrainSummary> {
    let total_done = RunningTotal::new(progress);
    // The loss of one batch is noisy: an exponential average is what a person can read.
    let smoothed = std::sync::Mutex::new(f64::NAN);
    let on_event = |event: TrainEvent| match event {
        TrainEvent::Start {
            step,
            total,
            graph_params,
            params,
        } => {
            progress(Progress::Note(format!(
                "{} model: {params} parameters ({graph_params} in the graph encoder); {total} steps{}",
                config.arch,
                if step > 0 {
                    format!(", resuming at step {step}")
                } else {
                    String::new()
                }
            )));
            progress(Progress::Stage {
                name: "train".into(),
                total,
            });
            total_done.reach(step);
        }
        TrainEvent::Step { step, loss, .. } => {
            let mut s = smoothed.lock().unwrap_or_else(|e| e.into_inner());
            *s = if s.is_nan() {
                loss
            } else {
                0.98 * *s + 0.02 * loss
            };
            total_done.reach(step);
            progress(Progress::Value {
                name: "loss".into(),
                value: *s,
            });
        }
        TrainEvent::Validated(v) => progress(Progress::Note(format!(
            "step {} (epoch {:.2}): train {:.3}, val CLIP(full,mech) {:.3}, CLIP(partial,full) {:.3}, recall@1/@10 full {:.3}/{:.3} partial {:.3}/{:.3}",
            v.step,
            v.epoch,
            v.train_loss,
            v.clip_full_mechanism,
            v.clip_partial_full,
            v.recall_full_at_1,
            v.recall_full_at_10,
            v.recall_partial_at_1,
            v.recall_partial_at_10
        ))),
        TrainEvent::Saved { .. } => {}
    };
    Ok(train(atlas, out, config, options, &on_event, cancel)?)
}
