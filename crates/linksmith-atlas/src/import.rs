//! Importing LINKS/LInK data: a directory of `.npy` arrays (`connectivity.npy` `[N, 20, 20]`,
//! `x0.npy` `[N, 20, 2]`, `node_types.npy` `[N, 20, 1]` or `[N, 20]`, optionally
//! `target_curves.npy` `[N, 200, 2]`) becomes an atlas.
//!
//! Every row is validated by the mechanism model, its positions are rounded to f32 (the
//! atlas's storage type; LINKS stores float32 already), and it is simulated over a full turn
//! at 2000 steps; the stored curve is recomputed from that path so it follows the atlas
//! convention (LINKS's own `target_curves` are normalised differently, so they are only
//! checked for their row count). Rows that do not validate or do not turn fully are skipped
//! and counted by reason. Mechanism ids are the source rows, so the split of an imported
//! mechanism does not depend on what was skipped.
//!
//! The import writes into a temporary sibling directory that is renamed into place at the
//! end, so an interrupted import leaves nothing half-written. It reads the source arrays
//! into memory (about 3.5 kB per row); import very large sources in parts.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::links::LinksArrays;

use crate::error::{Error, Result};
use crate::format::{CURVE_POINTS, Layout, MAX_JOINTS};
use crate::generate::{SHARDS_DIR, ShardWriter, write_manifest};
use crate::generator::{FULL_STEPS, Record, RecordCurve, mechanism_from_row};
use crate::manifest::{FORMAT_NAME, Manifest, Source, SplitRule, Statistics};
use crate::shape::ShapeWorkspace;

/// Rows per shard of an imported atlas.
pub const IMPORT_SHARD_SIZE: usize = 65_536;
const BLOCK: usize = 4096;

/// What an import did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImportSummary {
    /// Rows in the source.
    pub source_rows: usize,
    /// Mechanisms stored.
    pub imported: usize,
    /// Rows skipped, by reason.
    pub skipped: BTreeMap<String, usize>,
    /// Counts of the stored mechanisms.
    pub statistics: Statistics,
}

/// Imports the LINKS `.npy` arrays in `source` into a new atlas at `out` (which must not
/// exist, or be an empty directory). `progress(done, total)` is called after each block of
/// rows; `cancel` is polled between blocks.
pub fn import_links(
    source: &Path,
    out: &Path,
    progress: &dyn Fn(usize, usize),
    cancel: &AtomicBool,
) -> Result<ImportSummary> {
    crate::generate::require_empty(out, "is not empty; import into a new directory")?;
    let arrays = LinksArrays::read_npy_dir(source).map_err(|e| Error::Import {
        path: source.to_path_buf(),
        message: e.to_string(),
    })?;
    let rows = arrays.len();
    let width = arrays.adjacency.shape()[1];
    if width > MAX_JOINTS {
        return Err(Error::Import {
            path: source.join("connectivity.npy"),
            message: format!("rows of {width} joints; at most {MAX_JOINTS} are supported"),
        });
    }
    let curves_path = source.join("target_curves.npy");
    if curves_path.exists() {
        let found = npy_leading_dimension(&curves_path)?;
        if found != rows {
            return Err(Error::Import {
                path: curves_path,
                message: format!("{found} curves for {rows} mechanisms in connectivity.npy"),
            });
        }
    }

    let temp = temporary_sibling(out);
    if temp.exists() {
        std::fs::remove_dir_all(&temp).map_err(|e| Error::io(&temp, e))?;
    }
    let shards_dir = temp.join(SHARDS_DIR);
    std::fs::create_dir_all(&shards_dir).map_err(|e| Error::io(&shards_dir, e))?;
    let result = write_import(&arrays, source, &temp, &shards_dir, progress, cancel);
    let summary = match result {
        Ok(summary) => summary,
        Err(error) => {
            let _ = std::fs::remove_dir_all(&temp);
            return Err(error);
        }
    };
    if out.exists() {
        std::fs::remove_dir(out).map_err(|e| Error::io(out, e))?;
    }
    std::fs::rename(&temp, out).map_err(|e| Error::io(out, e))?;
    Ok(summary)
}

fn temporary_sibling(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "atlas".into());
    out.with_file_name(format!(".{name}.import-{}", std::process::id()))
}

/// Rows in an `.npy` file, from its header only.
fn npy_leading_dimension(path: &Path) -> Result<usize> {
    let bad = |message: &str| Error::Import {
        path: path.to_path_buf(),
        message: message.to_string(),
    };
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = vec![0u8; 4096];
    let read = file.read(&mut head).map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8_lossy(&head[..read]);
    if !text.starts_with("\u{FFFD}NUMPY") && !head.starts_with(b"\x93NUMPY") {
        return Err(bad("not a .npy file"));
    }
    let shape = text
        .find("'shape':")
        .map(|at| &text[at + 8..])
        .and_then(|rest| rest.trim_start().strip_prefix('('))
        .ok_or_else(|| bad("no shape in the .npy header"))?;
    let first: String = shape
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    first
        .parse()
        .map_err(|_| bad("cannot read the shape in the .npy header"))
}

struct ImportWorker {
    angles: CrankAngles,
    paths: Trajectories,
    shape: ShapeWorkspace,
    curve: Vec<[f32; 2]>,
}

