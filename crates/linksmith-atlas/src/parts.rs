//! Generating an atlas on many machines: shard `I/N` of a seeded atlas is a *part* (a fixed
//! range of generator chunks, written whole, the same bytes whoever runs it and however many
//! threads), and [`merge_parts`] turns parts into the atlas that a single-process
//! [`crate::generate`] of the same options writes, byte for byte.
//!
//! Why parts hold raw chunks rather than finished shards: an atlas removes near-duplicates
//! across all of it, in chunk order, so which mechanisms a chunk contributes depends on every
//! chunk before it. A part therefore stores every mechanism of each of its chunks (with its
//! duplicate hash) and each chunk's generator counters; the merge runs the ordinary
//! generation loop, taking chunks from the parts instead of generating them. Duplicates make
//! the number of chunks an atlas needs unknown beforehand, so parts cover
//! [`planned_chunks`] (a margin over what atlases of that size have needed); a merge that
//! runs past the parts generates the rest itself, and one that stops short leaves the
//! remainder unused.
//!
//! A part directory:
//!
//! | file | content |
//! |---|---|
//! | `part.json` | [`PartManifest`]: options, shard, chunk range, sizes and CRC-32 of every file |
//! | `rows/*.npy` | the shard files of [`crate::format`] in the options' layout, one row per generated mechanism, `CHUNK_SIZE` per chunk; `ids.npy` holds each row's duplicate hash |
//! | `chunk_stats.npy` | `<u8`, `(chunks, 21, 11)`: per chunk and joint count, the generator counters in [`crate::JointStatistics`] field order |
//!
//! A part is written into a temporary directory beside its target and renamed into place
//! when complete, so a killed worker leaves nothing that looks finished, and two attempts at
//! the same part (a retried task and the one it replaced) both succeed.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use memmap2::Mmap;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::format::{self, Field, HEADER_BYTES, Layout, MAX_JOINTS, npy_header, slot};
use crate::generate::{GenerateProgress, GenerateSummary, ShardWriter, run_generation};
use crate::generator::{
    CHUNK_SIZE, ChunkOutput, GENERATOR_REVISION, Plan, Record, RecordCurve, Worker,
};
use crate::manifest::{FileEntry, JointStatistics};
use crate::options::GenerateOptions;

/// `format` of a part's manifest.
pub const PART_FORMAT: &str = "linksmith-atlas-part";
/// Name of a part's manifest file.
pub const PART_MANIFEST: &str = "part.json";
const ROWS_DIR: &str = "rows";
const STATS_FIELD: Field = Field {
    file: "chunk_stats.npy",
    descr: "<u8",
    row_shape: &[MAX_JOINTS + 1, JointStatistics::COUNTERS],
    element_bytes: 8,
};

/// Shard `index` of `count` (1-based, as `--shard 2/4` writes it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardSpec {
    /// Which shard, `1..=count`.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
}

impl ShardSpec {
    /// The whole job as one shard.
    pub const WHOLE: ShardSpec = ShardSpec { index: 1, count: 1 };

    /// This shard's share of `0..total`: contiguous, sizes differing by at most one, the
    /// shards in order covering it exactly.
    pub fn range(&self, total: usize) -> Range<usize> {
        let start = |k: usize| (total as u128 * k as u128 / self.count as u128) as usize;
        start(self.index - 1)..start(self.index)
    }
}

impl FromStr for ShardSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let bad = || format!("shard {text:?} must be I/N with 1 <= I <= N, e.g. 2/4");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || count == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Chunks the parts of a `count`-mechanism atlas cover by default: the nominal
/// `count / CHUNK_SIZE` times a margin for near-duplicates, which grow with the atlas. The
/// default options needed 1.20x the nominal chunks at 20k mechanisms, 1.35x at 200k, 1.55x
/// at 1M and 2.05x at 10M: the excess grows as `count^0.28`, and the plan is
/// `1 + 0.6 (count / 1M)^0.28` (1.20x, 1.38x, 1.60x, 2.14x there), plus 2 chunks.
pub fn planned_chunks(count: usize) -> u64 {
    let nominal = count.div_ceil(CHUNK_SIZE) as f64;
    let excess = 0.6 * (count as f64 / 1e6).powf(0.28);
    (nominal * (1.0 + excess)).ceil() as u64 + 2
}

