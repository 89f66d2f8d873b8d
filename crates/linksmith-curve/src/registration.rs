//! Registration: the similarity transform (translation, scale, rotation, optional
//! reflection) that best aligns a target curve onto a traced curve under ordered
//! correspondence.
//!
//! For a fixed correspondence (`shift`, `reversed`, see [`crate::metrics`]) the best rotation
//! and scale is closed-form complex least squares: with centred points as complex numbers
//! `u_i` (target, conjugated when mirrored) and `v_j` (traced), `c = sum conj(u_i) v'_{i+s} /
//! sum |u_i|^2`, `scale = |c|`, `angle = arg c`, and the residual is
//! `(|v|^2 - |sum conj(u_i) v'_{i+s}|^2 / |u|^2) / N`. The correlations for all shifts come
//! from one FFT, so the exact optimum over all shifts, directions, rotations and scales
//! (and mirror images, when allowed) costs `O(N log N)`.
//!
//! [`register_sub_arc`] registers an open stroke onto the best part of a closed path: the
//! same closed form per window, every window start of one length from one FFT, the length
//! searched as in [`crate::best_sub_arc`].
//!
//! [`register_grid_search`] keeps the reference's method, a grid of rotations after
//! normalising both curves, as a test oracle.

use serde::Serialize;

use crate::error::{Error, Result};
use crate::metrics::{
    OrderedDistancePlan, SubArcOptions, check_sub_arc_inputs, loop_window, ordered_distance,
    ordered_distance_open, score_windows_similarity, search_lengths,
};
use crate::preprocess::{Similarity, centroid, rms_radius};

/// What [`register`] may search over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegistrationOptions {
    /// Closed curves: search all cyclic shifts. Open: ends matched (`shift = 0`).
    pub closed: bool,
    /// Also try the mirror image of the target. Default false.
    pub allow_mirror: bool,
}

impl Default for RegistrationOptions {
    fn default() -> Self {
        Self {
            closed: true,
            allow_mirror: false,
        }
    }
}

/// The best alignment of a target onto a traced curve.
///
/// Apply convention: `p' = scale * R(angle) * M * p + translation`, `M` mirroring y
/// (`(x, y) -> (x, -y)`) when `mirrored`. The aligned target point `p'_i` is matched with
/// traced point `b'[(i + shift) mod N]`, where `b' = b`, or `b'[j] = b[N-1-j]` when
/// `reversed`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Registration {
    /// Added last.
    pub translation: [f64; 2],
    /// Uniform scale.
    pub scale: f64,
    /// Rotation in radians, counter-clockwise, in `(-pi, pi]`.
    pub angle: f64,
    /// Whether the target is mirrored (y negated) first.
    pub mirrored: bool,
    /// Cyclic shift of the correspondence (0 for open curves).
    pub shift: usize,
    /// Whether the traced curve is traversed backwards.
    pub reversed: bool,
    /// Mean squared distance between aligned target points and their matches, in the traced
    /// curve's units (the raw ordered distance after alignment; times `2 * pi` for OD).
    pub residual: f64,
}

impl Registration {
    /// The transform as a [`Similarity`].
    pub fn transform(&self) -> Similarity {
        Similarity {
            translation: self.translation,
            scale: self.scale,
            angle: self.angle,
            mirrored: self.mirrored,
        }
    }

    /// Maps a target point into the traced curve's frame.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        self.transform().apply(p)
    }

    /// Maps every target point into the traced curve's frame.
    pub fn apply_all(&self, points: &[[f64; 2]]) -> Vec<[f64; 2]> {
        self.transform().apply_all(points)
    }

    /// The inverse transform (traced frame to target frame).
    pub fn inverse(&self) -> Similarity {
        self.transform().inverse()
    }
}

fn check_inputs(target: &[[f64; 2]], traced: &[[f64; 2]]) -> Result<()> {
    if target.len() != traced.len() {
        return Err(Error::LengthMismatch {
            operation: "registration",
            left: target.len(),
            right: traced.len(),
        });
    }
    if rms_radius(target) <= 0.0 || rms_radius(traced) <= 0.0 {
        return Err(Error::InvalidArgument {
            name: "curve size",
            value: format!(
                "{} (target), {} (traced)",
                rms_radius(target),
                rms_radius(traced)
            ),
            reason: "registration needs two curves of positive size",
        });
    }
    Ok(())
}

