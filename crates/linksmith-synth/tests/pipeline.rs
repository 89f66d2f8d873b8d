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
        None,
        &small_options(),
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap()
}

/// Synthesis on the test atlas with `options`.
fn synthesize_with(
    target: &Target,
    options: &SynthesisOptions,
) -> linksmith_synth::Result<linksmith_synth::SynthesisResult> {
    synthesize(
        target,
        atlas(),
        &ExactRetriever::default(),
        None,
        options,
        &|_| {},
        &AtomicBool::new(false),
    )
}

/// A small schedule without buildability limits (so that a known atlas mechanism, however
/// sprawling, is found again).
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
        min_transmission_deg: 0.0,
        max_extent: None,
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
    // A good fit is not refined again, nor looked for deeper.
    assert_eq!(result.counts.retried, 0, "{:?}", result.counts);
    assert_eq!(result.counts.widened, 0, "{:?}", result.counts);
    assert_eq!(result.counts.restarted, 0, "{:?}", result.counts);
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

/// A retriever that misses the shape: the exact search's order turned around, so that the
/// worst-matching curves of the atlas come first.
struct WorstFirst(ExactRetriever);

impl linksmith_retrieve::Retriever for WorstFirst {
    fn name(&self) -> &str {
        "worst-first"
    }

    fn retrieve(
        &self,
        atlas: &Atlas,
        query: &linksmith_retrieve::Query,
        count: usize,
    ) -> linksmith_retrieve::Result<Vec<linksmith_retrieve::Candidate>> {
        let mut all = self.0.retrieve(atlas, query, atlas.len())?;
        all.reverse();
        all.truncate(count);
        Ok(all)
    }
}

