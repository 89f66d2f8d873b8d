//! The facade end to end on a small generated atlas: a design job with and without
//! layering, its versioned JSON, progress events, options refused before any work.

use std::sync::atomic::AtomicBool;
use std::sync::{Mutex, OnceLock};

use linksmith_app::retrievers::{Mode, Retrievers};
use linksmith_app::{DesignOptions, JSON_SCHEMA, Progress, design};
use linksmith_atlas::{Atlas, GenerateOptions, generate};
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_synth::{SynthesisOptions, Target};

fn atlas() -> &'static Atlas {
    static ATLAS: OnceLock<(tempfile::TempDir, Atlas)> = OnceLock::new();
    &ATLAS
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("atlas");
            let options = GenerateOptions {
                count: 1500,
                seed: 5,
                joints: 5..=8,
                chunks_per_shard: 2,
                ..Default::default()
            };
            generate(&path, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
            (dir, Atlas::open(&path).unwrap())
        })
        .1
}

/// The closed path of atlas mechanism `index`, moved and scaled as a user's curve would be.
fn target(index: usize) -> Target {
    let mechanism = atlas().mechanism(index);
    let mut paths = Trajectories::default();
    let angles = CrankAngles::linspace(0.0, std::f64::consts::TAU, 201);
    assert!(
        simulate(
            &Linkage::new(&mechanism),
            mechanism.positions(),
            &angles,
            &mut paths
        )
        .is_full()
    );
    let mut points: Vec<[f64; 2]> = paths
        .points(mechanism.target())
        .into_iter()
        .map(|[x, y]| [30.0 * x + 4.0, 30.0 * y - 2.0])
        .collect();
    points.pop();
    Target::new("known", points, Some(true), 7).unwrap()
}

fn small() -> SynthesisOptions {
    SynthesisOptions {
        retrieve: 40,
        rerank: 12,
        stage1_iterations: 4,
        keep: 4,
        stage2_iterations: 20,
        solutions: 2,
        max_extent: None,
        min_transmission_deg: 0.0,
        ..Default::default()
    }
}

fn exact() -> Retrievers {
    Retrievers::new(Mode::Exact, None, None, false)
}

#[test]
fn a_design_job_reports_progress_and_prints_versioned_json() {
    let events = Mutex::new(Vec::new());
    let options = DesignOptions {
        synthesis: small(),
        ..DesignOptions::default()
    };
    let found = design(
        &target(3),
        atlas(),
        &exact(),
        &options,
        &|event| events.lock().unwrap().push(event),
        &AtomicBool::new(false),
    )
    .unwrap();
    assert!(!found.result.solutions.is_empty());
    assert!(found.result.solutions[0].od_normalized < 0.05);
    let mut stages: Vec<String> = events
        .lock()
        .unwrap()
        .iter()
        .filter_map(|e| match e {
            Progress::Stage { name, .. } => Some(name.clone()),
            _ => None,
        })
        .collect();
    // Stage 2 restarts its bar for each of its rounds.
    stages.dedup();
    assert_eq!(stages, ["retrieval", "stage 1", "stage 2", "check"]);
    // The live view's events: the candidates refinement starts from (in the target's
    // units, so near the target's points), the best objective falling within each stage,
    // and the final check's count.
    let events = events.lock().unwrap();
    let (target_curve, candidates) = events
        .iter()
        .find_map(|e| match e {
            Progress::Candidates { target, candidates } => Some((target, candidates)),
            _ => None,
        })
        .expect("a candidates event");
    assert!(!candidates.is_empty() && candidates.len() <= 12);
    assert_eq!(
        candidates[0].atlas_index,
        found.result.candidates[0].atlas_index
    );
    // Moved onto the target: the best candidate's centroid lies inside the target's box.
    let n = candidates[0].traced.len() as f64;
    let centroid = candidates[0]
        .traced
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    for axis in 0..2 {
        let (lo, hi) = target_curve
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                (lo.min(p[axis]), hi.max(p[axis]))
            });
        assert!(lo < centroid[axis] && centroid[axis] < hi, "{centroid:?}");
    }
    let mut objective = Vec::new();
    let mut stage = String::new();
    for event in events.iter() {
        match event {
            Progress::Stage { name, .. } => {
                stage = name.clone();
                objective.push(Vec::new());
            }
            Progress::Value { name, value } if name == "best objective" => {
                objective.last_mut().unwrap().push((stage.clone(), *value))
            }
            _ => {}
        }
    }
    assert!(objective.iter().flatten().any(|(s, _)| s == "stage 2"));
    for run in &objective {
        assert!(run.windows(2).all(|w| w[1].1 < w[0].1), "{run:?}");
    }
    assert!(events.iter().any(|e| matches!(
        e,
        Progress::Verified { checked, verified } if *checked >= *verified && *verified == found.result.counts.verified
    )));
    drop(events);

    let json = serde_json::to_value(found.to_json()).unwrap();
    assert_eq!(json["schema"], JSON_SCHEMA);
    assert_eq!(json["retriever"], "exact");
    assert_eq!(json["target"], "known");
    for key in [
        "solutions",
        "timings",
        "counts",
        "options",
        "atlas",
        "closed",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    let first = &json["solutions"][0];
    assert!(first["mechanism"]["positions"].is_array());
    assert_eq!(first["cd"], found.result.solutions[0].cd);
    assert!(first.get("layers").is_none(), "layers only with layering");
}