/// The manifest of a part (`part.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartManifest {
    /// Always [`PART_FORMAT`].
    pub format: String,
    /// The atlas format version the rows are written in.
    pub format_version: u32,
    /// The generator revision that made them (parts of other revisions do not merge).
    pub generator_revision: u32,
    /// The whole atlas's generation options.
    pub options: GenerateOptions,
    /// Mechanisms per chunk.
    pub chunk_size: usize,
    /// Which shard of the planned chunks this is.
    pub shard: ShardSpec,
    /// Chunks the parts of this atlas cover in all.
    pub planned_chunks: u64,
    /// Generator chunks `[start, end)` in this part.
    pub chunks: [u64; 2],
    /// Per file (relative path): size and checksum.
    pub files: BTreeMap<String, FileEntry>,
}

/// What writing a part did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartSummary {
    /// The part directory.
    pub dir: PathBuf,
    /// Which shard.
    pub shard: ShardSpec,
    /// Generator chunks `[start, end)`.
    pub chunks: [u64; 2],
    /// Mechanisms stored (every one of the chunks).
    pub mechanisms: usize,
    /// Bytes of the part's files.
    pub bytes: u64,
    /// Seconds it took (0 when the part was already complete).
    pub seconds: f64,
    /// Mechanisms generated per second.
    pub mechanisms_per_s: f64,
    /// The part was there already, complete, and was kept.
    pub already_complete: bool,
}

/// Writes shard `shard` of the atlas that `options` describe into the part directory `dir`
/// (see the module documentation). `planned` is the chunk count all parts share (default
/// [`planned_chunks`]). A complete part of the same options already at `dir` is kept.
pub fn generate_part(
    dir: &Path,
    options: &GenerateOptions,
    shard: ShardSpec,
    planned: Option<u64>,
    progress: &dyn Fn(GenerateProgress),
    cancel: &AtomicBool,
) -> Result<PartSummary> {
    options.validate()?;
    let planned = planned.unwrap_or_else(|| planned_chunks(options.count));
    let range = shard.range(planned as usize);
    let chunks = [range.start as u64, range.end as u64];
    let manifest = PartManifest {
        format: PART_FORMAT.into(),
        format_version: options.layout.format_version(),
        generator_revision: GENERATOR_REVISION,
        options: options.clone(),
        chunk_size: CHUNK_SIZE,
        shard,
        planned_chunks: planned,
        chunks,
        files: BTreeMap::new(),
    };
    if let Some(summary) = existing_part(dir, &manifest)? {
        return Ok(summary);
    }
    let start = Instant::now();
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "part".into());
    // Unique per attempt: a retried task may run while the attempt it replaced still does.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let temp = parent.join(format!(".tmp-part-{name}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&temp).map_err(|e| Error::io(&temp, e))?;
    let written = write_part_rows(&temp, options, chunks, progress, cancel, start);
    let files = match written {
        Ok(files) => files,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&temp);
            return Err(e);
        }
    };
    let manifest = PartManifest { files, ..manifest };
    let text = serde_json::to_string_pretty(&manifest).expect("the part manifest serialises");
    format::write_atomic(&temp.join(PART_MANIFEST), text.as_bytes())?;
    if let Ok(d) = std::fs::File::open(&temp) {
        let _ = d.sync_all();
    }
    if let Err(e) = std::fs::rename(&temp, dir) {
        let _ = std::fs::remove_dir_all(&temp);
        // Another attempt at the same part finished first: its bytes are ours.
        if let Some(summary) = existing_part(dir, &manifest)? {
            return Ok(summary);
        }
        return Err(Error::io(dir, e));
    }
    Ok(PartSummary::new(
        dir,
        &manifest,
        Some(start.elapsed().as_secs_f64()),
    ))
}

