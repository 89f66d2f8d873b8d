//! Generation end to end: every stored mechanism is valid, turns fully at 2000 steps, has no
//! redundant joint and matches its stored curve; results do not depend on the thread count;
//! an interrupted generation resumes to the same bytes.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

mod common;

use common::snapshot;
use linksmith_atlas::{Atlas, Error, GenerateOptions, Layout, Split, generate};
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};

fn options(count: usize) -> GenerateOptions {
    GenerateOptions {
        count,
        seed: 11,
        joints: 4..=20,
        chunks_per_shard: 1,
        ..GenerateOptions::default()
    }
}

fn run(dir: &Path, options: &GenerateOptions, threads: usize) -> linksmith_atlas::Result<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| generate(dir, options, &|_| {}, &AtomicBool::new(false)))
        .map(|_| ())
}

#[test]
fn every_mechanism_is_valid_turns_fully_and_matches_its_curve() {
    let dir = tempfile::tempdir().unwrap();
    let options = options(2500);
    run(dir.path(), &options, 2).unwrap();
    let atlas = Atlas::open(dir.path()).unwrap();
    atlas.verify().unwrap();
    assert_eq!(atlas.len(), 2500);
    assert!(atlas.shard_count() >= 3, "one chunk per shard");
    let angles = CrankAngles::linspace(0.0, std::f64::consts::TAU, 2000);
    let mut paths = Trajectories::default();
    let mut by_joints = std::collections::BTreeMap::new();
    for i in 0..atlas.len() {
        let m = atlas.try_mechanism(i).unwrap();
        let n = m.joint_count();
        assert_eq!(n, atlas.joint_count(i));
        assert!((4..=20).contains(&n));
        *by_joints.entry(n).or_insert(0u64) += 1;
        assert_eq!(m.crank().pivot, 0);
        assert_eq!(m.crank().tip, 1);
        assert_eq!(m.target(), n - 1);
        assert_eq!(m.spec().crank_angle_range, None);
        assert!(m.redundant_joints().is_empty(), "mechanism {i}");
        let linkage = Linkage::new(&m);
        let assembly = simulate(&linkage, m.positions(), &angles, &mut paths);
        assert!(assembly.is_full(), "mechanism {i} locks: {assembly:?}");
        // The stored curve is the normalised, resampled target path.
        let curve = atlas.curve(i);
        assert_eq!(curve.len(), 200);
        let frame = atlas.curve_frame(i);
        let points: Vec<[f64; 2]> = paths.points(n - 1)[..1999].to_vec();
        let resampled = linksmith_curve::resample(&points, 200, true);
        for (c, p) in curve.iter().zip(&resampled) {
            let x = frame.centroid[0] + frame.scale * f64::from(c[0]);
            let y = frame.centroid[1] + frame.scale * f64::from(c[1]);
            assert!(
                (x - p[0]).abs() < 1e-5 && (y - p[1]).abs() < 1e-5,
                "mechanism {i}"
            );
        }
        let mean = curve.iter().fold([0.0f64; 2], |a, c| {
            [a[0] + f64::from(c[0]), a[1] + f64::from(c[1])]
        });
        assert!(mean[0].abs() < 1e-3 && mean[1].abs() < 1e-3);
        let rms = (curve
            .iter()
            .map(|c| f64::from(c[0]).powi(2) + f64::from(c[1]).powi(2))
            .sum::<f64>()
            / 200.0)
            .sqrt();
        assert!((rms - 1.0).abs() < 1e-4);
        assert!(frame.scale >= options.min_size);
    }
    let stats = &atlas.manifest().statistics;
    assert_eq!(stats.counts_by_joints, by_joints);
    assert_eq!(stats.ground_joints.values().sum::<u64>(), 2500);
    let total = stats.generator_total();
    assert_eq!(total.accepted, 2500);
    assert!(total.acceptance_rate() > 0.1, "{total:?}");
    // Four-bars are in the atlas.
    assert!(by_joints.get(&4).copied().unwrap_or(0) > 0);
    // Split and test subset are deterministic and consistent.
    let subset = atlas.test_subset(10);
    assert!(subset.iter().all(|&i| atlas.split(i) == Split::Test));
    assert_eq!(subset, atlas.test_subset(10));
}