/// The exact optimal registration of `target` onto `traced` (equal point counts) over all
/// correspondences allowed by `options`, rotations and scales; see the module docs.
pub fn register(
    target: &[[f64; 2]],
    traced: &[[f64; 2]],
    options: RegistrationOptions,
) -> Result<Registration> {
    check_inputs(target, traced)?;
    let mut plan = OrderedDistancePlan::new(target.len())?;
    register_with_plan(&mut plan, target, traced, options)
}

/// [`register`] reusing a plan of the right size.
pub fn register_with_plan(
    plan: &mut OrderedDistancePlan,
    target: &[[f64; 2]],
    traced: &[[f64; 2]],
    options: RegistrationOptions,
) -> Result<Registration> {
    check_inputs(target, traced)?;
    if plan.len() != target.len() {
        return Err(Error::LengthMismatch {
            operation: "this registration plan",
            left: target.len(),
            right: plan.len(),
        });
    }
    let n = target.len();
    let ca = centroid(target);
    let cb = centroid(traced);
    let eu: f64 = target
        .iter()
        .map(|p| (p[0] - ca[0]).powi(2) + (p[1] - ca[1]).powi(2))
        .sum();
    // (|corr|^2 to maximise, corr re, corr im, shift, reversed, mirrored)
    let mut best: Option<(f64, f64, f64, usize, bool, bool)> = None;
    let mirrors: &[bool] = if options.allow_mirror {
        &[false, true]
    } else {
        &[false]
    };
    if options.closed {
        plan.load(target, ca, traced, cb);
    }
    for &mirrored in mirrors {
        for reversed in [false, true] {
            if options.closed {
                plan.correlate(reversed, mirrored);
                for (s, c) in plan.correlation.iter().enumerate() {
                    let score = c.norm_sqr();
                    if best.is_none_or(|b| score > b.0) {
                        best = Some((score, c.re, c.im, s, reversed, mirrored));
                    }
                }
            } else {
                // Ends matched: only shift 0, computed directly.
                let (mut re, mut im) = (0.0, 0.0);
                for i in 0..n {
                    let p = target[i];
                    let (ux, uy) = (p[0] - ca[0], p[1] - ca[1]);
                    let uy = if mirrored { -uy } else { uy };
                    let q = traced[if reversed { n - 1 - i } else { i }];
                    let (vx, vy) = (q[0] - cb[0], q[1] - cb[1]);
                    // conj(u) v
                    re += ux * vx + uy * vy;
                    im += ux * vy - uy * vx;
                }
                let score = re * re + im * im;
                if best.is_none_or(|b| score > b.0) {
                    best = Some((score, re, im, 0, reversed, mirrored));
                }
            }
        }
    }
    let Some((_, re, im, shift, reversed, mirrored)) = best else {
        unreachable!("at least one correspondence is scored")
    };
    let (cre, cim) = (re / eu, im / eu);
    let scale = cre.hypot(cim);
    let angle = cim.atan2(cre);
    let linear = Similarity {
        translation: [0.0, 0.0],
        scale,
        angle,
        mirrored,
    };
    let moved = linear.apply(ca);
    let mut registration = Registration {
        translation: [cb[0] - moved[0], cb[1] - moved[1]],
        scale,
        angle,
        mirrored,
        shift,
        reversed,
        residual: 0.0,
    };
    registration.residual = residual(&registration, target, traced);
    Ok(registration)
}

/// An open target registered onto the sub-arc of a closed path that it fits best.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SubArcRegistration {
    /// Maps the target onto the sub-arc, ends matched (`target[i]` onto `points[i]`); its
    /// residual is in the path's units.
    pub registration: Registration,
    /// Arc-length position (fraction of the loop from `path[0]`, in the path's direction) of
    /// the sub-arc point matched with `target[0]`.
    pub start_fraction: f64,
    /// Length of the sub-arc as a fraction of the loop.
    pub length_fraction: f64,
    /// The searched length (one of the options' fractions or of their refinements) that
    /// won; [`Self::length_fraction`] is the sub-arc's length in whole loop samples.
    pub searched_fraction: f64,
    /// Whether the sub-arc runs against the path's direction.
    pub reversed: bool,
    /// Mean squared distance after the fit in the *target's* units
    /// (`registration.residual / scale^2`): comparable between paths and sub-arcs of any size.
    pub residual: f64,
    /// The sub-arc's points, `points[i]` matched with `target[i]`.
    pub points: Vec<[f64; 2]>,
}