/// Where the first retriever's candidates fit only poorly, the second retriever's are
/// refined too and answer the target; where they fit, the second one is never asked.
#[test]
fn a_retrieval_that_misses_the_shape_is_answered_by_the_second_opinion() {
    let index = 17;
    let mut points = traced(index, 0.0, TAU, 3001, moved());
    points.pop();
    let target = Target::new("known", points, None, 7).unwrap();
    // Too few iterations to pull a poor start onto the target: what a run gets from its
    // candidates is then mostly what retrieval gave it.
    let options = SynthesisOptions {
        stage1_iterations: 1,
        stage2_iterations: 3,
        ..small_options()
    };
    let exact = ExactRetriever::default();
    let with = |first: &dyn linksmith_retrieve::Retriever,
                second: Option<&dyn linksmith_retrieve::Retriever>| {
        synthesize(
            &target,
            atlas(),
            first,
            second,
            &options,
            &|_| {},
            &AtomicBool::new(false),
        )
        .unwrap()
    };
    let misled = WorstFirst(ExactRetriever::default());
    let alone = with(&misled, None);
    assert_eq!(alone.counts.second_opinion, 0, "{:?}", alone.counts);
    assert!(alone.solutions.iter().all(|s| s.atlas_index != index));

    let helped = with(&misled, Some(&exact));
    let counts = &helped.counts;
    assert!(counts.second_opinion > 0, "{counts:?}");
    let best = &helped.solutions[0];
    assert_eq!(best.atlas_index, index);
    assert!(best.cd_normalized < 5e-3, "CD {}", best.cd_normalized);
    // Every later pass together, from the misleading candidates, got nowhere near.
    let unhelped = alone
        .solutions
        .first()
        .map_or(f64::INFINITY, |s| s.cd_normalized);
    assert!(unhelped > 0.1, "{unhelped}");
    // Answered: none of the later passes ran.
    assert_eq!(
        (
            counts.rescued,
            counts.retried,
            counts.widened,
            counts.restarted
        ),
        (0, 0, 0, 0),
        "{counts:?}"
    );
    // The two lists share no candidate: every retrieved index counted once.
    assert_eq!(counts.retrieved, 2 * options.retrieve, "{counts:?}");
    // The second list's stage 2 is twice as wide as the first's.
    assert_eq!(counts.stage2, 3 * options.keep, "{counts:?}");
    assert_no_locking(&helped);

    // A first retrieval that fits leaves the second retriever unasked and the result as it
    // was.
    let plain = with(&exact, None);
    let offered = with(&exact, Some(&misled));
    assert_eq!(offered.counts.second_opinion, 0, "{:?}", offered.counts);
    assert_eq!(offered.counts.retrieved, plain.counts.retrieved);
    assert_eq!(
        offered.solutions[0].cd_normalized,
        plain.solutions[0].cd_normalized
    );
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

/// Regression: open strokes were ranked by registering their there-and-back loop onto each
/// candidate's whole loop, so a mechanism that traces the stroke over part of its turn
/// (what most atlas mechanisms can offer an open target) ranked far down. Registered onto
/// the sub-arc it fits, the mechanism the stroke was cut from is found again, exactly.
#[test]
fn an_open_stroke_cut_from_an_atlas_path_finds_that_mechanism() {
    // Most of the turn, so that the stroke is more than the shortest sub-arc tried (a
    // quarter of the loop's length).
    let index = 40;
    let points = traced(index, 0.5, 4.5, 150, moved());
    let target = Target::new("stroke", points, Some(false), 7).unwrap();
    // Every atlas entry goes to the re-ranking.
    let options = SynthesisOptions {
        retrieve: atlas().len(),
        ..small_options()
    };
    let result = synthesize_with(&target, &options).unwrap();
    assert_eq!(result.candidates[0].atlas_index, index);
    // Mean squared distance in the stroke's unit-RMS frame: only the length grid's
    // resolution is left (about 0.1 % of the stroke's size).
    assert!(
        result.candidates[0].residual < 1e-4,
        "{}",
        result.candidates[0].residual
    );
    let best = &result.solutions[0];
    assert_eq!(best.atlas_index, index);
    assert!(best.od_normalized < 1e-4, "OD {}", best.od_normalized);
}

/// Regression: a straight stroke fits a short, nearly straight piece of almost any loop, so
/// sub-arc registration ranked first the starts that draw it with a crank turned a few
/// degrees on a mechanism a hundred times larger, and under the default limits nothing was
/// left (a straight line got no solution). Sub-arcs are now at least a quarter of the loop
/// and the stroke is also registered as its there-and-back loop.
#[test]
fn a_straight_stroke_has_a_solution_within_the_default_limits() {
    let points: Vec<[f64; 2]> = (0..100).map(|i| [3.0, 10.0 + 0.4 * i as f64]).collect();
    let target = Target::new("line", points, Some(false), 7).unwrap();
    let defaults = SynthesisOptions::default();
    let options = SynthesisOptions {
        retrieve: atlas().len(),
        rerank: 40,
        min_transmission_deg: defaults.min_transmission_deg,
        max_extent: defaults.max_extent,
        ..small_options()
    };
    let result = synthesize_with(&target, &options).unwrap();
    let best = &result.solutions[0];
    assert!(best.extent_ratio <= defaults.max_extent.unwrap());
    let [a, b] = best.mechanism.crank_angle_range();
    assert!(b - a > 0.1, "crank range [{a}, {b}]");
    assert!(best.od_normalized < 0.05, "OD {}", best.od_normalized);
}

/// A straight stroke from the whole test atlas with two candidates per list, under
/// `max_extent` and a 10-degree transmission limit.
fn straight_stroke_within(max_extent: f64) -> linksmith_synth::SynthesisResult {
    let points: Vec<[f64; 2]> = (0..100).map(|i| [3.0, 10.0 + 0.4 * i as f64]).collect();
    let target = Target::new("line", points, Some(false), 7).unwrap();
    let options = SynthesisOptions {
        retrieve: atlas().len(),
        rerank: 2,
        keep: 2,
        max_extent: Some(max_extent),
        min_transmission_deg: 10.0,
        ..small_options()
    };
    synthesize_with(&target, &options).unwrap()
}

/// Regression: `fast` found nothing for the letter I. A straight stroke fits a flat stretch
/// of almost any loop, mostly of large mechanisms: when every re-ranked candidate sprawls
/// beyond the extent limit, the reserve's compact candidates are refined and answer it.
#[test]
fn a_stroke_whose_best_fits_all_sprawl_is_answered_from_the_reserve() {
    let result = straight_stroke_within(2.0);
    assert_eq!(result.counts.rescued, 2, "{:?}", result.counts);
    assert_eq!(result.counts.stage1, 4, "{:?}", result.counts);
    let best = &result.solutions[0];
    assert!(best.extent_ratio <= 2.0, "extent {}", best.extent_ratio);
    assert!(best.min_transmission_deg >= 10.0);
}

/// The same straight stroke with a looser extent limit: one candidate of the first list now
/// passes, but pulled in from its sprawl it fits the line poorly (CD 1.8 of the stroke's RMS
/// radius). A poor fit sends the reserve through refinement too; its compact candidates fit.
#[test]
fn a_poor_fit_from_the_first_list_is_improved_from_the_reserve() {
    let result = straight_stroke_within(4.0);
    assert_eq!(result.counts.rescued, 2, "{:?}", result.counts);
    let best = &result.solutions[0];
    assert!(best.cd_normalized < 0.02, "CD {}", best.cd_normalized);
    assert!(best.extent_ratio <= 4.0, "extent {}", best.extent_ratio);
}

/// A target that nothing in the small atlas fits (a five-pointed star traced as one
/// loop) leaves a poor best fit after the first list: the same list is refined once more
/// from moved starts, then a wider retrieval's candidates not refined yet, then the closest
/// candidates from further moved starts, and every solution returned still turns.
#[test]
fn a_poor_best_fit_is_retried_then_looked_for_deeper() {
    let star: Vec<[f64; 2]> = (0..400)
        .map(|i| {
            let t = TAU * i as f64 / 400.0;
            let r = 1.0 + 0.6 * (5.0 * t).cos();
            [r * t.cos(), r * t.sin()]
        })
        .collect();
    let target = Target::new("star", star, Some(true), 7).unwrap();
    let result = run(&target);
    assert!(
        result.solutions[0].cd_normalized > 0.1,
        "the small atlas fits the star: {}",
        result.solutions[0].cd_normalized
    );
    let counts = &result.counts;
    assert!(
        counts.retried > 0 && counts.retried < counts.stage1,
        "{counts:?}"
    );
    // The wider look asks for three times `retrieve` (60) and skips the 20 refined, so
    // it re-ranks fresh candidates into a list as long as the first.
    assert_eq!(counts.widened, small_options().rerank, "{counts:?}");
    // Still poor after the wider look: the closest candidates (at most 3) are refined
    // from further moved starts, 6 each while the fit stays poor.
    assert!(
        counts.restarted > 0 && counts.restarted <= 3 * 6,
        "{counts:?}"
    );
    assert_eq!(
        counts.stage1,
        2 * counts.retried + counts.rescued + counts.widened + counts.restarted,
        "the first list, its retry, the rescue, the wider list and the restarts: {counts:?}"
    );
    assert_no_locking(&result);
}

/// Successive halving keeps `finalists` candidates to the end of stage 2: fewer cost fewer
/// evaluations, and the best start, refined to the end either way, is still found.
#[test]
fn fewer_finalists_spend_fewer_stage_two_evaluations() {
    let target = Target::new("known", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    let options = |finalists| SynthesisOptions {
        keep: 8,
        stage2_iterations: 60,
        finalists,
        ..small_options()
    };
    let all = synthesize_with(&target, &options(Some(8))).unwrap();
    let two = synthesize_with(&target, &options(Some(2))).unwrap();
    assert_eq!(all.counts.stage2, 8);
    assert_eq!(two.counts.stage2, 8);
    assert_cheaper_and_as_good(&two, &all);
}

/// `cheaper` spent fewer stage-2 evaluations than `dearer`, and both found the known
/// mechanism.
fn assert_cheaper_and_as_good(
    cheaper: &linksmith_synth::SynthesisResult,
    dearer: &linksmith_synth::SynthesisResult,
) {
    assert!(
        cheaper.counts.stage2_evaluations < dearer.counts.stage2_evaluations,
        "{} against {}",
        cheaper.counts.stage2_evaluations,
        dearer.counts.stage2_evaluations
    );
    for result in [cheaper, dearer] {
        assert!(
            result.solutions[0].od_normalized < 1e-3,
            "{:?}",
            result.counts
        );
    }
}

/// The round shares move stage 2's iterations between its rounds: with most of them in the
/// first round, when every candidate still runs, the same budget costs more evaluations
/// than with most of them in the last, when only the finalists do.
#[test]
fn round_shares_move_iterations_to_the_finalists() {
    let target = Target::new("known", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    let options = |stage2_round_shares| SynthesisOptions {
        keep: 8,
        stage2_iterations: 60,
        finalists: Some(2),
        stage2_round_shares,
        ..small_options()
    };
    let early = synthesize_with(&target, &options([0.6, 0.2])).unwrap();
    let late = synthesize_with(&target, &options([0.1, 0.1])).unwrap();
    assert_cheaper_and_as_good(&late, &early);
}

#[test]
fn when_every_candidate_is_refused_the_error_says_how_close_they_came() {
    let target = Target::new(
        "impossible",
        traced(7, 0.0, TAU, 120, moved()),
        Some(true),
        7,
    )
    .unwrap();
    // Contradictory limits (links far longer than the largest extent allows), so that no
    // candidate can pass, not even an early anytime form of one (a four-bar that sketches
    // the target with 75-degree dyads inside its box did).
    let options = SynthesisOptions {
        min_transmission_deg: 60.0,
        max_extent: Some(1.0),
        min_link: Some(1e4),
        ..small_options()
    };
    let error = synthesize_with(&target, &options).unwrap_err().to_string();
    assert!(
        error.contains("below the smallest transmission angle"),
        "{error}"
    );
    assert!(
        error.contains("degrees from collinear (--min-transmission is 60)"),
        "{error}"
    );
    assert!(error.contains("relax these limits"), "{error}");
}

/// Regression: re-ranking thousands of candidates took seconds without a cancellation
/// check (a web job abandoned by its watchers kept running); a cancelled re-ranking must end
/// as `Cancelled`, not as "no candidates".
#[test]
fn a_cancel_during_retrieval_ends_the_run_as_cancelled() {
    let target = Target::new("known", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    for front in [false, true] {
        let cancel = AtomicBool::new(false);
        let stages = std::sync::Mutex::new(Vec::new());
        let progress = |event: linksmith_synth::Event| {
            if let linksmith_synth::Event::Stage { name, .. } = event {
                stages.lock().unwrap().push(name);
                cancel.store(true, std::sync::atomic::Ordering::SeqCst);
            }
        };
        let options = SynthesisOptions {
            retrieve: 2000,
            rerank: 500,
            front,
            ..small_options()
        };
        let error = synthesize(
            &target,
            atlas(),
            &ExactRetriever::default(),
            None,
            &options,
            &progress,
            &cancel,
        )
        .unwrap_err();
        assert!(
            matches!(error, linksmith_synth::Error::Cancelled),
            "{error}"
        );
        assert_eq!(*stages.lock().unwrap(), ["retrieval"]);
    }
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

/// Dense independent check of a returned mechanism: it assembles at `steps` angles of its
/// range; returns its smallest folded transmission angle (degrees) and its extent (box
/// diagonal of every joint over the motion).
fn dense_check(m: &linksmith_mech::Mechanism, steps: usize) -> (f64, f64) {
    let [a, b] = m.crank_angle_range();
    let linkage = Linkage::new(m);
    let mut paths = Trajectories::default();
    let assembly = simulate(
        &linkage,
        m.positions(),
        &CrankAngles::linspace(a, b, steps),
        &mut paths,
    );
    assert!(assembly.is_full(), "locks at {steps} angles: {assembly:?}");
    let mut worst: f64 = 90.0;
    for [k, i, j] in linkage.dyads() {
        for t in 0..steps {
            let (pk, pi, pj) = (paths.point(k, t), paths.point(i, t), paths.point(j, t));
            let (u, v) = (
                [pi[0] - pk[0], pi[1] - pk[1]],
                [pj[0] - pk[0], pj[1] - pk[1]],
            );
            let c = (u[0] * v[0] + u[1] * v[1]) / (u[0].hypot(u[1]) * v[0].hypot(v[1]));
            worst = worst.min(c.abs().min(1.0).acos().to_degrees());
        }
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for joint in 0..m.joint_count() {
        for p in paths.points(joint) {
            for d in 0..2 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
    }
    (worst, (hi[0] - lo[0]).hypot(hi[1] - lo[1]))
}

fn box_diagonal(points: &[[f64; 2]]) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    (hi[0] - lo[0]).hypot(hi[1] - lo[1])
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 6, ..Default::default() })]

    /// Whatever the target, no returned solution (nor front entry) breaks the largest
    /// extent or the smallest transmission angle, checked by dense re-simulation.
    #[test]
    fn limits_are_never_broken(
        index in 0usize..3000,
        closed in proptest::bool::ANY,
        limit in 2.0f64..6.0,
        angle in 0.0f64..TAU,
    ) {
        let transform = Similarity { translation: [3.0, 1.0], scale: 7.0, angle, mirrored: false };
        let points = if closed {
            let mut p = traced(index, 0.0, TAU, 201, transform);
            p.pop();
            p
        } else {
            traced(index, 0.3, 2.9, 150, transform)
        };
        let target = Target::new("prop", points, Some(closed), 7).unwrap();
        let options = SynthesisOptions {
            min_transmission_deg: 12.0,
            max_extent: Some(limit),
            front: true,
            ..small_options()
        };
        let result = synthesize_with(&target, &options);
        // Refusing every candidate is an allowed answer; returning a broken one is not.
        if let Ok(result) = result {
            let diagonal = box_diagonal(&target.raw);
            for s in result.solutions.iter().chain(&result.front) {
                let (transmission, extent) = dense_check(&s.mechanism, 20_000);
                proptest::prop_assert!(extent <= limit * diagonal * (1.0 + 1e-9),
                    "extent {} > {limit}", extent / diagonal);
                proptest::prop_assert!(s.extent_ratio <= limit);
                proptest::prop_assert!(transmission >= 12.0 - 1e-6, "transmission {transmission}");
                proptest::prop_assert!(s.min_transmission_deg <= transmission + 1e-9);
            }
        }
    }
}

#[test]
fn front_has_the_best_solution_of_each_joint_count() {
    let target = Target::new("front", traced(23, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    let options = SynthesisOptions {
        front: true,
        min_transmission_deg: 5.0,
        max_extent: Some(8.0),
        ..small_options()
    };
    let result = synthesize_with(&target, &options).unwrap();
    let joints: Vec<usize> = result.front.iter().map(|s| s.joints()).collect();
    assert!(joints.len() >= 3, "front {joints:?}");
    assert!(joints.windows(2).all(|w| w[0] < w[1]), "front {joints:?}");
    // The best solution overall is also the best of its class.
    let best = &result.solutions[0];
    let same = result
        .front
        .iter()
        .find(|s| s.joints() == best.joints())
        .unwrap();
    assert_eq!(same.mechanism, best.mechanism);
    for s in &result.front {
        let (transmission, extent) = dense_check(&s.mechanism, 20_000);
        assert!(transmission >= 5.0 - 1e-6);
        assert!(extent <= 8.0 * box_diagonal(&target.raw) * (1.0 + 1e-9));
    }
}

#[test]
fn ground_box_and_shortest_link_hold() {
    let target = Target::new("box", traced(9, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    // A box around the target's lower half, in the target's units.
    let (lo, hi) = target.raw.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
    let ground_box = [
        lo[0] - 2.0 * w,
        lo[1] - 2.0 * h,
        hi[0] + 2.0 * w,
        0.5 * (lo[1] + hi[1]),
    ];
    let min_link = 0.15 * target.scale;
    let options = SynthesisOptions {
        ground_box: Some(ground_box),
        min_link: Some(min_link),
        units: Some("mm".into()),
        ..small_options()
    };
    let result = synthesize_with(&target, &options).unwrap();
    for s in &result.solutions {
        let m = &s.mechanism;
        assert_eq!(m.units(), Some("mm"));
        for (j, p) in m.positions().iter().enumerate() {
            if m.ground()[j] {
                assert!(
                    ground_box[0] <= p[0] && p[0] <= ground_box[2],
                    "pivot {j} at {p:?}"
                );
                assert!(
                    ground_box[1] <= p[1] && p[1] <= ground_box[3],
                    "pivot {j} at {p:?}"
                );
            }
        }
        for &[a, b] in m.edges() {
            let (p, q) = (m.positions()[a], m.positions()[b]);
            assert!((q[0] - p[0]).hypot(q[1] - p[1]) >= min_link);
        }
        assert!(s.min_link_length >= min_link);
    }
}

#[test]
fn out_of_range_options_are_refused_before_any_work() {
    let target = Target::new("x", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    for (options, needle) in [
        (
            SynthesisOptions {
                min_transmission_deg: 75.0,
                ..small_options()
            },
            "min_transmission",
        ),
        (
            SynthesisOptions {
                max_extent: Some(0.5),
                ..small_options()
            },
            "max_extent",
        ),
        (
            SynthesisOptions {
                ground_box: Some([1.0, 0.0, 0.0, 1.0]),
                ..small_options()
            },
            "ground_box",
        ),
        (
            SynthesisOptions {
                min_link: Some(-1.0),
                ..small_options()
            },
            "min_link",
        ),
        (
            SynthesisOptions {
                stage2_steps: usize::MAX,
                ..small_options()
            },
            "stage2_steps",
        ),
        (
            SynthesisOptions {
                units: Some("m m".into()),
                ..small_options()
            },
            "units",
        ),
        (
            SynthesisOptions {
                finalists: Some(0),
                ..small_options()
            },
            "finalists",
        ),
        (
            SynthesisOptions {
                stage2_round_shares: [0.0, 0.3],
                ..small_options()
            },
            "stage2_round_shares",
        ),
        (
            SynthesisOptions {
                stage2_round_shares: [0.6, 0.4],
                ..small_options()
            },
            "stage2_round_shares",
        ),
        (
            SynthesisOptions {
                stage2_round_shares: [f64::NAN, 0.1],
                ..small_options()
            },
            "stage2_round_shares",
        ),
    ] {
        let error = synthesize_with(&target, &options).unwrap_err().to_string();
        assert!(error.contains(needle), "{error}");
    }
}

/// The anytime results: each `Best` event is a verified solution (it turns through its range
/// and keeps the limits), better ranked than the one before, and the run returns it or a
/// better one.
#[test]
fn anytime_results_are_verified_better_each_time_and_kept() {
    let target = Target::new("known", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    let bests = std::sync::Mutex::new(Vec::new());
    let progress = |event: linksmith_synth::Event| {
        if let linksmith_synth::Event::Best {
            solution,
            elapsed_s,
        } = event
        {
            bests.lock().unwrap().push((*solution, elapsed_s));
        }
    };
    let options = small_options();
    let result = synthesize(
        &target,
        atlas(),
        &ExactRetriever::default(),
        None,
        &options,
        &progress,
        &AtomicBool::new(false),
    )
    .unwrap();
    let bests = bests.into_inner().unwrap();
    assert!(!bests.is_empty(), "no anytime result");
    for pair in bests.windows(2) {
        assert!(
            pair[1].0.rank < pair[0].0.rank,
            "an anytime result got worse"
        );
        assert!(pair[1].1 >= pair[0].1);
    }
    let last = &bests.last().unwrap().0;
    assert!(result.solutions[0].rank <= last.rank);
    let only_solutions = linksmith_synth::SynthesisResult {
        solutions: bests.iter().map(|(s, _)| s.clone()).collect(),
        ..result.clone()
    };
    assert_no_locking(&only_solutions);
}

/// With a time limit far below what the schedule needs, the run stops refining at the limit
/// and still returns verified solutions; a limit that ends even stage 1 does too.
#[test]
fn a_time_limit_stops_refinement_and_returns_the_best_found() {
    let target = Target::new("known", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    for limit in [0.3, 1e-4] {
        let options = SynthesisOptions {
            stage2_iterations: 1_000_000,
            time_limit_s: Some(limit),
            ..small_options()
        };
        let result = synthesize_with(&target, &options).unwrap();
        assert!(!result.solutions.is_empty());
        // The final check and the retrieval are not cut; a loaded machine needs slack.
        assert!(
            result.timings.total_s < limit + 20.0,
            "{limit} s limit, {} s run",
            result.timings.total_s
        );
        let iterations = result.solutions[0].history.len();
        assert!(
            iterations < 100_000,
            "{iterations} iterations under a {limit} s limit"
        );
        assert_no_locking(&result);
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e9] {
        let options = SynthesisOptions {
            time_limit_s: Some(bad),
            ..small_options()
        };
        let error = synthesize_with(&target, &options).unwrap_err();
        assert!(
            matches!(
                error,
                linksmith_synth::Error::Options {
                    option: "time_limit",
                    ..
                }
            ),
            "{bad}: {error}"
        );
    }
}

/// Every preset the front ends offer resolves and validates, and the three effort levels do
/// increasing amounts of refinement work.
#[test]
fn presets_resolve_and_order_their_effort() {
    for (name, _) in SynthesisOptions::PRESETS {
        SynthesisOptions::preset(name).unwrap().validate().unwrap();
    }
    assert_eq!(SynthesisOptions::PRESETS[0].0, "default");
    let work = |name: &str| {
        let o = SynthesisOptions::preset(name).unwrap();
        (o.retrieve, o.keep * o.stage2_iterations * o.stage2_steps)
    };
    let (fast, default, thorough) = (work("fast"), work("default"), work("thorough"));
    assert!(fast.0 < default.0 && default.0 < thorough.0);
    assert!(fast.1 < default.1 && default.1 < thorough.1);
    assert!(SynthesisOptions::preset("quick").is_none());
}

/// Other seeds move each start by a similarity, which keeps its traced shape: a seeded run
/// is as good as the seed-0 run within a modest factor.
#[test]
fn seeded_runs_are_about_as_good_as_seed_zero() {
    let target = Target::new("known", traced(5, 0.0, TAU, 200, moved()), Some(true), 7).unwrap();
    let plain = run(&target);
    for seed in [1, 2, 3] {
        let seeded = synthesize_with(
            &target,
            &SynthesisOptions {
                seed,
                ..small_options()
            },
        )
        .unwrap();
        assert!(
            seeded.solutions[0].od_normalized <= 4.0 * plain.solutions[0].od_normalized + 1e-4,
            "seed {seed}: OD {} against {}",
            seeded.solutions[0].od_normalized,
            plain.solutions[0].od_normalized
        );
    }
}
