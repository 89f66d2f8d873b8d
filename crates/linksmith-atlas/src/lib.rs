//! The LinkSmith mechanism atlas: millions of random valid planar linkages and their target
//! paths, generated quickly and deterministically, stored as memory-mapped shards, and
//! retrievable by index. It stands in for the LINKS dataset that LInK retrieves from, and
//! imports LINKS data for those who have it.
//!
//! - [`generate`] grows random topologies the LINKS way ([`GenerateOptions`]), places their
//!   joints with a cheap-to-expensive assembly check, rejects useless seeds (tiny paths,
//!   near-circles, near-duplicates), verifies every survivor turns fully at 2000 crank steps,
//!   and writes shards atomically (resumable; same seed and count give the same bytes at any
//!   thread count).
//! - [`Atlas`] opens an atlas (manifest, version, sizes, headers; checksums on request) and
//!   lends zero-copy views: [`Atlas::curve`], [`Atlas::mechanism`], [`Atlas::split`], ...
//! - [`import_links`] converts LINKS `.npy` arrays into an atlas.
//! - [`convert_layout`] rewrites a generated atlas in the other [`Layout`] (full, or the
//!   compact one that recomputes curves), byte for byte what generating it so would write.
//!
//! The on-disk layout is in [`format`] and [`manifest`]; the crate README says why it is
//! `.npy` shards plus a JSON manifest.
//!
//! ```no_run
//! use std::sync::atomic::AtomicBool;
//! use linksmith_atlas::{Atlas, GenerateOptions, generate};
//! let dir = std::path::Path::new("/tmp/atlas-example");
//! let options = GenerateOptions { count: 10_000, seed: 7, ..Default::default() };
//! generate(dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
//! let atlas = Atlas::open(dir).unwrap();
//! let curve = atlas.curve(0); // 200 points, centred, unit RMS radius (recomputed: compact)
//! let mechanism = atlas.mechanism(0); // validated linksmith_mech::Mechanism
//! # let _ = (curve, mechanism);
//! ```

#![deny(missing_docs)]

mod atlas;
mod convert;
mod error;
pub mod format;
mod generate;
mod generator;
mod import;
mod lock;
pub mod manifest;
mod options;
mod parts;
mod shape;
mod split;
mod topology;

use std::path::PathBuf;

pub use atlas::{Atlas, OpenOptions, ScanCurve};
pub use convert::{ConvertSummary, convert_layout};
pub use error::{Error, Result};
pub use format::Layout;
pub use generate::{GenerateProgress, GenerateSummary, SHARDS_DIR, STATE_FILE, generate};
pub use generator::{CHUNK_SIZE, CRANK_PIVOT, CRANK_TIP, FULL_STEPS, GENERATOR_REVISION};
pub use import::{IMPORT_SHARD_SIZE, ImportSummary, import_links};
pub use lock::{DirLock, lock_path};
pub use manifest::{FORMAT_VERSION, JointStatistics, Manifest, Statistics};
pub use options::GenerateOptions;
pub use parts::{
    PART_FORMAT, PART_MANIFEST, PartManifest, PartSummary, ShardSpec, generate_part, merge_parts,
    planned_chunks,
};
pub use shape::CurveFrame;
pub use split::{Split, split_of};

/// Where the default atlas lives: `$LINKSMITH_ATLAS` if set, else
/// `$XDG_CACHE_HOME/linksmith/atlas-default-v{FORMAT_VERSION}-r{GENERATOR_REVISION}`, else
/// `~/.cache/linksmith/atlas-default-v{FORMAT_VERSION}-r{GENERATOR_REVISION}`, else that name
/// under the current directory.
pub fn default_atlas_dir() -> PathBuf {
    let name = format!("atlas-default-v{FORMAT_VERSION}-r{GENERATOR_REVISION}");
    let non_empty = |key: &str| std::env::var_os(key).filter(|v| !v.is_empty());
    if let Some(dir) = non_empty("LINKSMITH_ATLAS") {
        return PathBuf::from(dir);
    }
    if let Some(cache) = non_empty("XDG_CACHE_HOME") {
        return PathBuf::from(cache).join("linksmith").join(name);
    }
    if let Some(home) = non_empty("HOME") {
        return PathBuf::from(home)
            .join(".cache")
            .join("linksmith")
            .join(name);
    }
    PathBuf::from(name)
}

#[cfg(test)]
mod tests {
    #[test]
    fn atlas_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<super::Atlas>();
    }
}