#[test]
fn with_layering_every_solution_comes_with_its_layers() {
    let options = DesignOptions {
        synthesis: small(),
        manufacturable: true,
        max_layers: None,
    };
    let found = design(
        &target(8),
        atlas(),
        &exact(),
        &options,
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let layers = found.layers.as_ref().expect("layerings");
    assert_eq!(layers.len(), found.result.solutions.len());
    assert!(found.layering_checked.unwrap() >= layers.len());
    let json = serde_json::to_value(found.to_json()).unwrap();
    assert_eq!(json["solutions"][0]["layers"], layers[0].layering.layers);
}

#[test]
fn bad_options_are_refused_before_any_work() {
    let calls = Mutex::new(0);
    for options in [
        DesignOptions {
            max_layers: Some(0),
            ..DesignOptions::default()
        },
        DesignOptions {
            synthesis: SynthesisOptions {
                min_transmission_deg: 75.0,
                ..SynthesisOptions::default()
            },
            ..DesignOptions::default()
        },
    ] {
        let error = design(
            &target(3),
            atlas(),
            &exact(),
            &options,
            &|_| *calls.lock().unwrap() += 1,
            &AtomicBool::new(false),
        )
        .unwrap_err()
        .to_string();
        assert!(
            error.contains("max_layers") || error.contains("min_transmission"),
            "{error}"
        );
    }
    assert_eq!(*calls.lock().unwrap(), 0, "no progress before validation");
}

#[test]
fn a_cancelled_job_stops_with_an_error() {
    let options = DesignOptions {
        synthesis: small(),
        ..DesignOptions::default()
    };
    let result = design(
        &target(3),
        atlas(),
        &exact(),
        &options,
        &|_| {},
        &AtomicBool::new(true),
    );
    assert!(result.is_err());
}

/// Regression: a flipped byte in a shard made synthesis panic or silently return other
/// solutions; the facade verifies checksums when it opens an atlas.
#[test]
fn a_damaged_atlas_is_refused_with_the_file_named() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("atlas");
    let options = GenerateOptions {
        count: 300,
        seed: 3,
        joints: 5..=7,
        ..Default::default()
    };
    generate(&dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    let quiet = |_: Progress| {};
    let cancel = AtomicBool::new(false);
    linksmith_app::atlas::open_or_build_default_atlas(Some(&dir), 0, &quiet, &cancel).unwrap();
    let shard = std::fs::read_dir(dir.join("shards"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    for file in ["positions.npy", "joints.npy"] {
        let path = shard.join(file);
        let original = std::fs::read(&path).unwrap();
        let mut damaged = original.clone();
        let last = damaged.len() - 1;
        damaged[last] ^= 0x40;
        std::fs::write(&path, &damaged).unwrap();
        let error =
            linksmith_app::atlas::open_or_build_default_atlas(Some(&dir), 0, &quiet, &cancel)
                .unwrap_err();
        let text = format!("{error:#}");
        assert!(text.contains(file), "{text}");
        std::fs::write(&path, &original).unwrap();
    }
}

/// Regression: several runs on an open target with no embedding index yet: one built it and
/// the others fell back to the exact retriever (or failed on a half-written file). With the
/// index directory's lock they wait for the build and all use the learned retriever.
#[test]
fn concurrent_runs_build_the_missing_index_once_and_all_use_it() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("atlas");
    let options = GenerateOptions {
        count: 400,
        seed: 9,
        joints: 5..=7,
        ..Default::default()
    };
    generate(&dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    let atlas = Atlas::open(&dir).unwrap();
    let notes = Mutex::new(Vec::new());
    let names: Vec<String> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..3)
            .map(|_| {
                scope.spawn(|| {
                    let retrievers = Retrievers::new(Mode::Auto, None, None, true);
                    let record = |event: Progress| {
                        if let Progress::Note(note) = event {
                            notes.lock().unwrap().push(note);
                        }
                    };
                    retrievers
                        .for_target(&atlas, false, &record, &AtomicBool::new(false))
                        .unwrap()
                        .name()
                        .to_string()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(
        names,
        ["learned", "learned", "learned"],
        "{:?}",
        notes.lock().unwrap()
    );
    let builds = notes
        .lock()
        .unwrap()
        .iter()
        .filter(|n| n.starts_with("building the embedding index"))
        .count();
    assert_eq!(builds, 1, "{:?}", notes.lock().unwrap());
}
