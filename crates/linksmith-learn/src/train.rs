//! Contrastive training: CLIP(full curve, mechanism) + gamma * CLIP(partial, full), AdamW with
//! warm-up and cosine decay, periodic validation, resumable checkpoints.
//!
//! The run is a pure function of (atlas, configuration, options): the epoch order is a
//! seeded shuffle, each batch's augmentation is seeded by its step, and a resumed run
//! continues at the saved step with the saved optimizer state.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use linksmith_atlas::{Atlas, Split};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::batch::{TrainingBatch, training_batch};
use crate::checkpoint::{load_model, save_model, write_atomic};
use crate::model::{ClipModel, ModelConfig, clip_loss, l2_normalize};
use crate::{Error, Result};

/// Training schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainOptions {
    /// Passes over the training rows.
    pub epochs: usize,
    /// Rows per step.
    pub batch: usize,
    /// Peak learning rate.
    pub learning_rate: f64,
    /// Final learning rate of the cosine decay.
    pub min_learning_rate: f64,
    /// Linear warm-up steps.
    pub warmup_steps: usize,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// CLIP temperature.
    pub temperature: f64,
    /// Weight of CLIP(partial, full).
    pub partial_weight: f64,
    /// Seed of initialisation, order and augmentation.
    pub seed: u64,
    /// Use at most this many training rows (all when `None`).
    pub train_rows: Option<usize>,
    /// Validation rows (from the validation split).
    pub validation_rows: usize,
    /// Validate every this many steps (and at the end of each epoch); 0: per epoch only.
    pub validate_every: usize,
    /// Save a checkpoint every this many steps (and at the end).
    pub checkpoint_every: usize,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            epochs: 4,
            batch: 256,
            learning_rate: 1e-3,
            min_learning_rate: 1e-5,
            warmup_steps: 200,
            weight_decay: 1e-4,
            temperature: 0.07,
            partial_weight: 1.0,
            seed: 0,
            train_rows: None,
            validation_rows: 2048,
            validate_every: 0,
            checkpoint_every: 250,
        }
    }
}

/// One validation measurement (a line of `log.jsonl` and `log.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Optimizer steps done.
    pub step: usize,
    /// Fractional epochs done.
    pub epoch: f64,
    /// Mean training loss since the previous validation.
    pub train_loss: f64,
    /// Validation CLIP(full, mechanism).
    pub clip_full_mechanism: f64,
    /// Validation CLIP(partial, full).
    pub clip_partial_full: f64,
    /// Recall of the true mechanism among the validation rows, full-curve query.
    pub recall_full_at_1: f64,
    /// Same at 10.
    pub recall_full_at_10: f64,
    /// Recall with the partial-curve query (random 30-100 % arcs).
    pub recall_partial_at_1: f64,
    /// Same at 10.
    pub recall_partial_at_10: f64,
    /// Wall seconds of training so far (across resumes).
    pub elapsed_s: f64,
}

/// Progress events.
#[derive(Debug, Clone)]
pub enum TrainEvent {
    /// Training starts or resumes.
    Start {
        /// First step to run.
        step: usize,
        /// Total steps.
        total: usize,
        /// Graph encoder parameters.
        graph_params: usize,
        /// All parameters.
        params: usize,
    },
    /// A step finished.
    Step {
        /// Steps done.
        step: usize,
        /// Its loss.
        loss: f64,
        /// Learning rate used.
        learning_rate: f64,
    },
    /// A validation finished.
    Validated(Validation),
    /// A checkpoint was written.
    Saved {
        /// Steps done.
        step: usize,
    },
}

/// Saved progress (`train-state.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrainState {
    config: ModelConfig,
    options: TrainOptions,
    atlas_count: usize,
    step: usize,
    elapsed_s: f64,
    loss_sum: f64,
    loss_count: usize,
}

/// What a run ended with.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Steps done.
    pub steps: usize,
    /// Whether every planned step ran (false when cancelled).
    pub finished: bool,
    /// Last validation, if any.
    pub last: Option<Validation>,
}

const STATE_FILE: &str = "train-state.json";
const OPTIMIZER_FILE: &str = "optimizer.bin";
const CHECKPOINT_FILE: &str = "checkpoint.bpk";
/// Per-validation log, one JSON object per line.
pub const LOG_JSONL: &str = "log.jsonl";
/// Same as CSV.
pub const LOG_CSV: &str = "log.csv";

