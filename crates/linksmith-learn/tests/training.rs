//! Training, checkpoints and the learned retriever end to end on a small generated atlas.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use linksmith_atlas::{Atlas, GenerateOptions, generate};
use linksmith_learn::index::{IndexOptions, IndexSource, build_index};
use linksmith_learn::train::{TrainEvent, TrainOptions, train, training_rows};
use linksmith_learn::{Arch, Encoder, IndexDtype, LearnedRetriever, ModelConfig};
use linksmith_retrieve::{Query, Retriever};

fn tiny_config(arch: Arch) -> ModelConfig {
    ModelConfig {
        arch,
        hidden: 32,
        layers: 2,
        heads: 2,
        curve_width: 32,
        embedding: 32,
    }
}

fn atlas(dir: &Path, count: usize) -> Atlas {
    let options = GenerateOptions {
        count,
        seed: 3,
        joints: 5..=9,
        ..GenerateOptions::default()
    };
    generate(dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    Atlas::open(dir).unwrap()
}

fn options(batch: usize, epochs: usize) -> TrainOptions {
    TrainOptions {
        epochs,
        batch,
        learning_rate: 3e-3,
        warmup_steps: 5,
        validation_rows: 0,
        checkpoint_every: 1_000_000,
        ..TrainOptions::default()
    }
}

#[test]
fn loss_is_finite_and_falls_over_50_steps() {
    let dir = tempfile::tempdir().unwrap();
    let atlas = atlas(&dir.path().join("atlas"), 1700);
    let losses = std::sync::Mutex::new(Vec::new());
    let progress = |event: TrainEvent| {
        if let TrainEvent::Step { loss, .. } = event {
            losses.lock().unwrap().push(loss);
        }
    };
    let opts = TrainOptions {
        train_rows: Some(32 * 50),
        ..options(32, 1)
    };
    let summary = train(
        &atlas,
        &dir.path().join("model"),
        &tiny_config(Arch::Ghop),
        &opts,
        &progress,
        &AtomicBool::new(false),
    )
    .unwrap();
    assert!(summary.finished);
    let losses = losses.into_inner().unwrap();
    assert_eq!(losses.len(), 50);
    assert!(losses.iter().all(|l| l.is_finite()));
    let first: f64 = losses[..5].iter().sum::<f64>() / 5.0;
    let last: f64 = losses[45..].iter().sum::<f64>() / 5.0;
    assert!(last < 0.85 * first, "loss {first} -> {last}");
}

#[test]
fn tiny_model_retrieves_its_training_curves_and_checkpoints_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let atlas = atlas(&dir.path().join("atlas"), 128);
    let model_dir = dir.path().join("model");
    let config = tiny_config(Arch::Ghop);
    train(
        &atlas,
        &model_dir,
        &config,
        &options(32, 250),
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap();

    // Round trip: the saved model embeds exactly like a reload of it.
    let encoder = Encoder::load(&model_dir).unwrap();
    let again = Encoder::load(&model_dir).unwrap();
    let rows: Vec<usize> = (0..20).collect();
    assert_eq!(
        encoder.embed_mechanisms(&atlas, &rows),
        again.embed_mechanisms(&atlas, &rows)
    );
    let weights = std::fs::read(model_dir.join("model.safetensors")).unwrap();
    let config_json = std::fs::read(model_dir.join("config.json")).unwrap();
    let from_bytes = Encoder::from_bytes(&config_json, &weights).unwrap();
    assert_eq!(
        encoder.embed_mechanisms(&atlas, &rows),
        from_bytes.embed_mechanisms(&atlas, &rows)
    );

    // Recall of its own training curves through the whole retrieval path.
    let fingerprint = linksmith_learn::checkpoint::fingerprint_bytes(&weights);
    let index_dir = dir.path().join("index");
    build_index(
        &atlas,
        &encoder,
        &fingerprint,
        &index_dir,
        IndexOptions {
            dtype: IndexDtype::F32,
            source: IndexSource::Mechanism,
        },
        None,
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let retriever =
        LearnedRetriever::open(encoder, &fingerprint, &atlas, Some(&index_dir)).unwrap();
    let train_rows = training_rows(&atlas, None);
    let mut found = 0;
    for &index in &train_rows {
        // The curve rotated and scaled, as a user would draw it.
        let (s, c) = 1.1f64.sin_cos();
        let curve: Vec<[f64; 2]> = atlas
            .curve(index)
            .iter()
            .map(|p| {
                let (x, y) = (f64::from(p[0]), f64::from(p[1]));
                [3.0 * (c * x - s * y), 3.0 * (s * x + c * y)]
            })
            .collect();
        let query = Query {
            curve: curve.clone(),
            target: curve,
            closed: true,
            max_joints: None,
            min_joints: None,
            allow_mirror: false,
            exclude_test_split: false,
        };
        let hits = retriever.retrieve(&atlas, &query, 10).unwrap();
        if hits.iter().any(|h| h.atlas_index == index) {
            found += 1;
        }
    }
    let recall = found as f64 / train_rows.len() as f64;
    assert!(recall > 0.9, "recall@10 {recall}");
}

#[test]
fn an_interrupted_run_resumes_where_it_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let atlas = atlas(&dir.path().join("atlas"), 400);
    let config = tiny_config(Arch::Gin);
    let opts = TrainOptions {
        checkpoint_every: 4,
        ..options(32, 2)
    };
    let straight = dir.path().join("straight");
    train(
        &atlas,
        &straight,
        &config,
        &opts,
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap();

    let resumed = dir.path().join("resumed");
    let cancel = AtomicBool::new(false);
    let stop_at_7 = |event: TrainEvent| {
        if let TrainEvent::Step { step: 7, .. } = event {
            cancel.store(true, Ordering::Relaxed);
        }
    };
    let first = train(&atlas, &resumed, &config, &opts, &stop_at_7, &cancel).unwrap();
    assert!(!first.finished);
    assert_eq!(first.steps, 7);
    let second = train(
        &atlas,
        &resumed,
        &config,
        &opts,
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    assert!(second.finished);

    let rows: Vec<usize> = (0..30).collect();
    let a = Encoder::load(&straight)
        .unwrap()
        .embed_mechanisms(&atlas, &rows);
    let b = Encoder::load(&resumed)
        .unwrap()
        .embed_mechanisms(&atlas, &rows);
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "resumed run differs by {worst}");

    // Other settings in the same directory are refused, not mixed in.
    let other = TrainOptions {
        batch: 16,
        ..opts.clone()
    };
    let error = train(
        &atlas,
        &resumed,
        &config,
        &other,
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("other settings"), "{error}");
}

#[test]
fn matched_baselines_have_at_least_the_ghop_parameter_count() {
    let device = linksmith_learn::cpu_device();
    let ghop = ModelConfig::default();
    let count = |c: &ModelConfig| {
        use burn::module::Module;
        linksmith_learn::model::GraphEncoder::new(c, &device).num_params()
    };
    let target = count(&ghop);
    for arch in [Arch::Gcn, Arch::Gin] {
        let matched = ghop.matched(arch, &device);
        let n = count(&matched);
        assert!(
            n >= target && (n as f64) < 1.15 * target as f64,
            "{arch}: {n} vs {target}"
        );
    }
}
