//! Golden tests against the shared benchmark fixtures: the 26 published LInK alphabet
//! solutions and the 32 LINKS reference mechanisms must be reproduced exactly.

use std::path::PathBuf;

use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::Mechanism;
use linksmith_mech::links::LinksArrays;
use ndarray::Array4;
use ndarray_npy::NpzReader;

/// The shared benchmarks directory, or `None` (test skipped) outside CI when it is absent.
fn benchmarks() -> Option<PathBuf> {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/benchmarks"
    ));
    if dir.is_dir() {
        Some(dir)
    } else if std::env::var_os("CI").is_some() {
        panic!("shared benchmarks not found at {}", dir.display());
    } else {
        eprintln!("skipping: {} not found", dir.display());
        None
    }
}

#[test]
fn alphabet_solutions_reproduce_target_paths() {
    let Some(dir) = benchmarks() else { return };
    let text = std::fs::read_to_string(dir.join("link-alphabet-solutions.json")).unwrap();
    let data: serde_json::Value = serde_json::from_str(&text).unwrap();
    let solutions = data["solutions"].as_array().unwrap();
    assert_eq!(solutions.len(), 26);
    let mut worst = 0.0_f64;
    for solution in solutions {
        let letter = solution["letter"].as_str().unwrap();
        let mechanism =
            Mechanism::from_json_str(&solution["mechanism"].to_string(), letter).unwrap();
        let range: Vec<f64> =
            serde_json::from_value(solution["crank_angle_range"].clone()).unwrap();
        let expected: Vec<[f64; 2]> =
            serde_json::from_value(solution["target_path"].clone()).unwrap();
        let angles = CrankAngles::linspace(range[0], range[1], expected.len());
        let linkage = Linkage::new(&mechanism);
        let mut paths = Trajectories::default();
        let assembly = simulate(&linkage, mechanism.positions(), &angles, &mut paths);
        assert!(assembly.is_full(), "letter {letter} locks: {assembly:?}");
        let error = paths
            .points(mechanism.target())
            .iter()
            .zip(&expected)
            .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
            .fold(0.0, f64::max);
        assert!(error < 1e-8, "letter {letter}: max abs error {error:e}");
        worst = worst.max(error);
    }
    eprintln!("alphabet: worst max abs error over 26 letters {worst:e}");
}

/// `traj` in the fixture is an exact float64 simulation from the configuration at the first
/// angle (`traj[:, :, 0]`, crank tip at angle 0), while `x0` holds that configuration rounded
/// for float32 storage (up to 7e-6 off). So: from `traj[:, :, 0]` the paths must be reproduced
/// to 1e-9; from the stored float32 `x0` they agree only to the propagated storage error,
/// which is checked loosely and printed.
#[test]
fn links_reference_mechanisms_reproduce_trajectories() {
    let Some(dir) = benchmarks() else { return };
    let path = dir.join("links-reference-32.npz");
    let arrays = LinksArrays::read_npz(&path).unwrap();
    assert_eq!(arrays.len(), 32);
    let mut npz = NpzReader::new(std::fs::File::open(&path).unwrap()).unwrap();
    let traj: Array4<f64> = npz.by_name("traj").unwrap();
    let thetas: ndarray::Array1<f64> = npz.by_name("thetas").unwrap();
    let angles = CrankAngles::from_angles(thetas.to_vec());
    let (mut worst_exact, mut worst_stored) = (0.0_f64, 0.0_f64);
    for index in 0..arrays.len() {
        let mechanism = arrays.mechanism(index, "links-reference-32").unwrap();
        let n = mechanism.joint_count();
        assert_eq!(n, arrays.joint_counts[index] as usize);
        let linkage = Linkage::new(&mechanism);
        let exact_start: Vec<[f64; 2]> = (0..n)
            .map(|j| [traj[[index, j, 0, 0]], traj[[index, j, 0, 1]]])
            .collect();
        for (positions, worst, tolerance) in [
            (exact_start.as_slice(), &mut worst_exact, 1e-9),
            (mechanism.positions(), &mut worst_stored, 1e-4),
        ] {
            let mut paths = Trajectories::default();
            let assembly = simulate(&linkage, positions, &angles, &mut paths);
            assert!(assembly.is_full(), "mechanism {index} locks: {assembly:?}");
            for joint in 0..n {
                for t in 0..angles.len() {
                    let p = paths.point(joint, t);
                    let e = (p[0] - traj[[index, joint, t, 0]])
                        .abs()
                        .max((p[1] - traj[[index, joint, t, 1]]).abs());
                    assert!(
                        e < tolerance,
                        "mechanism {index} joint {joint} step {t}: error {e:e}"
                    );
                    *worst = worst.max(e);
                }
            }
        }
    }
    eprintln!(
        "links-reference-32: worst max abs error {worst_exact:e} from the float64 start \
         configuration, {worst_stored:e} from the float32-stored x0"
    );
}