/// Learning rate at `step` of `total`: linear warm-up, then cosine to the minimum.
pub fn learning_rate(options: &TrainOptions, step: usize, total: usize) -> f64 {
    if step < options.warmup_steps {
        return options.learning_rate * (step + 1) as f64 / options.warmup_steps as f64;
    }
    let span = total.saturating_sub(options.warmup_steps).max(1);
    let progress = ((step - options.warmup_steps) as f64 / span as f64).min(1.0);
    options.min_learning_rate
        + 0.5
            * (options.learning_rate - options.min_learning_rate)
            * (1.0 + (std::f64::consts::PI * progress).cos())
}

/// Training rows of the atlas (its train split, optionally truncated).
pub fn training_rows(atlas: &Atlas, limit: Option<usize>) -> Vec<usize> {
    let mut rows: Vec<usize> = (0..atlas.len())
        .filter(|&i| atlas.split(i) == Split::Train)
        .collect();
    if let Some(limit) = limit {
        rows.truncate(limit);
    }
    rows
}

/// Validation rows: the first `count` of the validation split.
pub fn validation_rows(atlas: &Atlas, count: usize) -> Vec<usize> {
    (0..atlas.len())
        .filter(|&i| atlas.split(i) == Split::Validation)
        .take(count)
        .collect()
}

/// Losses of one batch: (total, CLIP(full, mechanism), CLIP(partial, full)).
pub fn batch_losses(
    model: &ClipModel,
    batch: TrainingBatch,
    options: &TrainOptions,
) -> (Tensor<1>, Tensor<1>, Tensor<1>) {
    let mechanisms = l2_normalize(model.graph.forward(&batch.graphs));
    let full = l2_normalize(model.full.forward(batch.full));
    let partial = l2_normalize(model.partial.forward(batch.partial));
    let full_mechanism = clip_loss(full.clone(), mechanisms, options.temperature);
    let partial_full = clip_loss(partial, full, options.temperature);
    let total = full_mechanism.clone() + partial_full.clone().mul_scalar(options.partial_weight);
    (total, full_mechanism, partial_full)
}