/// The best registration of the open `target` (equidistant points) onto any sub-arc of the
/// closed `path` whose length is one of `options`' fractions of the loop (refined around the
/// best), over rotations, scales, translations, both directions and, with `allow_mirror`,
/// the mirror image. Sub-arcs are ranked by the residual in the target's units, so a short
/// arc is not preferred just because it is small.
pub fn register_sub_arc(
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    options: &SubArcOptions,
    allow_mirror: bool,
) -> Result<SubArcRegistration> {
    register_sub_arc_with(
        &mut crate::correlation::FftEngine::new(),
        target,
        path,
        options,
        allow_mirror,
    )
}

/// [`register_sub_arc`] with an engine whose FFT plans carry over from call to call (keep
/// one per thread when registering many paths: planning computes every twiddle factor).
pub fn register_sub_arc_with(
    engine: &mut crate::correlation::FftEngine,
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    options: &SubArcOptions,
    allow_mirror: bool,
) -> Result<SubArcRegistration> {
    let m = target.len();
    check_sub_arc_inputs(m, path.len(), options)?;
    if rms_radius(target) <= 0.0 || rms_radius(path) <= 0.0 {
        return Err(Error::InvalidArgument {
            name: "curve size",
            value: format!(
                "{} (target), {} (path)",
                rms_radius(target),
                rms_radius(path)
            ),
            reason: "registration needs two curves of positive size",
        });
    }
    let mirrors: &[bool] = if allow_mirror {
        &[false, true]
    } else {
        &[false]
    };
    let (k, s, reversed, searched_fraction) = search_lengths(m, options, |k| {
        let (residual, s, reversed, _) = score_windows_similarity(engine, target, path, k, mirrors);
        (residual, s, reversed)
    });
    let (points, start_index) = loop_window(path, k, s, reversed, m);
    let registration = register(
        target,
        &points,
        RegistrationOptions {
            closed: false,
            allow_mirror,
        },
    )?;
    Ok(SubArcRegistration {
        residual: registration.residual / (registration.scale * registration.scale),
        registration,
        start_fraction: start_index as f64 / k as f64,
        length_fraction: (m - 1) as f64 / k as f64,
        searched_fraction,
        reversed,
        points,
    })
}

/// Mean squared distance between the aligned target and the traced curve under the
/// registration's correspondence.
pub fn residual(registration: &Registration, target: &[[f64; 2]], traced: &[[f64; 2]]) -> f64 {
    let n = target.len().min(traced.len());
    if n == 0 {
        return f64::NAN;
    }
    let t = registration.transform();
    let sum: f64 = (0..n)
        .map(|i| {
            let p = t.apply(target[i]);
            let k = (i + registration.shift) % n;
            let q = traced[if registration.reversed { n - 1 - k } else { k }];
            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
        })
        .sum();
    sum / n as f64
}