impl PartSummary {
    /// The summary of the part `manifest` at `dir`, written in `seconds` (`None`: found
    /// complete and kept).
    fn new(dir: &Path, manifest: &PartManifest, seconds: Option<f64>) -> Self {
        let mechanisms = (manifest.chunks[1] - manifest.chunks[0]) as usize * manifest.chunk_size;
        Self {
            dir: dir.to_path_buf(),
            shard: manifest.shard,
            chunks: manifest.chunks,
            mechanisms,
            bytes: manifest.files.values().map(|f| f.bytes).sum(),
            seconds: seconds.unwrap_or(0.0),
            mechanisms_per_s: seconds.map_or(0.0, |s| mechanisms as f64 / s.max(1e-9)),
            already_complete: seconds.is_none(),
        }
    }
}

/// The summary of a complete part of the same job at `dir`, `None` if nothing is there; an
/// error if something else is.
fn existing_part(dir: &Path, wanted: &PartManifest) -> Result<Option<PartSummary>> {
    if !dir.exists() {
        return Ok(None);
    }
    let path = dir.join(PART_MANIFEST);
    if !path.exists() {
        return Err(Error::OutputExists {
            dir: dir.to_path_buf(),
            message: "exists and is not an atlas part (no part.json); choose another directory or remove it".into(),
        });
    }
    let found = read_part_manifest(&path)?;
    let same = PartManifest {
        files: BTreeMap::new(),
        ..found.clone()
    };
    if same != *wanted {
        return Err(Error::OutputExists {
            dir: dir.to_path_buf(),
            message: format!(
                "holds another part (shard {} of chunks {:?}, seed {}, count {}); choose another directory or remove it",
                found.shard, found.chunks, found.options.seed, found.options.count
            ),
        });
    }
    Ok(Some(PartSummary::new(dir, &found, None)))
}