/// Trains (or resumes) a model in `out`.
pub fn train(
    atlas: &Atlas,
    out: &Path,
    config: &ModelConfig,
    options: &TrainOptions,
    progress: &dyn Fn(TrainEvent),
    cancel: &AtomicBool,
) -> Result<TrainSummary> {
    config.validate().map_err(Error::Model)?;
    if options.batch < 2 {
        return Err(Error::Model("the batch needs at least 2 rows".into()));
    }
    let rows = training_rows(atlas, options.train_rows);
    if rows.len() < options.batch {
        return Err(Error::Model(format!(
            "the atlas has {} training rows, fewer than one batch of {}",
            rows.len(),
            options.batch
        )));
    }
    let validation = validation_rows(atlas, options.validation_rows);
    let steps_per_epoch = rows.len() / options.batch;
    let total = steps_per_epoch * options.epochs;

    let base_device = crate::training_device();
    let device = base_device.clone().autodiff();
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let state_path = out.join(STATE_FILE);

    // Fresh start or resume.
    let (mut model, mut optimizer, mut state) = if state_path.exists() {
        let text = std::fs::read_to_string(&state_path).map_err(|e| Error::io(&state_path, e))?;
        let state: TrainState = serde_json::from_str(&text)
            .map_err(|e| Error::Model(format!("{}: {e}", state_path.display())))?;
        if state.config != *config || state.options != *options || state.atlas_count != atlas.len()
        {
            return Err(Error::Model(format!(
                "{} holds a run with other settings (model {:?}, options {:?}, atlas of {}); \
                 use another --out or the same settings to resume",
                out.display(),
                state.config,
                state.options,
                state.atlas_count
            )));
        }
        // The burnpack checkpoint keeps parameter ids, which key the optimizer state.
        let checkpoint = out.join(CHECKPOINT_FILE);
        let model = if checkpoint.exists() {
            ClipModel::new(config, &device)
                .try_load_file(&checkpoint)
                .map_err(|e| Error::Model(format!("cannot read {}: {e:?}", checkpoint.display())))?
        } else {
            load_model(out, &device)?.1
        };
        let optimizer = optimizer_config(options)
            .init()
            .load(out.join(OPTIMIZER_FILE))
            .map_err(|e| Error::Model(format!("cannot restore the optimizer state: {e:?}")))?;
        (model, optimizer, state)
    } else {
        device.seed(options.seed);
        let model = ClipModel::new(config, &device);
        let state = TrainState {
            config: config.clone(),
            options: options.clone(),
            atlas_count: atlas.len(),
            step: 0,
            elapsed_s: 0.0,
            loss_sum: 0.0,
            loss_count: 0,
        };
        // Fresh logs.
        let _ = std::fs::remove_file(out.join(LOG_JSONL));
        let _ = std::fs::remove_file(out.join(LOG_CSV));
        (model, optimizer_config(options).init(), state)
    };

    progress(TrainEvent::Start {
        step: state.step,
        total,
        graph_params: model.graph.num_params(),
        params: model.num_params(),
    });
    let started = Instant::now();
    let elapsed_before = state.elapsed_s;
    let mut order: Option<(usize, Vec<usize>)> = None;
    let mut last = None;
    let save = |model: &ClipModel,
                optimizer: &burn::optim::ModuleOptimizer,
                state: &TrainState|
     -> Result<()> {
        save_model(out, config, model)?;
        let checkpoint = out.join(CHECKPOINT_FILE);
        let tmp = out.join(format!("{CHECKPOINT_FILE}.tmp"));
        model
            .clone()
            .save_file(&tmp)
            .map_err(|e| Error::Model(format!("cannot write {}: {e:?}", tmp.display())))?;
        std::fs::rename(&tmp, &checkpoint).map_err(|e| Error::io(&checkpoint, e))?;
        let optimizer_path = out.join(OPTIMIZER_FILE);
        let tmp = out.join(format!("{OPTIMIZER_FILE}.tmp"));
        optimizer
            .save(&tmp)
            .map_err(|e| Error::Model(format!("cannot write {}: {e:?}", tmp.display())))?;
        std::fs::rename(&tmp, &optimizer_path).map_err(|e| Error::io(&optimizer_path, e))?;
        // The state file goes last: it names the step the files above belong to.
        write_atomic(
            &state_path,
            &serde_json::to_vec_pretty(state).expect("state serialises"),
        )
    };

    while state.step < total {
        if cancel.load(Ordering::Relaxed) {
            state.elapsed_s = elapsed_before + started.elapsed().as_secs_f64();
            save(&model, &optimizer, &state)?;
            progress(TrainEvent::Saved { step: state.step });
            return Ok(TrainSummary {
                steps: state.step,
                finished: false,
                last,
            });
        }
        let epoch = state.step / steps_per_epoch;
        let position = state.step % steps_per_epoch;
        if order.as_ref().is_none_or(|(e, _)| *e != epoch) {
            let mut shuffled = rows.clone();
            let mut rng = ChaCha8Rng::seed_from_u64(options.seed ^ (0xA5A5_0000 + epoch as u64));
            shuffled.shuffle(&mut rng);
            order = Some((epoch, shuffled));
        }
        let indices = &order.as_ref().expect("order set").1
            [position * options.batch..(position + 1) * options.batch];
        let batch = training_batch(atlas, indices, options.seed, state.step as u64, &device);
        let (loss, _, _) = batch_losses(&model, batch, options);
        let loss_value = f64::from(loss.clone().into_scalar::<f32>());
        if !loss_value.is_finite() {
            return Err(Error::Model(format!(
                "the loss became {loss_value} at step {}; lower --lr",
                state.step
            )));
        }
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let lr = learning_rate(options, state.step, total);
        model = optimizer.step(lr, model, grads);
        state.step += 1;
        state.loss_sum += loss_value;
        state.loss_count += 1;
        progress(TrainEvent::Step {
            step: state.step,
            loss: loss_value,
            learning_rate: lr,
        });

        let end_of_epoch = state.step % steps_per_epoch == 0;
        let periodic = options.validate_every > 0 && state.step % options.validate_every == 0;
        if (end_of_epoch || periodic) && !validation.is_empty() {
            state.elapsed_s = elapsed_before + started.elapsed().as_secs_f64();
            let mut record = validate(config, &model, atlas, &validation, options, &base_device);
            record.step = state.step;
            record.epoch = state.step as f64 / steps_per_epoch as f64;
            record.train_loss = state.loss_sum / state.loss_count.max(1) as f64;
            record.elapsed_s = state.elapsed_s;
            state.loss_sum = 0.0;
            state.loss_count = 0;
            append_log(out, &record)?;
            progress(TrainEvent::Validated(record.clone()));
            last = Some(record);
        }
        if state.step % options.checkpoint_every.max(1) == 0 || state.step == total {
            state.elapsed_s = elapsed_before + started.elapsed().as_secs_f64();
            save(&model, &optimizer, &state)?;
            progress(TrainEvent::Saved { step: state.step });
        }
    }
    Ok(TrainSummary {
        steps: state.step,
        finished: true,
        last,
    })
}

fn optimizer_config(options: &TrainOptions) -> AdamWConfig {
    AdamWConfig::new()
        .with_weight_decay(options.weight_decay as f32)
        .with_beta_1(0.9)
        .with_beta_2(0.999)
}