#[test]
fn same_atlas_whatever_the_thread_count() {
    let one = tempfile::tempdir().unwrap();
    let three = tempfile::tempdir().unwrap();
    let options = GenerateOptions {
        chunks_per_shard: 2,
        ..options(2100)
    };
    run(one.path(), &options, 1).unwrap();
    run(three.path(), &options, 3).unwrap();
    let a = snapshot(one.path());
    let b = snapshot(three.path());
    assert_eq!(a.len(), b.len());
    for ((na, ba), (nb, bb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        assert!(ba == bb, "{na} differs between 1 and 3 threads");
    }
}

#[test]
fn an_interrupted_generation_resumes_to_the_same_bytes() {
    // The full layout rebuilds the duplicate filter from stored curves, the compact one
    // from stored hashes.
    for layout in Layout::ALL {
        let options = GenerateOptions {
            layout,
            ..options(2500)
        };
        let whole = tempfile::tempdir().unwrap();
        run(whole.path(), &options, 2).unwrap();

        let parts = tempfile::tempdir().unwrap();
        let dir = parts.path().join("atlas");
        let cancel = AtomicBool::new(false);
        let reports = std::sync::atomic::AtomicUsize::new(0);
        let progress = |_| {
            // Stop after the second window.
            if reports.fetch_add(1, Ordering::SeqCst) == 1 {
                cancel.store(true, Ordering::SeqCst);
            }
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let error = pool
            .install(|| generate(&dir, &options, &progress, &cancel))
            .unwrap_err();
        assert!(matches!(error, Error::Cancelled { .. }), "{error}");
        assert!(error.to_string().contains("run the same command again"));
        let open_error = Atlas::open(&dir).unwrap_err();
        assert!(
            matches!(open_error, Error::Incomplete { .. }),
            "{open_error}"
        );
        assert!(open_error.to_string().contains("resume"));

        // Other options do not resume it.
        let other = GenerateOptions {
            seed: 12,
            ..options.clone()
        };
        let mismatch = generate(&dir, &other, &|_| {}, &AtomicBool::new(false)).unwrap_err();
        assert!(
            matches!(mismatch, Error::ResumeMismatch { .. }),
            "{mismatch}"
        );
        assert!(mismatch.to_string().contains("seed"), "{mismatch}");
        // Nor does the other layout.
        let other = GenerateOptions {
            layout: Layout::ALL.into_iter().find(|l| *l != layout).unwrap(),
            ..options.clone()
        };
        let mismatch = generate(&dir, &other, &|_| {}, &AtomicBool::new(false)).unwrap_err();
        assert!(mismatch.to_string().contains("layout"), "{mismatch}");

        let summary = generate(&dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
        assert!(summary.resumed > 0);
        assert_eq!(snapshot(whole.path()), snapshot(&dir));

        // A finished atlas is not overwritten.
        let again = generate(&dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap_err();
        assert!(matches!(again, Error::OutputExists { .. }), "{again}");
    }
}

#[test]
fn options_are_validated() {
    let bad = GenerateOptions {
        joints: 3..=20,
        ..options(10)
    };
    let dir = tempfile::tempdir().unwrap();
    let error = generate(dir.path(), &bad, &|_| {}, &AtomicBool::new(false)).unwrap_err();
    assert!(error.to_string().contains("4..20"), "{error}");
}

#[test]
fn four_bars_only_run_out_of_distinct_curves_with_a_clear_error() {
    // A 4-joint mechanism's target rides on the rocker: its path is a circular arc, a
    // one-parameter family, so duplicate removal soon rejects everything.
    let options = GenerateOptions {
        joints: 4..=4,
        ..options(100_000)
    };
    let dir = tempfile::tempdir().unwrap();
    let error = generate(dir.path(), &options, &|_| {}, &AtomicBool::new(false)).unwrap_err();
    assert!(matches!(error, Error::Exhausted { .. }), "{error}");
    assert!(error.to_string().contains("near-duplicates"), "{error}");
    // Without duplicate removal four-bars are fine.
    let options = GenerateOptions {
        deduplicate: false,
        ..options.clone()
    };
    let dir = tempfile::tempdir().unwrap();
    let small = GenerateOptions {
        count: 300,
        ..options
    };
    generate(dir.path(), &small, &|_| {}, &AtomicBool::new(false)).unwrap();
    assert_eq!(Atlas::open(dir.path()).unwrap().len(), 300);
}

/// Regression: four generations of one directory at once left a manifest beside truncated
/// shards. With the directory lock one builds, the others wait and find its atlas complete.
#[test]
fn concurrent_generations_of_one_directory_do_not_interleave() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("shared");
    let opts = options(600);
    let outcomes: Vec<Result<_, Error>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|_| scope.spawn(|| generate(&dir, &opts, &|_| {}, &AtomicBool::new(false))))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let built = outcomes.iter().filter(|o| o.is_ok()).count();
    assert_eq!(built, 1, "{outcomes:?}");
    for outcome in &outcomes {
        if let Err(error) = outcome {
            assert!(matches!(error, Error::OutputExists { .. }), "{error}");
        }
    }
    let atlas = Atlas::open(&dir).unwrap();
    assert_eq!(atlas.len(), 600);
    atlas.verify().unwrap();
}
