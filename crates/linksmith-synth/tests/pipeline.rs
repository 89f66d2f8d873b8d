//! End-to-end synthesis on a small generated atlas.

use std::f64::consts::TAU;
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;

use linksmith_atlas::{Atlas, GenerateOptions, generate};
use linksmith_curve::Similarity;
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_retrieve::ExactRetriever;
use linksmith_synth::{SynthesisOptions, Target, synthesize};

fn atlas() -> &'static Atlas {
    static ATLAS: OnceLock<(tempfile::TempDir, Atlas)> = OnceLock::new();
    &ATLAS
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("atlas");
            let options = GenerateOptions {
                count: 3000,
                seed: 11,
                joints: 4..=10,
                chunks_per_shard: 2,
                ..Default::default()
            };
            generate(&path, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
            let atlas = Atlas::open(&path).unwrap();
            (dir, atlas)
        })
        .1
}

/// Synthesis on the test atlas with [`small_options`].
fn run(target: &Target) -> linksmith_synth::SynthesisResult {
    synthesize(
        target,
        atlas(),
        &ExactRetriever::default(),
        &small_options(),
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap()
}

fn small_options() -> SynthesisOptions {
    SynthesisOptions {
        retrieve: 60,
        rerank: 20,
        stage1_iterations: 5,
        stage1_steps: 600,
        keep: 5,
        stage2_iterations: 40,
        stage2_steps: 2000,
        solutions: 3,
        ..Default::default()
    }
}

/// The path of atlas mechanism `index` over crank angles `[start, end]`, moved by a
/// similarity transform (as a user's target would be: other place, size and orientation).
fn traced(
    index: usize,
    start: f64,
    end: f64,
    points: usize,
    transform: Similarity,
) -> Vec<[f64; 2]> {
    let mechanism = atlas().mechanism(index);
    let angles = CrankAngles::linspace(start, end, points);
    let mut paths = Trajectories::default();
    assert!(
        simulate(
            &Linkage::new(&mechanism),
            mechanism.positions(),
            &angles,
            &mut paths
        )
        .is_full()
    );
    transform.apply_all(&paths.points(mechanism.target()))
}

fn moved() -> Similarity {
    Similarity {
        translation: [12.0, -3.0],
        scale: 40.0,
        angle: 0.7,
        mirrored: false,
    }
}

fn assert_no_locking(result: &linksmith_synth::SynthesisResult) {
    for solution in &result.solutions {
        let m = &solution.mechanism;
        let [a, b] = m.crank_angle_range();
        let mut paths = Trajectories::default();
        let assembly = simulate(
            &Linkage::new(m),
            m.positions(),
            &CrankAngles::linspace(a, b, 2000),
            &mut paths,
        );
        assert!(
            assembly.is_full(),
            "a returned solution locks: {assembly:?}"
        );
    }
}

#[test]
fn a_known_atlas_path_is_recovered() {
    let index = 17;
    let mut points = traced(index, 0.0, TAU, 3001, moved());
    points.pop(); // the last point repeats the first
    let target = Target::new("known", points, None, 7).unwrap();
    assert!(target.closed);
    let result = run(&target);
    let best = &result.solutions[0];
    eprintln!(
        "{:?}",
        result
            .solutions
            .iter()
            .map(|s| (
                s.atlas_index,
                s.cd_normalized,
                s.od_normalized,
                s.history.first().copied(),
                s.history.get(5).copied(),
                s.history.last().copied(),
                s.history.len()
            ))
            .collect::<Vec<_>>()
    );
    assert_eq!(best.atlas_index, index);
    // The reported CD (the independent checker's: 1000 vs 1000 resampled points) has a
    // floor of about half the point spacing; against the polyline it is essentially zero.
    assert!(best.cd_normalized < 5e-3, "CD {}", best.cd_normalized);
    assert!(best.od_normalized < 1e-4, "OD {}", best.od_normalized);
    let m = &best.mechanism;
    let mut paths = Trajectories::default();
    simulate(
        &Linkage::new(m),
        m.positions(),
        &CrankAngles::linspace(0.0, TAU, 2000),
        &mut paths,
    );
    let path = paths.points(m.target());
    let polyline_cd =
        linksmith_synth::objective::polyline_chamfer(&target.raw, &path, 1, true, 0.0, None);
    assert!(
        polyline_cd < 1e-3 * target.scale,
        "polyline CD {polyline_cd}"
    );
    assert_no_locking(&result);
}

#[test]
fn an_open_stroke_is_matched_with_a_crank_range() {
    let index = 40;
    let points = traced(index, 0.5, 2.6, 150, moved());
    let target = Target::new("stroke", points, Some(false), 7).unwrap();
    let result = run(&target);
    let best = &result.solutions[0];
    let [a, b] = best.mechanism.crank_angle_range();
    assert!(b > a && b - a < TAU, "range [{a}, {b}]");
    assert!(best.cd_normalized < 0.02, "CD {}", best.cd_normalized);
    assert_no_locking(&result);
}

#[test]
fn refinement_decreases_the_objective() {
    let target = Target::new(
        "ellipse",
        (0..120)
            .map(|k| {
                let t = TAU * k as f64 / 120.0;
                [3.0 * t.cos() + 0.4 * (2.0 * t).sin(), 1.2 * t.sin()]
            })
            .collect(),
        Some(true),
        7,
    )
    .unwrap();
    let result = run(&target);
    for solution in &result.solutions {
        let history = &solution.history;
        assert!(history.len() > 2);
        for pair in history.windows(2) {
            assert!(pair[1] <= pair[0], "objective rose: {history:?}");
        }
        assert!(history.last().unwrap() < &history[0], "{history:?}");
    }
    assert_no_locking(&result);
}

#[test]
fn same_result_whatever_the_thread_count() {
    let target = Target::new("known", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run(&target))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.solutions.len(), two.solutions.len());
    for (a, b) in one.solutions.iter().zip(&two.solutions) {
        assert_eq!(a.mechanism, b.mechanism);
        assert_eq!(a.cd, b.cd);
    }
}

#[test]
fn bad_targets_are_refused() {
    let error =
        |points: Vec<[f64; 2]>| Target::new("bad", points, None, 7).unwrap_err().to_string();
    assert!(error(vec![[1.0, 1.0]]).contains("bad"));
    assert!(error(vec![[1.0, 1.0]; 10]).contains("bad"));
    assert!(error(vec![[0.0, 0.0], [1.0, f64::NAN], [2.0, 0.0], [3.0, 1.0]]).contains("bad"));
}