/// Validation losses and in-set recall, with augmentation fixed by the seed.
fn validate(
    config: &ModelConfig,
    model: &ClipModel,
    atlas: &Atlas,
    rows: &[usize],
    options: &TrainOptions,
    device: &Device,
) -> Validation {
    let inference = model.valid().to_device(device);
    let mut full_mechanism = 0.0;
    let mut partial_full = 0.0;
    let mut chunks = 0usize;
    let mut mechanisms = Vec::new();
    let mut fulls = Vec::new();
    let mut partials = Vec::new();
    for (k, chunk) in rows.chunks(options.batch).enumerate() {
        if chunk.len() < 2 {
            continue;
        }
        let batch = training_batch(atlas, chunk, options.seed ^ 0x5EED, k as u64, device);
        let m = l2_normalize(inference.graph.forward(&batch.graphs));
        let f = l2_normalize(inference.full.forward(batch.full));
        let p = l2_normalize(inference.partial.forward(batch.partial));
        // Losses over batches of the training size, comparable with the training loss (a
        // validation set smaller than one batch is scored as one smaller batch).
        if chunk.len() == options.batch || rows.len() < options.batch {
            full_mechanism += f64::from(
                clip_loss(f.clone(), m.clone(), options.temperature).into_scalar::<f32>(),
            );
            partial_full += f64::from(
                clip_loss(p.clone(), f.clone(), options.temperature).into_scalar::<f32>(),
            );
            chunks += 1;
        }
        mechanisms.extend(m.into_data().try_into_vec::<f32>().expect("f32"));
        fulls.extend(f.into_data().try_into_vec::<f32>().expect("f32"));
        partials.extend(p.into_data().try_into_vec::<f32>().expect("f32"));
    }
    let dim = config.embedding;
    let (full_1, full_10) = in_set_recall(&fulls, &mechanisms, dim);
    let (partial_1, partial_10) = in_set_recall(&partials, &mechanisms, dim);
    let n = chunks.max(1) as f64;
    Validation {
        step: 0,
        epoch: 0.0,
        train_loss: 0.0,
        clip_full_mechanism: full_mechanism / n,
        clip_partial_full: partial_full / n,
        recall_full_at_1: full_1,
        recall_full_at_10: full_10,
        recall_partial_at_1: partial_1,
        recall_partial_at_10: partial_10,
        elapsed_s: 0.0,
    }
}

/// Fraction of queries whose own row ranks first / in the top 10 among `keys`.
pub fn in_set_recall(queries: &[f32], keys: &[f32], dim: usize) -> (f64, f64) {
    let n = keys.len() / dim;
    if n == 0 {
        return (0.0, 0.0);
    }
    let mut at_1 = 0usize;
    let mut at_10 = 0usize;
    for i in 0..n {
        let q = &queries[i * dim..(i + 1) * dim];
        let dot = |j: usize| -> f32 {
            keys[j * dim..(j + 1) * dim]
                .iter()
                .zip(q)
                .map(|(a, b)| a * b)
                .sum()
        };
        let own = dot(i);
        let better = (0..n).filter(|&j| j != i && dot(j) > own).count();
        if better == 0 {
            at_1 += 1;
        }
        if better < 10 {
            at_10 += 1;
        }
    }
    (at_1 as f64 / n as f64, at_10 as f64 / n as f64)
}

fn append_log(out: &Path, record: &Validation) -> Result<()> {
    use std::io::Write;
    let jsonl = out.join(LOG_JSONL);
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jsonl)
        .map_err(|e| Error::io(&jsonl, e))?;
    writeln!(
        file,
        "{}",
        serde_json::to_string(record).expect("record serialises")
    )
    .map_err(|e| Error::io(&jsonl, e))?;
    let csv = out.join(LOG_CSV);
    let new = !csv.exists();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&csv)
        .map_err(|e| Error::io(&csv, e))?;
    if new {
        writeln!(
            file,
            "step,epoch,train_loss,clip_full_mechanism,clip_partial_full,recall_full_at_1,recall_full_at_10,recall_partial_at_1,recall_partial_at_10,elapsed_s"
        )
        .map_err(|e| Error::io(&csv, e))?;
    }
    writeln!(
        file,
        "{},{:.4},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{:.4},{:.1}",
        record.step,
        record.epoch,
        record.train_loss,
        record.clip_full_mechanism,
        record.clip_partial_full,
        record.recall_full_at_1,
        record.recall_full_at_10,
        record.recall_partial_at_1,
        record.recall_partial_at_10,
        record.elapsed_s
    )
    .map_err(|e| Error::io(&csv, e))
}
