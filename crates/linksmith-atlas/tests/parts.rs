//! Sharded generation: parts merged give the bytes of a single-process generation (whatever
//! the shard count, thread count or part order, and when the parts fall short of the chunks
//! needed); parts are idempotent; bad part sets are refused with the part named.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

mod common;

use common::snapshot;
use linksmith_atlas::{
    Error, GenerateOptions, Layout, ShardSpec, generate, generate_part, merge_parts, planned_chunks,
};

fn options(count: usize) -> GenerateOptions {
    GenerateOptions {
        count,
        seed: 5,
        joints: 5..=12,
        chunks_per_shard: 2,
        ..GenerateOptions::default()
    }
}

fn assert_same(a: &Path, b: &Path) {
    let (a, b) = (snapshot(a), snapshot(b));
    let names = |s: &[(String, Vec<u8>)]| s.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{name} differs");
    }
}

fn parts(
    root: &Path,
    options: &GenerateOptions,
    n: usize,
    planned: Option<u64>,
    threads: usize,
) -> Vec<PathBuf> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    (1..=n)
        .map(|i| {
            let dir = root.join(format!("part-{i}"));
            let shard = ShardSpec { index: i, count: n };
            pool.install(|| {
                generate_part(
                    &dir,
                    options,
                    shard,
                    planned,
                    &|_| {},
                    &AtomicBool::new(false),
                )
            })
            .unwrap();
            dir
        })
        .collect()
}

