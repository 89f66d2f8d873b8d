//! Rewriting a generated atlas in the other layout ([`convert_layout`]): a full atlas becomes
//! the compact atlas that generating it compact would have written, byte for byte (the scan
//! curves are the stored curves' every 4th point, the hashes the generator's hash of the
//! stored curves), and a compact one becomes the full one (curves recomputed). So an atlas
//! generated before the compact layout existed does not have to be generated again.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::atlas::Atlas;
use crate::error::{Error, Result};
use crate::format::{Layout, MAX_JOINTS};
use crate::generate::{SHARDS_DIR, ShardWriter, remove_temporaries, require_empty, write_manifest};
use crate::generator::{Record, RecordCurve};
use crate::lock::DirLock;
use crate::manifest::{MANIFEST_FILE, Manifest, ShardEntry, Source};
use crate::shape::ShapeWorkspace;

/// What a conversion did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConvertSummary {
    /// Mechanisms written.
    pub count: usize,
    /// Shards written.
    pub shards: usize,
    /// The layout written.
    pub layout: Layout,
    /// Bytes of the source's shard files.
    pub source_bytes: u64,
    /// Bytes of the written shard files.
    pub bytes: u64,
    /// Seconds it took.
    pub seconds: f64,
}

/// Writes `source` in `layout` into `dir` (which must not hold anything yet), shard by shard
/// in parallel, the manifest last. Only generated atlases convert: an imported atlas's
/// curves come from its source program, not from re-simulating its rows, so it keeps the
/// full layout. `progress(done, total)` counts shards; `cancel` is polled between shards
/// (a cancelled conversion leaves no manifest, so nothing opens it as an atlas).
pub fn convert_layout(
    source: &Atlas,
    dir: &Path,
    layout: Layout,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Result<ConvertSummary> {
    let start = Instant::now();
    let manifest = source.manifest();
    let Source::Generated {
        options,
        chunk_size,
    } = &manifest.source
    else {
        return Err(Error::Options(format!(
            "{}: an imported atlas keeps the full layout (its curves are not recomputed from its rows)",
            source.dir().display()
        )));
    };
    if manifest.layout == layout {
        return Err(Error::Options(format!(
            "{} is already in the {layout} layout",
            source.dir().display()
        )));
    }
    let _lock = DirLock::acquire(dir, &|_| {})?;
    require_empty(dir, "is not empty; convert into a new directory")?;
    let shards_dir = dir.join(SHARDS_DIR);
    std::fs::create_dir_all(&shards_dir).map_err(|e| Error::io(&shards_dir, e))?;
    remove_temporaries(&shards_dir)?;
    // Under a lock, so that reports arrive in increasing order from any thread.
    let done = std::sync::Mutex::new(0usize);
    let total = manifest.shards.len();
    let entries = manifest
        .shards
        .par_iter()
        .enumerate()
        .map(|(s, entry)| {
            if cancel.load(Ordering::Relaxed) {
                return Err(Error::Cancelled {
                    dir: dir.to_path_buf(),
                    written: 0,
                });
            }
            let written = convert_shard(source, s, entry, &shards_dir, layout, options)?;
            let mut done = done.lock().unwrap_or_else(|p| p.into_inner());
            *done += 1;
            progress(*done, total);
            Ok(written)
        })
        .collect::<Result<Vec<ShardEntry>>>()?;
    let converted = Manifest {
        format_version: layout.format_version(),
        layout,
        created_by: format!("linksmith-atlas {}", env!("CARGO_PKG_VERSION")),
        source: Source::Generated {
            options: crate::GenerateOptions {
                layout,
                ..options.clone()
            },
            chunk_size: *chunk_size,
        },
        shards: entries,
        ..manifest.clone()
    };
    write_manifest(dir, &converted)?;
    debug_assert!(dir.join(MANIFEST_FILE).exists());
    Ok(ConvertSummary {
        count: converted.count,
        shards: converted.shards.len(),
        layout,
        source_bytes: manifest.total_bytes(),
        bytes: converted.total_bytes(),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// One shard in the other layout, under the same name and with the same chunks.
fn convert_shard(
    source: &Atlas,
    shard: usize,
    entry: &ShardEntry,
    shards_dir: &Path,
    layout: Layout,
    options: &crate::GenerateOptions,
) -> Result<ShardEntry> {
    let mut writer =
        ShardWriter::create_named(shards_dir, entry.name.clone(), entry.first_index, layout)?;
    let shape = ShapeWorkspace::default();
    for index in source.shard_range(shard) {
        let curve = source.try_curve(index)?.into_owned();
        // The generator's hash of the curve (0 without deduplication), as it wrote it.
        let hash = if options.deduplicate {
            shape.duplicate_hash(&curve, options.duplicate_resolution)
        } else {
            0
        };
        let frame = source.curve_frame(index);
        let row = |s: &[u8]| -> [u8; MAX_JOINTS] { s.try_into().expect("20 ground flags") };
        let record = Record {
            n: source.joint_count(index) as u8,
            ground: row(source.ground(index)),
            adjacency: source
                .adjacency(index)
                .try_into()
                .expect("20 adjacency rows"),
            positions: source.positions(index).try_into().expect("20 positions"),
            curve: RecordCurve::Full(curve.into_boxed_slice()),
            frame: [frame.centroid[0], frame.centroid[1], frame.scale],
            hash,
        };
        if let Err(e) = writer.push(source.id(index), &record) {
            writer.discard();
            return Err(e);
        }
    }
    let mut written = writer.finish()?;
    written.chunks = entry.chunks;
    Ok(written)
}
