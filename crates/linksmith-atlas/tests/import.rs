//! Import round trip on the LINKS reference mechanisms, re-packed as `.npy` files.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use linksmith_atlas::{Atlas, import_links};
use linksmith_mech::links::LinksArrays;
use ndarray::{Array3, Array4, Axis, s};
use ndarray_npy::{NpzReader, WriteNpyExt};

fn reference() -> Option<PathBuf> {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/benchmarks/links-reference-32.npz"
    ));
    if path.exists() {
        return Some(path);
    }
    if std::env::var_os("CI").is_some() {
        panic!("{} is missing", path.display());
    }
    eprintln!("skipping: {} is missing", path.display());
    None
}

#[test]
fn links_reference_round_trip() {
    let Some(npz) = reference() else { return };
    let mut reader = NpzReader::new(std::fs::File::open(&npz).unwrap()).unwrap();
    let a: Array3<u8> = reader.by_name("A").unwrap();
    let x0: Array3<f32> = reader.by_name("x0").unwrap();
    let node_type: ndarray::Array2<u8> = reader.by_name("node_type").unwrap();
    let n_joints: ndarray::Array1<i32> = reader.by_name("n_joints").unwrap();
    let traj: Array4<f64> = reader.by_name("traj").unwrap();
    let rows = a.len_of(Axis(0));
    let mut targets = Array3::<f32>::zeros((rows, 200, 2));
    for m in 0..rows {
        let t = n_joints[m] as usize - 1;
        targets
            .slice_mut(s![m, .., ..])
            .assign(&traj.slice(s![m, t, .., ..]).mapv(|v| v as f32));
    }
    let source = tempfile::tempdir().unwrap();
    let write = |name: &str, f: &dyn Fn(std::fs::File)| {
        f(std::fs::File::create(source.path().join(name)).unwrap())
    };
    write("connectivity.npy", &|f| a.write_npy(f).unwrap());
    write("x0.npy", &|f| x0.write_npy(f).unwrap());
    write("node_types.npy", &|f| {
        node_type.clone().insert_axis(Axis(2)).write_npy(f).unwrap()
    });
    write("target_curves.npy", &|f| targets.write_npy(f).unwrap());

    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("imported");
    let summary = import_links(source.path(), &dir, &|_, _| {}, &AtomicBool::new(false)).unwrap();
    assert_eq!(summary.source_rows, 32);
    let skipped: usize = summary.skipped.values().sum();
    assert_eq!(summary.imported + skipped, 32);
    assert!(summary.imported >= 24, "{summary:?}");

    let atlas = Atlas::open(&dir).unwrap();
    atlas.verify().unwrap();
    assert_eq!(atlas.len(), summary.imported);
    let arrays = LinksArrays::read_npy_dir(source.path()).unwrap();
    for i in 0..atlas.len() {
        let row = atlas.id(i) as usize;
        let original = arrays.mechanism(row, "reference").unwrap();
        let stored = atlas.mechanism(i);
        // x0 is float32, so the f32 storage is exact.
        assert_eq!(stored, original, "row {row}");
        // The stored mechanism reproduces the reference simulation (up to the propagated
        // float32 storage error of x0, as in the simulator's golden test)...
        let target = stored.target();
        let angles = linksmith_kin::CrankAngles::linspace(0.0, std::f64::consts::TAU, 200);
        let mut paths = linksmith_kin::Trajectories::default();
        let linkage = linksmith_kin::Linkage::new(&stored);
        assert!(
            linksmith_kin::simulate(&linkage, stored.positions(), &angles, &mut paths).is_full()
        );
        for t in 0..200 {
            let [x, y] = paths.point(target, t);
            assert!((x - traj[[row, target, t, 0]]).abs() < 1e-4, "row {row}");
            assert!((y - traj[[row, target, t, 1]]).abs() < 1e-4, "row {row}");
        }
        // ...and the stored curve is that path over a full turn at 2000 steps, resampled
        // and normalised (denormalised here by its frame).
        let dense = linksmith_kin::CrankAngles::linspace(0.0, std::f64::consts::TAU, 2000);
        assert!(
            linksmith_kin::simulate(&linkage, stored.positions(), &dense, &mut paths).is_full()
        );
        let resampled = linksmith_curve::resample(&paths.points(target)[..1999], 200, true);
        let frame = atlas.curve_frame(i);
        for (c, p) in atlas.curve(i).iter().zip(&resampled) {
            let x = frame.centroid[0] + frame.scale * f64::from(c[0]);
            let y = frame.centroid[1] + frame.scale * f64::from(c[1]);
            assert!(
                (x - p[0]).abs() < 1e-5 && (y - p[1]).abs() < 1e-5,
                "row {row}"
            );
        }
    }
    assert!(matches!(
        atlas.manifest().source,
        linksmith_atlas::manifest::Source::Imported {
            source_rows: 32,
            ..
        }
    ));
}

#[test]
fn import_refuses_missing_arrays() {
    let source = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let error = import_links(
        source.path(),
        &out.path().join("a"),
        &|_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap_err();
    assert!(error.to_string().contains("connectivity.npy"), "{error}");
    assert!(!out.path().join("a").exists());
}