#[test]
fn merged_full_layout_parts_are_the_single_process_atlas() {
    // The other tests use the default (compact) layout; full parts carry whole curves.
    let options = GenerateOptions {
        layout: Layout::Full,
        ..options(3000)
    };
    let whole = tempfile::tempdir().unwrap();
    generate(whole.path(), &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    let work = tempfile::tempdir().unwrap();
    let dirs = parts(work.path(), &options, 2, None, 2);
    assert!(dirs[0].join("rows").join("curves.npy").exists());
    let merged = work.path().join("atlas");
    merge_parts(&merged, &dirs, &|_| {}, &AtomicBool::new(false)).unwrap();
    assert_same(whole.path(), &merged);
    // Parts of one layout do not merge with parts of the other.
    let compact = parts(
        &work.path().join("compact"),
        &GenerateOptions {
            layout: Layout::Compact,
            ..options.clone()
        },
        2,
        None,
        2,
    );
    let mixed = [dirs[0].clone(), compact[1].clone()];
    let err = merge_parts(
        &work.path().join("mixed"),
        &mixed,
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap_err();
    assert!(err.to_string().contains("layout"), "{err}");
}

#[test]
fn merged_parts_are_the_single_process_atlas() {
    let options = options(6000);
    let whole = tempfile::tempdir().unwrap();
    generate(whole.path(), &options, &|_| {}, &AtomicBool::new(false)).unwrap();

    let work = tempfile::tempdir().unwrap();
    let mut dirs = parts(work.path(), &options, 3, None, 2);
    dirs.reverse(); // the order parts are given in does not matter
    let merged = work.path().join("atlas");
    let summary = merge_parts(&merged, &dirs, &|_| {}, &AtomicBool::new(false)).unwrap();
    assert_eq!(summary.count, 6000);
    assert!(summary.chunks_from_parts > 0);
    assert_same(whole.path(), &merged);

    // Four shards at one thread, and parts that cover too few chunks (the merge generates
    // the rest itself): the same bytes again.
    let work = tempfile::tempdir().unwrap();
    let dirs = parts(work.path(), &options, 4, Some(3), 1);
    let merged = work.path().join("atlas");
    let summary = merge_parts(&merged, &dirs, &|_| {}, &AtomicBool::new(false)).unwrap();
    assert_eq!(summary.chunks_from_parts, 3);
    assert_same(whole.path(), &merged);
}

#[test]
fn a_part_is_the_same_bytes_and_a_second_attempt_keeps_it() {
    let options = options(3000);
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let shard = ShardSpec { index: 2, count: 2 };
    let no = AtomicBool::new(false);
    let first = generate_part(&a.path().join("p"), &options, shard, None, &|_| {}, &no).unwrap();
    assert!(!first.already_complete);
    assert_eq!(first.mechanisms % 1024, 0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    pool.install(|| generate_part(&b.path().join("p"), &options, shard, None, &|_| {}, &no))
        .unwrap();
    assert_same(&a.path().join("p"), &b.path().join("p"));
    let again = generate_part(&a.path().join("p"), &options, shard, None, &|_| {}, &no).unwrap();
    assert!(again.already_complete);
    // Nothing temporary is left beside the part.
    let names: Vec<_> = std::fs::read_dir(a.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["p"]);
    // Another shard into the same directory is refused.
    let other = ShardSpec { index: 1, count: 2 };
    let err = generate_part(&a.path().join("p"), &options, other, None, &|_| {}, &no).unwrap_err();
    assert!(matches!(err, Error::OutputExists { .. }), "{err}");
}

#[test]
fn bad_part_sets_are_refused_naming_the_part() {
    let work = tempfile::tempdir().unwrap();
    let no = AtomicBool::new(false);
    let options = options(3000);
    let dirs = parts(work.path(), &options, 2, None, 2);
    // The same shard twice.
    let twice = [dirs[0].clone(), dirs[0].clone()];
    let err = merge_parts(&work.path().join("a"), &twice, &|_| {}, &no).unwrap_err();
    assert!(err.to_string().contains("overlap"), "{err}");
    // A part of another seed.
    let other = GenerateOptions {
        seed: 6,
        ..options.clone()
    };
    let stranger = work.path().join("stranger");
    generate_part(
        &stranger,
        &other,
        ShardSpec { index: 2, count: 2 },
        None,
        &|_| {},
        &no,
    )
    .unwrap();
    let mixed = [dirs[0].clone(), stranger.clone()];
    let err = merge_parts(&work.path().join("b"), &mixed, &|_| {}, &no).unwrap_err();
    assert!(
        err.to_string().contains("stranger") && err.to_string().contains("seed"),
        "{err}"
    );
    // A corrupted part fails its checksum.
    let curves = dirs[1].join("rows").join("positions.npy");
    let mut bytes = std::fs::read(&curves).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&curves, bytes).unwrap();
    let err = merge_parts(&work.path().join("c"), &dirs, &|_| {}, &no).unwrap_err();
    assert!(matches!(err, Error::Checksum { .. }), "{err}");
    // Not a part at all.
    let err = merge_parts(
        &work.path().join("d"),
        &[work.path().join("nothing")],
        &|_| {},
        &no,
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("not a complete atlas part"),
        "{err}"
    );
}

#[test]
fn shard_specs_parse_and_cover_their_range() {
    assert_eq!(
        "2/4".parse::<ShardSpec>().unwrap(),
        ShardSpec { index: 2, count: 4 }
    );
    for bad in ["0/4", "5/4", "1/0", "x/2", "3", ""] {
        assert!(bad.parse::<ShardSpec>().is_err(), "{bad}");
    }
    for total in [0usize, 1, 7, 100, 1513] {
        for n in 1..=9 {
            let mut next = 0;
            for i in 1..=n {
                let r = ShardSpec { index: i, count: n }.range(total);
                assert_eq!(r.start, next);
                assert!(r.len() <= total.div_ceil(n));
                next = r.end;
            }
            assert_eq!(next, total);
        }
    }
    // The default plan covers what the default options needed at 20k, 200k, 1M and 10M.
    for (count, needed) in [
        (20_000, 24),
        (200_000, 264),
        (1_000_000, 1514),
        (10_000_000, 19_973),
    ] {
        assert!(planned_chunks(count) >= needed, "{count}");
    }
}
