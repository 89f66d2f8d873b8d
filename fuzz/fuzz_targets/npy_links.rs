//! The LINKS `.npy` directory import (`LinksArrays::read_npy_dir`, then every mechanism
//! validated). The input is split into the three files: bytes 0..2 and 2..4 are
//! little-endian u16 lengths of `connectivity.npy` and `x0.npy`; the rest is
//! `node_types.npy`. An error is fine, a panic is a bug.
#![no_main]
use libfuzzer_sys::fuzz_target;
use linksmith_mech::links::LinksArrays;

fuzz_target!(|data: &[u8]| {
    if data.len() < 4 {
        return;
    }
    let a = u16::from_le_bytes([data[0], data[1]]) as usize;
    let b = u16::from_le_bytes([data[2], data[3]]) as usize;
    let rest = &data[4..];
    let a = a.min(rest.len());
    let (connectivity, rest) = rest.split_at(a);
    let b = b.min(rest.len());
    let (x0, node_types) = rest.split_at(b);
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(dir.path().join("connectivity.npy"), connectivity).unwrap();
    std::fs::write(dir.path().join("x0.npy"), x0).unwrap();
    std::fs::write(dir.path().join("node_types.npy"), node_types).unwrap();
    if let Ok(arrays) = LinksArrays::read_npy_dir(dir.path()) {
        let _ = arrays.mechanisms("fuzz");
    }
});