fn read_part_manifest(path: &Path) -> Result<PartManifest> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let manifest: PartManifest = serde_json::from_str(&text).map_err(|e| Error::Manifest {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    if manifest.format != PART_FORMAT {
        return Err(Error::Manifest {
            path: path.to_path_buf(),
            message: format!("format is {:?}, not {PART_FORMAT:?}", manifest.format),
        });
    }
    Ok(manifest)
}

/// Generates chunks `[start, end)` whole, in parallel windows, into `temp`.
fn write_part_rows(
    temp: &Path,
    options: &GenerateOptions,
    chunks: [u64; 2],
    progress: &dyn Fn(GenerateProgress),
    cancel: &AtomicBool,
    start: Instant,
) -> Result<BTreeMap<String, FileEntry>> {
    let plan = Plan::new(options);
    let mut rows = ShardWriter::create_named(temp, ROWS_DIR.into(), 0, options.layout)?;
    let mut stats =
        Vec::with_capacity(((chunks[1] - chunks[0]) as usize) * STATS_FIELD.row_bytes());
    let window = (rayon::current_num_threads() * 2).max(2) as u64;
    let total = (chunks[1] - chunks[0]) as usize * CHUNK_SIZE;
    let (mut position_sets, mut accepted) = (0u64, 0u64);
    let mut chunk = chunks[0];
    while chunk < chunks[1] {
        if cancel.load(Ordering::Relaxed) {
            rows.discard();
            return Err(Error::Cancelled {
                dir: temp.to_path_buf(),
                written: 0,
            });
        }
        let last = (chunk + window).min(chunks[1]);
        let outputs: Vec<ChunkOutput> = (chunk..last)
            .into_par_iter()
            .map_init(Worker::default, |worker, c| {
                plan.chunk(c, CHUNK_SIZE, worker)
            })
            .collect();
        for output in outputs {
            for record in &output.records {
                rows.push(record.hash, record)?;
            }
            for s in &output.stats {
                position_sets += s.position_sets;
                stats.extend(s.counters().iter().flat_map(|v| v.to_le_bytes()));
            }
            accepted += output.records.len() as u64;
        }
        chunk = last;
        progress(GenerateProgress {
            done: (chunk - chunks[0]) as usize * CHUNK_SIZE,
            total,
            resumed: 0,
            elapsed: start.elapsed(),
            position_sets,
            accepted,
        });
    }
    let entry = rows.finish()?;
    let mut files: BTreeMap<String, FileEntry> = entry
        .files
        .into_iter()
        .map(|(name, file)| (format!("{ROWS_DIR}/{name}"), file))
        .collect();
    let count = (chunks[1] - chunks[0]) as usize;
    let mut bytes = npy_header(&STATS_FIELD, count).to_vec();
    bytes.extend_from_slice(&stats);
    files.insert(
        STATS_FIELD.file.into(),
        FileEntry {
            bytes: bytes.len() as u64,
            crc32: format::data_checksum(&bytes),
        },
    );
    format::write_atomic(&temp.join(STATS_FIELD.file), &bytes)?;
    Ok(files)
}

/// One opened part: its manifest and its memory-mapped files.
struct Part {
    dir: PathBuf,
    manifest: PartManifest,
    /// In the order of the layout's fields.
    rows: Vec<Mmap>,
    stats: Mmap,
}

/// Opened, checked parts of one atlas, ordered by their chunks.
pub(crate) struct PartSet {
    parts: Vec<Part>,
}

impl PartSet {
    /// Opens every part, verifies every file's size, header and CRC-32, and checks they are
    /// parts of one atlas with no chunk in two of them.
    fn open(dirs: &[PathBuf]) -> Result<Self> {
        let mut parts = dirs
            .par_iter()
            .map(|dir| open_part(dir))
            .collect::<Result<Vec<_>>>()?;
        parts.sort_by_key(|p| p.manifest.chunks[0]);
        if let Some(first) = parts.first() {
            for part in &parts[1..] {
                let (a, b) = (&first.manifest, &part.manifest);
                if a.options != b.options || a.chunk_size != b.chunk_size {
                    return Err(Error::PartMismatch {
                        path: part.dir.clone(),
                        message: format!(
                            "is a part of another atlas than {} ({})",
                            first.dir.display(),
                            crate::generate::describe_difference(&a.options, &b.options)
                        ),
                    });
                }
            }
        }
        for pair in parts.windows(2) {
            if pair[1].manifest.chunks[0] < pair[0].manifest.chunks[1] {
                return Err(Error::PartMismatch {
                    path: pair[1].dir.clone(),
                    message: format!(
                        "its chunks {:?} overlap those of {} ({:?}): give each shard once",
                        pair[1].manifest.chunks,
                        pair[0].dir.display(),
                        pair[0].manifest.chunks
                    ),
                });
            }
        }
        Ok(Self { parts })
    }

    fn options(&self) -> Option<&GenerateOptions> {
        self.parts.first().map(|p| &p.manifest.options)
    }

    /// Chunk `c` whole, if a part holds it (the parts were verified when opened).
    pub(crate) fn chunk(&self, c: u64) -> Option<ChunkOutput> {
        let k = self.parts.partition_point(|p| p.manifest.chunks[1] <= c);
        let part = self.parts.get(k).filter(|p| p.manifest.chunks[0] <= c)?;
        Some(part.chunk(c))
    }
}

fn open_part(dir: &Path) -> Result<Part> {
    let manifest_path = dir.join(PART_MANIFEST);
    if !manifest_path.exists() {
        return Err(Error::PartMismatch {
            path: dir.to_path_buf(),
            message: "is not a complete atlas part (no part.json): write it with `linksmith atlas generate --shard I/N`".into(),
        });
    }
    let manifest = read_part_manifest(&manifest_path)?;
    let layout = manifest.options.layout;
    if manifest.format_version != layout.format_version()
        || manifest.generator_revision != GENERATOR_REVISION
        || manifest.chunk_size != CHUNK_SIZE
    {
        return Err(Error::PartMismatch {
            path: dir.to_path_buf(),
            message: format!(
                "was written by atlas format {} generator revision {} with chunks of {}; this build has {} ({} layout), {GENERATOR_REVISION} and {CHUNK_SIZE}: regenerate it",
                manifest.format_version,
                manifest.generator_revision,
                manifest.chunk_size,
                layout.format_version(),
                layout
            ),
        });
    }
    let chunks = (manifest.chunks[1] - manifest.chunks[0]) as usize;
    let map = |relative: &str, field: &Field, count: usize| -> Result<Mmap> {
        let path = dir.join(relative);
        let file = std::fs::File::open(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::MissingShardFile { path: path.clone() },
            _ => Error::io(&path, e),
        })?;
        // SAFETY: parts are written once into a temporary directory and renamed into place;
        // nothing writes them afterwards (as for atlas shards).
        let map = unsafe { Mmap::map(&file) }.map_err(|e| Error::io(&path, e))?;
        format::check_file(&path, field, count, &map)?;
        let expected = manifest
            .files
            .get(relative)
            .ok_or_else(|| Error::PartMismatch {
                path: manifest_path.clone(),
                message: format!("lists no checksum for {relative}"),
            })?;
        let found = format::data_checksum(&map);
        if found != expected.crc32 {
            return Err(Error::Checksum {
                path,
                expected: expected.crc32,
                found,
            });
        }
        if !(map.as_ptr() as usize + HEADER_BYTES).is_multiple_of(8) {
            return Err(Error::ShardHeader {
                path,
                message: "data is not 8-byte aligned in memory".into(),
            });
        }
        Ok(map)
    };
    let rows = layout
        .fields()
        .iter()
        .map(|field| {
            map(
                &format!("{ROWS_DIR}/{}", field.file),
                field,
                chunks * CHUNK_SIZE,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let stats = map(STATS_FIELD.file, &STATS_FIELD, chunks)?;
    Ok(Part {
        dir: dir.to_path_buf(),
        manifest,
        rows,
        stats,
    })
}

impl Part {
    fn data<T: bytemuck::Pod>(&self, field: usize) -> &[T] {
        bytemuck::cast_slice(&self.rows[field][HEADER_BYTES..])
    }

    /// Chunk `c` as the generator made it.
    fn chunk(&self, c: u64) -> ChunkOutput {
        let k = (c - self.manifest.chunks[0]) as usize;
        let rows = k * CHUNK_SIZE..(k + 1) * CHUNK_SIZE;
        let hashes: &[u64] = self.data(slot::IDS);
        let joints: &[u8] = self.data(slot::JOINTS);
        let ground: &[[u8; MAX_JOINTS]] = self.data(slot::GROUND);
        let adjacency: &[[u32; MAX_JOINTS]] = self.data(slot::ADJACENCY);
        let positions: &[[[f32; 2]; MAX_JOINTS]] = self.data(slot::POSITIONS);
        let frames: &[[f64; 3]] = self.data(slot::FRAMES);
        let curve = |r: usize| match self.manifest.options.layout {
            Layout::Full => {
                let curves: &[[f32; 2]] = self.data(slot::CURVE);
                let points = format::CURVE_POINTS;
                RecordCurve::Full(curves[r * points..(r + 1) * points].into())
            }
            Layout::Compact => {
                let scans: &[[half::f16; 2]] = self.data(slot::CURVE);
                let points = format::SCAN_POINTS;
                RecordCurve::Scan(scans[r * points..(r + 1) * points].into())
            }
        };
        let records = rows
            .map(|r| Record {
                n: joints[r],
                ground: ground[r],
                adjacency: adjacency[r],
                positions: positions[r],
                curve: curve(r),
                frame: frames[r],
                hash: hashes[r],
            })
            .collect();
        let all: &[u64] = bytemuck::cast_slice(&self.stats[HEADER_BYTES..]);
        let per_chunk = (MAX_JOINTS + 1) * JointStatistics::COUNTERS;
        let mut stats = [JointStatistics::default(); MAX_JOINTS + 1];
        for (n, s) in stats.iter_mut().enumerate() {
            let at = k * per_chunk + n * JointStatistics::COUNTERS;
            *s = JointStatistics::from_counters(&all[at..at + JointStatistics::COUNTERS]);
        }
        ChunkOutput { records, stats }
    }
}

/// Merges part directories into an atlas at `dir`: the same bytes (shards and manifest) as
/// [`crate::generate`] of the parts' options writes. Every part file's checksum is verified
/// first. Chunks the parts do not hold (a merge running past them) are generated here, and
/// counted out of [`GenerateSummary::chunks_from_parts`]. Resumable like a generation.
pub fn merge_parts(
    dir: &Path,
    parts: &[PathBuf],
    progress: &dyn Fn(GenerateProgress),
    cancel: &AtomicBool,
) -> Result<GenerateSummary> {
    let set = PartSet::open(parts)?;
    let options = set.options().cloned().ok_or_else(|| Error::PartMismatch {
        path: dir.to_path_buf(),
        message: "no parts were given to merge".into(),
    })?;
    run_generation(dir, &options, Some(&set), progress, cancel)
}