impl Default for ImportWorker {
    fn default() -> Self {
        Self {
            angles: CrankAngles::linspace(0.0, std::f64::consts::TAU, FULL_STEPS),
            paths: Trajectories::default(),
            shape: ShapeWorkspace::default(),
            curve: vec![[0.0; 2]; CURVE_POINTS],
        }
    }
}

/// One source row as a record, or the reason it is skipped.
fn import_row(
    arrays: &LinksArrays,
    row: usize,
    worker: &mut ImportWorker,
) -> std::result::Result<Record, &'static str> {
    let mechanism = arrays.mechanism(row, "LINKS").map_err(|_| "invalid")?;
    let n = mechanism.joint_count();
    let mut positions = [[0.0f32; 2]; MAX_JOINTS];
    for (out, p) in positions.iter_mut().zip(mechanism.positions()) {
        *out = [p[0] as f32, p[1] as f32];
    }
    let ground: [u8; MAX_JOINTS] =
        std::array::from_fn(|k| u8::from(k >= n || mechanism.ground()[k]));
    let mut adjacency = [0u32; MAX_JOINTS];
    for &[i, j] in mechanism.edges() {
        adjacency[i] |= 1 << j;
        adjacency[j] |= 1 << i;
    }
    let mechanism = mechanism_from_row(n, &ground, &adjacency, &positions)
        .map_err(|_| "invalid after rounding to f32")?;
    let linkage = Linkage::new(&mechanism);
    if !simulate(
        &linkage,
        mechanism.positions(),
        &worker.angles,
        &mut worker.paths,
    )
    .is_full()
    {
        return Err("does not turn fully at 2000 steps");
    }
    let (x, y) = worker.paths.path(n - 1);
    let last = FULL_STEPS - 1;
    let shape = worker
        .shape
        .process(&x[..last], &y[..last], &mut worker.curve)
        .ok_or("target path has zero size")?;
    Ok(Record {
        n: n as u8,
        ground,
        adjacency,
        positions,
        curve: RecordCurve::Full(worker.curve.clone().into_boxed_slice()),
        frame: [
            shape.frame.centroid[0],
            shape.frame.centroid[1],
            shape.frame.scale,
        ],
        hash: 0,
    })
}

fn write_import(
    arrays: &LinksArrays,
    source: &Path,
    temp: &Path,
    shards_dir: &Path,
    progress: &dyn Fn(usize, usize),
    cancel: &AtomicBool,
) -> Result<ImportSummary> {
    let rows = arrays.len();
    let mut skipped: BTreeMap<String, usize> = BTreeMap::new();
    let mut statistics = Statistics::default();
    let mut shards = Vec::new();
    let mut writer: Option<ShardWriter> = None;
    let mut stored = 0usize;
    for block_start in (0..rows).step_by(BLOCK) {
        if cancel.load(Ordering::Relaxed) {
            if let Some(w) = writer.take() {
                w.discard();
            }
            return Err(Error::Import {
                path: source.to_path_buf(),
                message: "import cancelled; nothing was written".into(),
            });
        }
        let block_end = (block_start + BLOCK).min(rows);
        let results: Vec<_> = (block_start..block_end)
            .into_par_iter()
            .map_init(ImportWorker::default, |w, row| import_row(arrays, row, w))
            .collect();
        for (row, result) in (block_start..block_end).zip(results) {
            let record = match result {
                Ok(record) => record,
                Err(reason) => {
                    *skipped.entry(reason.to_string()).or_default() += 1;
                    continue;
                }
            };
            if writer
                .as_ref()
                .is_some_and(|w| w.count() >= IMPORT_SHARD_SIZE)
            {
                shards.push(writer.take().expect("checked").finish()?);
            }
            if writer.is_none() {
                // Imports keep the full layout: their curves are stored as computed here,
                // not recomputed from the rows later.
                writer = Some(ShardWriter::create(
                    shards_dir,
                    shards.len(),
                    stored,
                    Layout::Full,
                )?);
            }
            let n = record.n as usize;
            *statistics.counts_by_joints.entry(n).or_default() += 1;
            let grounds = record.ground[..n].iter().filter(|g| **g != 0).count();
            *statistics.ground_joints.entry(grounds).or_default() += 1;
            writer
                .as_mut()
                .expect("created above")
                .push(row as u64, &record)?;
            stored += 1;
        }
        progress(block_end, rows);
    }
    if let Some(w) = writer.take() {
        shards.push(w.finish()?);
    }
    let manifest = Manifest {
        format: FORMAT_NAME.into(),
        format_version: Layout::Full.format_version(),
        layout: Layout::Full,
        created_by: format!("linksmith-atlas {}", env!("CARGO_PKG_VERSION")),
        count: stored,
        max_joints: MAX_JOINTS,
        curve_points: CURVE_POINTS,
        source: Source::Imported {
            from: source.display().to_string(),
            source_rows: rows,
            skipped: skipped.clone(),
        },
        statistics: statistics.clone(),
        split: SplitRule::default(),
        shards,
    };
    write_manifest(temp, &manifest)?;
    Ok(ImportSummary {
        source_rows: rows,
        imported: stored,
        skipped,
        statistics,
    })
}
