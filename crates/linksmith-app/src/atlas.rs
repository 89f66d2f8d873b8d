//! Which atlas a run uses: a given directory, or the default atlas, built on first use.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use linksmith_atlas::{Atlas, GenerateOptions, OpenOptions};

use crate::Progress;
use crate::progress::RunningTotal;

/// Mechanisms in the default atlas.
pub const DEFAULT_ATLAS_SIZE: usize = 1_000_000;

/// How the default atlas is generated, with `count` mechanisms: joint counts from 5, since
/// four-joint mechanisms only trace circular arcs (the target rides on the rocker) and
/// small mechanisms must be there for `--max-joints` queries and the joints-versus-error
/// front.
pub fn default_atlas_options(count: usize) -> GenerateOptions {
    GenerateOptions {
        count,
        joints: 5..=20,
        ..Default::default()
    }
}

/// Opens `dir`, or the default atlas ([`linksmith_atlas::default_atlas_dir`]), building it
/// with `size` mechanisms if it is not there yet (progress as a stage named "atlas").
///
/// Every shard file's checksum is verified on opening (about a second for the default
/// atlas of a million mechanisms, warm): a damaged atlas is an error naming the file, never
/// a panic in the middle of synthesis or, worse, different solutions.
pub fn open_or_build_default_atlas(
    dir: Option<&Path>,
    size: usize,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<Atlas> {
    if let Some(dir) = dir {
        return open_verified(dir).with_context(|| format!("cannot open atlas {}", dir.display()));
    }
    let dir = linksmith_atlas::default_atlas_dir();
    if dir.join("manifest.json").exists() {
        return open_verified(&dir)
            .with_context(|| format!("cannot open the default atlas {}", dir.display()));
    }
    progress(Progress::Note(format!(
        "building the default atlas ({size} mechanisms) in {} (once)",
        dir.display()
    )));
    progress(Progress::Stage {
        name: "atlas".into(),
        total: size,
    });
    let total = RunningTotal::new(progress);
    let on_event = |event: linksmith_atlas::GenerateProgress| total.reach(event.done);
    match linksmith_atlas::generate(&dir, &default_atlas_options(size), &on_event, cancel) {
        Ok(_) => {}
        // Another process built it while this one waited for the directory's lock.
        Err(linksmith_atlas::Error::OutputExists { .. }) if dir.join("manifest.json").exists() => {
            progress(Progress::Note(format!(
                "the default atlas in {} was built by another run meanwhile",
                dir.display()
            )));
        }
        Err(error) => {
            return Err(error)
                .with_context(|| format!("cannot build the default atlas in {}", dir.display()));
        }
    }
    open_verified(&dir).with_context(|| format!("cannot open the default atlas {}", dir.display()))
}

/// Opens an atlas with every shard file's checksum checked.
fn open_verified(dir: &Path) -> linksmith_atlas::Result<Atlas> {
    Atlas::open_with(
        dir,
        OpenOptions {
            verify_checksums: true,
        },
    )
}