/// The reference's method, kept as a test oracle: centre both curves and scale them to unit
/// RMS radius, rotate the target by each of `angles` equally spaced angles `2 pi k / angles`
/// (and its mirror image too when allowed), and keep the rotation with the smallest ordered
/// distance (all shifts for closed curves, ends matched for open). The result maps the target
/// onto the traced curve with `scale = rms(traced) / rms(target)`.
pub fn register_grid_search(
    target: &[[f64; 2]],
    traced: &[[f64; 2]],
    angles: usize,
    options: RegistrationOptions,
) -> Result<Registration> {
    check_inputs(target, traced)?;
    if angles == 0 {
        return Err(Error::InvalidArgument {
            name: "angles",
            value: "0".into(),
            reason: "the grid needs at least one angle",
        });
    }
    let (ca, cb) = (centroid(target), centroid(traced));
    let (ra, rb) = (rms_radius(target), rms_radius(traced));
    let mirrors: &[bool] = if options.allow_mirror {
        &[false, true]
    } else {
        &[false]
    };
    let mut best: Option<Registration> = None;
    for &mirrored in mirrors {
        for k in 0..angles {
            let angle = 2.0 * std::f64::consts::PI * k as f64 / angles as f64;
            let linear = Similarity {
                translation: [0.0, 0.0],
                scale: rb / ra,
                angle,
                mirrored,
            };
            let moved = linear.apply(ca);
            let transform = Similarity {
                translation: [cb[0] - moved[0], cb[1] - moved[1]],
                ..linear
            };
            let aligned = transform.apply_all(target);
            let od = if options.closed {
                ordered_distance(&aligned, traced)?
            } else {
                ordered_distance_open(&aligned, traced)?
            };
            if best.is_none_or(|b| od.raw < b.residual) {
                best = Some(Registration {
                    translation: transform.translation,
                    scale: transform.scale,
                    angle,
                    mirrored,
                    shift: od.shift,
                    reversed: od.reversed,
                    residual: od.raw,
                });
            }
        }
    }
    best.ok_or_else(|| unreachable!("at least one angle is scored"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::{ellipse, resample};

    fn shape() -> Vec<[f64; 2]> {
        // An asymmetric closed curve.
        let raw: Vec<[f64; 2]> = (0..200)
            .map(|i| {
                let t = 2.0 * std::f64::consts::PI * i as f64 / 200.0;
                [
                    t.cos() + 0.3 * (2.0 * t).cos(),
                    0.6 * t.sin() + 0.2 * (3.0 * t).sin() + 0.15 * (2.0 * t).cos(),
                ]
            })
            .collect();
        resample(&raw, 120, true)
    }

    #[test]
    fn recovers_a_known_transform() {
        let a = shape();
        let truth = Similarity {
            translation: [3.0, -1.0],
            scale: 2.5,
            angle: 1.1,
            mirrored: false,
        };
        let moved = truth.apply_all(&a);
        // b[j] = moved[(j + 17) % n], reversed.
        let n = a.len();
        let mut b: Vec<[f64; 2]> = (0..n).map(|j| moved[(j + n - 17) % n]).collect();
        b.reverse();
        let r = register(&a, &b, RegistrationOptions::default()).unwrap();
        assert!(r.residual < 1e-20, "{r:?}");
        assert!((r.scale - 2.5).abs() < 1e-12 && (r.angle - 1.1).abs() < 1e-12);
        assert!((r.translation[0] - 3.0).abs() < 1e-12);
        assert!(r.reversed);
        let back = r.inverse().apply(r.apply([0.4, 0.7]));
        assert!((back[0] - 0.4).abs() < 1e-12 && (back[1] - 0.7).abs() < 1e-12);
    }

    #[test]
    fn mirror_is_found_only_when_allowed() {
        let a = shape();
        let truth = Similarity {
            translation: [0.5, 0.5],
            scale: 0.7,
            angle: -0.4,
            mirrored: true,
        };
        let b = truth.apply_all(&a);
        let plain = register(&a, &b, RegistrationOptions::default()).unwrap();
        let mirror = register(
            &a,
            &b,
            RegistrationOptions {
                closed: true,
                allow_mirror: true,
            },
        )
        .unwrap();
        assert!(mirror.mirrored && mirror.residual < 1e-20, "{mirror:?}");
        assert!((mirror.angle + 0.4).abs() < 1e-12);
        assert!(plain.residual > 1e-3);
    }

    #[test]
    fn open_registration_matches_ends() {
        let a: Vec<[f64; 2]> = ellipse(200, 2.0, 1.0)[..80].to_vec();
        let truth = Similarity {
            translation: [1.0, 2.0],
            scale: 3.0,
            angle: 2.0,
            mirrored: false,
        };
        let mut b = truth.apply_all(&a);
        b.reverse();
        let options = RegistrationOptions {
            closed: false,
            allow_mirror: false,
        };
        let r = register(&a, &b, options).unwrap();
        assert!(r.residual < 1e-20 && r.reversed && r.shift == 0, "{r:?}");
        let grid = register_grid_search(&a, &b, 100, options).unwrap();
        assert!(r.residual <= grid.residual + 1e-15);
    }

    #[test]
    fn rejects_bad_input() {
        let a = shape();
        assert!(register(&a, &a[..10], RegistrationOptions::default()).is_err());
        let dot = vec![[1.0, 1.0]; a.len()];
        assert!(register(&dot, &a, RegistrationOptions::default()).is_err());
    }

    #[test]
    fn sub_arc_registration_recovers_a_moved_part_of_the_path() {
        let path = resample(&shape(), 300, true);
        let arc = crate::preprocess::partial(&path, 0.3, 0.45, true).unwrap();
        let arc = resample(&arc, 120, false);
        // The target is the arc moved by a known similarity (mirrored too): registering it
        // must find the inverse, with a residual near zero.
        let moved = Similarity {
            translation: [3.0, -1.0],
            scale: 2.5,
            angle: 0.7,
            mirrored: true,
        };
        let target = moved.apply_all(&arc);
        let found = register_sub_arc(&target, &path, &SubArcOptions::default(), true).unwrap();
        assert!(found.residual < 1e-4, "residual {}", found.residual);
        assert!((found.length_fraction - 0.45).abs() < 0.01, "{found:?}");
        assert!((found.start_fraction - 0.3).abs() < 0.01, "{found:?}");
        let back = moved.inverse();
        let r = found.registration;
        assert!((r.scale - back.scale).abs() < 1e-2 * back.scale, "{r:?}");
        assert!(r.mirrored);
        for (p, q) in target.iter().zip(&arc) {
            let p = r.transform().apply(*p);
            assert!((p[0] - q[0]).hypot(p[1] - q[1]) < 0.02);
        }
        // Without mirroring the best fit is worse.
        let plain = register_sub_arc(&target, &path, &SubArcOptions::default(), false).unwrap();
        assert!(plain.residual > 100.0 * found.residual.max(1e-9));
    }

    #[test]
    fn a_grid_search_refined_later_finds_what_one_search_finds() {
        // The re-ranking refines only the candidates still in contention: the grid alone,
        // then `refined_around` its choice, must give the very registration of one search.
        let path = resample(&shape(), 300, true);
        let grid = SubArcOptions {
            length_fractions: (0..=9).map(|k| 0.25 + k as f64 * 0.75 / 9.0).collect(),
            refinements: 1,
        };
        let coarse_grid = SubArcOptions {
            refinements: 0,
            ..grid.clone()
        };
        let mut refinement_helped = 0;
        for (from, to) in [(0.1, 0.42), (0.3, 0.75), (0.55, 0.9), (0.0, 0.97)] {
            let arc = crate::preprocess::partial(&path, from, to, true).unwrap();
            let target = resample(&arc, 100, false);
            let once = register_sub_arc(&target, &path, &grid, true).unwrap();
            let coarse = register_sub_arc(&target, &path, &coarse_grid, true).unwrap();
            assert!(coarse.residual >= once.residual);
            refinement_helped += usize::from(coarse.residual > once.residual);
            let refined = grid.refined_around(coarse.searched_fraction);
            assert_eq!(refined.refinements, 0);
            let later = register_sub_arc(&target, &path, &refined, true).unwrap();
            assert_eq!(later, once, "arc {from}..{to}");
        }
        assert!(refinement_helped >= 2, "the arcs must need the refinement");
    }

    #[test]
    fn sub_arc_residual_matches_a_direct_fit_of_every_window() {
        // Independent computation: for one loop resolution, register the target onto every
        // window with the closed-form open registration and compare the best residual, in
        // the target's units, with the FFT scorer's.
        let path = resample(&shape(), 97, true);
        let target: Vec<[f64; 2]> = (0..40)
            .map(|i| {
                let t = i as f64 / 39.0;
                [t, 0.3 * (4.0 * t).sin()]
            })
            .collect();
        let k = 150;
        let samples = resample(&path, k, true);
        // Every window of the forward loop, each tried both ways by `register`: a window of
        // the reversed loop is a forward window traversed backwards.
        let mut direct = f64::INFINITY;
        for s in 0..k {
            let window: Vec<[f64; 2]> = (0..target.len()).map(|i| samples[(s + i) % k]).collect();
            let r = register(
                &target,
                &window,
                RegistrationOptions {
                    closed: false,
                    allow_mirror: false,
                },
            )
            .unwrap();
            direct = direct.min(r.residual / (r.scale * r.scale));
        }
        let mut engine = crate::correlation::FftEngine::new();
        let (fft, _, _, _) = score_windows_similarity(&mut engine, &target, &path, k, &[false]);
        assert!(
            (fft - direct).abs() < 1e-9 * direct.max(1e-12) + 1e-12,
            "{fft} vs {direct}"
        );
    }
}
