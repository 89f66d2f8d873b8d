//! Generating an atlas on disk: the parallel chunk pipeline, sharded atomic
//! writing, near-duplicate removal, progress, cancellation and resuming.
//!
//! Chunks of [`CHUNK_SIZE`] mechanisms are generated in parallel in windows and consumed in
//! chunk order, so the result depends only on the options (seed included), never on the
//! thread count. A shard is a fixed range of chunks ([`GenerateOptions::chunks_per_shard`]);
//! each is written into a temporary directory and renamed into place when complete, and the
//! generation state (`generation.json`, also atomically replaced) records the finished
//! shards. An interrupted run (Ctrl-C, crash, power loss) leaves complete shards and the
//! state file: running the same command again resumes after the last complete shard and
//! produces the same bytes as an uninterrupted run. The manifest is written last.

use std::collections::{BTreeMap, HashSet};
use std::fs::File;
use std::hash::{BuildHasherDefault, Hasher};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::format::{self, Field, HEADER_BYTES, Layout, MAX_JOINTS, npy_header, slot};
use crate::generator::{CHUNK_SIZE, ChunkOutput, Plan, Record, RecordCurve, Worker};
use crate::lock::DirLock;
use crate::manifest::{
    FORMAT_NAME, FileEntry, JointStatistics, MANIFEST_FILE, Manifest, ShardEntry, Source,
    SplitRule, Statistics,
};
use crate::options::GenerateOptions;
use crate::parts::PartSet;

/// Name of the generation state file of an unfinished atlas.
pub const STATE_FILE: &str = "generation.json";
/// Consecutive chunks that store nothing new before the generator gives up.
const BARREN_CHUNKS: usize = 16;
/// Directory of the shards inside an atlas.
pub const SHARDS_DIR: &str = "shards";

/// A progress report, sent after every window of chunks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerateProgress {
    /// Mechanisms stored so far (complete shards and the shard being written).
    pub done: usize,
    /// Mechanisms requested.
    pub total: usize,
    /// Mechanisms that were already there when this run started (resume).
    pub resumed: usize,
    /// Time since this run started.
    pub elapsed: Duration,
    /// Position sets started in this run.
    pub position_sets: u64,
    /// Mechanisms stored in this run.
    pub accepted: u64,
}

impl GenerateProgress {
    /// Mechanisms stored per second in this run.
    pub fn rate(&self) -> f64 {
        (self.done - self.resumed) as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }

    /// Stored mechanisms per position set started, in this run.
    pub fn acceptance_rate(&self) -> f64 {
        if self.position_sets == 0 {
            0.0
        } else {
            self.accepted as f64 / self.position_sets as f64
        }
    }
}

/// What a finished generation did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GenerateSummary {
    /// Mechanisms in the atlas.
    pub count: usize,
    /// Mechanisms that were already there (resumed generation), 0 otherwise.
    pub resumed: usize,
    /// Shards written in all.
    pub shards: usize,
    /// Seconds this run took.
    pub seconds: f64,
    /// Mechanisms stored per second in this run.
    pub mechanisms_per_s: f64,
    /// Bytes of all shard files.
    pub bytes: u64,
    /// Counts and generator statistics of the whole atlas.
    pub statistics: Statistics,
    /// Chunks read from parts ([`crate::merge_parts`]); 0 for [`generate`].
    pub chunks_from_parts: u64,
}

/// The state of an unfinished generation (`generation.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    format: String,
    format_version: u32,
    options: GenerateOptions,
    chunk_size: usize,
    shards: Vec<ShardEntry>,
    statistics: Statistics,
}

/// A `HashSet<u64>` hasher for values that are hashes already.
#[derive(Default)]
struct PassThrough(u64);

impl Hasher for PassThrough {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ u64::from(b);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = v;
    }
}

type HashSet64 = HashSet<u64, BuildHasherDefault<PassThrough>>;

/// Generates an atlas of `options.count` mechanisms into `dir` (created if needed; it must
/// be empty, or hold an interrupted generation with the same options, which is resumed).
///
/// Holds the directory's lock ([`crate::DirLock`]) throughout: a second generation of the same
/// directory, in this process or another, waits for the first, then finds its complete atlas
/// ([`Error::OutputExists`]) or resumes what it left.
///
/// Runs on the current rayon pool. `progress` is called after every window of chunks from
/// the calling thread; `cancel` is polled between windows: when set, the shard being
/// written is discarded and [`Error::Cancelled`] returned (the run can be resumed).
pub fn generate(
    dir: &Path,
    options: &GenerateOptions,
    progress: &dyn Fn(GenerateProgress),
    cancel: &AtomicBool,
) -> Result<GenerateSummary> {
    run_generation(dir, options, None, progress, cancel)
}

/// The generation loop of [`generate`] and of [`crate::merge_parts`]: chunks come from
/// `parts` where they hold them whole, and are generated here otherwise (a part holds every
/// chunk it covers in full, which is exactly what generating that chunk here would give).
pub(crate) fn run_generation(
    dir: &Path,
    options: &GenerateOptions,
    parts: Option<&PartSet>,
    progress: &dyn Fn(GenerateProgress),
    cancel: &AtomicBool,
) -> Result<GenerateSummary> {
    options.validate()?;
    // Another generation of this directory finishes (or stops) first.
    let _lock = DirLock::acquire(dir, &|_| {})?;
    let start = Instant::now();
    let state_path = dir.join(STATE_FILE);
    let shards_dir = dir.join(SHARDS_DIR);
    if dir.join(MANIFEST_FILE).exists() {
        return Err(Error::OutputExists {
            dir: dir.to_path_buf(),
            message: "already holds a complete atlas (manifest.json); choose another directory or remove it".into(),
        });
    }
    let mut state = if state_path.exists() {
        let text = std::fs::read_to_string(&state_path).map_err(|e| Error::io(&state_path, e))?;
        let state: State = serde_json::from_str(&text).map_err(|e| Error::Manifest {
            path: state_path.clone(),
            message: e.to_string(),
        })?;
        // Options first: a different layout is named as such.
        if state.options != *options {
            return Err(Error::ResumeMismatch {
                dir: dir.to_path_buf(),
                message: describe_difference(&state.options, options),
            });
        }
        if state.format_version != options.layout.format_version() || state.chunk_size != CHUNK_SIZE
        {
            return Err(Error::ResumeMismatch {
                dir: dir.to_path_buf(),
                message: format!(
                    "it was started by format version {} with chunks of {}",
                    state.format_version, state.chunk_size
                ),
            });
        }
        state
    } else {
        require_empty(dir, "is not empty and holds no atlas generation to resume")?;
        State {
            format: FORMAT_NAME.into(),
            format_version: options.layout.format_version(),
            options: options.clone(),
            chunk_size: CHUNK_SIZE,
            shards: Vec::new(),
            statistics: Statistics::default(),
        }
    };
    std::fs::create_dir_all(&shards_dir).map_err(|e| Error::io(&shards_dir, e))?;
    remove_temporaries(&shards_dir)?;
    if state.shards.is_empty() {
        write_state(&state_path, &state)?;
    }

    // Resume: check the finished shards and rebuild the duplicate filter from their curves
    // (full) or their stored hashes (compact).
    let mut seen = HashSet64::default();
    let layout = options.layout;
    for entry in &state.shards {
        let hash_source = check_shard_files(&shards_dir, entry, layout)?;
        if options.deduplicate {
            let data = &hash_source[HEADER_BYTES..];
            match layout {
                Layout::Full => {
                    let ws = crate::shape::ShapeWorkspace::default();
                    let curves: &[[f32; 2]] = bytemuck::cast_slice(data);
                    for curve in curves.chunks_exact(format::CURVE_POINTS) {
                        seen.insert(ws.duplicate_hash(curve, options.duplicate_resolution));
                    }
                }
                Layout::Compact => {
                    seen.extend(
                        data.chunks_exact(8)
                            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes"))),
                    );
                }
            }
        }
    }
    let resumed: usize = state.shards.iter().map(|s| s.count).sum();
    let mut done = resumed;
    let plan = Plan::new(options);
    let window = (rayon::current_num_threads() * 2).max(2);
    let mut run_position_sets = 0u64;
    let mut run_accepted = 0u64;
    let mut barren = 0usize;
    let from_parts = std::sync::atomic::AtomicU64::new(0);

    while done < options.count {
        let shard_no = state.shards.len();
        let first_chunk = (shard_no * options.chunks_per_shard) as u64;
        let end_chunk = first_chunk + options.chunks_per_shard as u64;
        let mut writer = ShardWriter::create(&shards_dir, shard_no, done, layout)?;
        let mut shard_stats = Statistics::default();
        let mut chunk = first_chunk;
        while chunk < end_chunk && done + writer.count < options.count {
            if cancel.load(Ordering::Relaxed) {
                writer.discard();
                return Err(Error::Cancelled {
                    dir: dir.to_path_buf(),
                    written: done,
                });
            }
            // Chunks needed if nothing were rejected as a duplicate; the last one is cut to
            // the mechanisms still missing (its records are a prefix of the full chunk's).
            let missing = options.count - done - writer.count;
            let needed = missing.div_ceil(CHUNK_SIZE) as u64;
            let last = (chunk + needed.min(window as u64)).min(end_chunk);
            let jobs: Vec<(u64, usize)> = (chunk..last)
                .map(|c| {
                    let before = ((c - chunk) as usize) * CHUNK_SIZE;
                    (c, missing.saturating_sub(before).min(CHUNK_SIZE))
                })
                .collect();
            let outputs: Vec<ChunkOutput> = jobs
                .par_iter()
                .map_init(Worker::default, |worker, &(c, len)| {
                    // A cut chunk is a prefix of the whole one, but its counters are not.
                    let read = parts.filter(|_| len == CHUNK_SIZE).and_then(|p| p.chunk(c));
                    match read {
                        Some(output) => {
                            from_parts.fetch_add(1, Ordering::Relaxed);
                            output
                        }
                        None => plan.chunk(c, len, worker),
                    }
                })
                .collect();
            for (&(c, len), output) in jobs.iter().zip(outputs) {
                let written_before = writer.count;
                let mut prefix_stats = output.stats;
                let mut generated = len;
                let mut new_stats = output.stats;
                let mut records = output.records;
                let mut consumed = 0;
                loop {
                    for (n, s) in new_stats.iter().enumerate() {
                        if s.position_sets > 0 || s.topologies > 0 {
                            shard_stats.generator.entry(n).or_default().add(s);
                            run_position_sets += s.position_sets;
                        }
                    }
                    for record in &records[consumed..] {
                        let n = record.n as usize;
                        let entry = shard_stats.generator.entry(n).or_default();
                        if done + writer.count >= options.count {
                            entry.surplus += 1;
                            continue;
                        }
                        if options.deduplicate && !seen.insert(record.hash) {
                            entry.duplicates += 1;
                            continue;
                        }
                        entry.accepted += 1;
                        run_accepted += 1;
                        *shard_stats.counts_by_joints.entry(n).or_default() += 1;
                        let grounds = record.ground[..n].iter().filter(|g| **g != 0).count();
                        *shard_stats.ground_joints.entry(grounds).or_default() += 1;
                        writer.push((done + writer.count) as u64, record)?;
                    }
                    consumed = records.len();
                    // A cut chunk that fell short (duplicates): continue its stream exactly
                    // as far as needed, counting only the extra work, so the result and the
                    // statistics do not depend on how chunks were grouped into windows.
                    let missing = options.count - (done + writer.count).min(options.count);
                    if missing == 0 || generated >= CHUNK_SIZE {
                        break;
                    }
                    generated = (generated + missing).min(CHUNK_SIZE);
                    let longer = plan.chunk(c, generated, &mut Worker::default());
                    new_stats = longer.stats;
                    for (e, s) in new_stats.iter_mut().zip(&prefix_stats) {
                        e.subtract(s);
                    }
                    prefix_stats = longer.stats;
                    records = longer.records;
                }
                barren = if writer.count == written_before {
                    barren + 1
                } else {
                    0
                };
                if barren >= BARREN_CHUNKS {
                    let written = done + writer.count;
                    writer.discard();
                    return Err(Error::Exhausted {
                        dir: dir.to_path_buf(),
                        written,
                        chunks: barren,
                    });
                }
            }
            chunk = last;
            progress(GenerateProgress {
                done: done + writer.count,
                total: options.count,
                resumed,
                elapsed: start.elapsed(),
                position_sets: run_position_sets,
                accepted: run_accepted,
            });
        }
        let mut entry = writer.finish()?;
        entry.chunks = [first_chunk, chunk];
        done += entry.count;
        state.statistics.add(&shard_stats);
        state.shards.push(entry);
        write_state(&state_path, &state)?;
    }

    let manifest = Manifest {
        format: FORMAT_NAME.into(),
        format_version: layout.format_version(),
        layout,
        created_by: format!("linksmith-atlas {}", env!("CARGO_PKG_VERSION")),
        count: done,
        max_joints: MAX_JOINTS,
        curve_points: format::CURVE_POINTS,
        source: Source::Generated {
            options: options.clone(),
            chunk_size: CHUNK_SIZE,
        },
        statistics: state.statistics.clone(),
        split: SplitRule::default(),
        shards: state.shards.clone(),
    };
    write_manifest(dir, &manifest)?;
    std::fs::remove_file(&state_path).map_err(|e| Error::io(&state_path, e))?;
    let seconds = start.elapsed().as_secs_f64();
    Ok(GenerateSummary {
        count: done,
        resumed,
        shards: manifest.shards.len(),
        seconds,
        mechanisms_per_s: (done - resumed) as f64 / seconds.max(1e-9),
        bytes: manifest.total_bytes(),
        statistics: manifest.statistics,
        chunks_from_parts: from_parts.into_inner(),
    })
}

pub(crate) fn describe_difference(old: &GenerateOptions, new: &GenerateOptions) -> String {
    let old = serde_json::to_value(old).unwrap_or_default();
    let new = serde_json::to_value(new).unwrap_or_default();
    let mut differences = Vec::new();
    if let (Some(a), Some(b)) = (old.as_object(), new.as_object()) {
        for (key, value) in a {
            if b.get(key) != Some(value) {
                differences.push(format!(
                    "{key} was {value}, now {}",
                    b.get(key).cloned().unwrap_or_default()
                ));
            }
        }
    }
    differences.join("; ")
}

/// [`Error::OutputExists`] with `message` unless `dir` is missing or empty.
pub(crate) fn require_empty(dir: &Path, message: &str) -> Result<()> {
    if dir.exists() {
        let mut entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        if entries.next().is_some() {
            return Err(Error::OutputExists {
                dir: dir.to_path_buf(),
                message: message.into(),
            });
        }
    }
    Ok(())
}

pub(crate) fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<()> {
    let text = serde_json::to_string_pretty(manifest).expect("the manifest serialises");
    format::write_atomic(&dir.join(MANIFEST_FILE), text.as_bytes())
}

fn write_state(path: &Path, state: &State) -> Result<()> {
    let text = serde_json::to_string_pretty(state).expect("the state serialises");
    format::write_atomic(path, text.as_bytes())
}

/// Removes the temporary directories of shards that were being written when a run stopped.
pub(crate) fn remove_temporaries(shards_dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(shards_dir).map_err(|e| Error::io(shards_dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(shards_dir, e))?;
        if entry.file_name().to_string_lossy().starts_with(".tmp-") {
            std::fs::remove_dir_all(entry.path()).map_err(|e| Error::io(entry.path(), e))?;
        }
    }
    Ok(())
}

/// Checks a finished shard's file sizes and headers (resume) and returns the file the
/// duplicate hashes come from: the curves (full) or the hashes (compact).
fn check_shard_files(shards_dir: &Path, entry: &ShardEntry, layout: Layout) -> Result<Vec<u8>> {
    let dir = shards_dir.join(&entry.name);
    let hash_slot = match layout {
        Layout::Full => slot::CURVE,
        Layout::Compact => slot::HASHES,
    };
    let mut curves = Vec::new();
    for (k, &field) in layout.fields().iter().enumerate() {
        let path = dir.join(field.file);
        if !path.exists() {
            return Err(Error::MissingShardFile { path });
        }
        let len = std::fs::metadata(&path)
            .map_err(|e| Error::io(&path, e))?
            .len();
        if len != field.file_bytes(entry.count) {
            return Err(Error::ShardSize {
                path,
                expected: field.file_bytes(entry.count),
                found: len,
            });
        }
        if k == hash_slot {
            curves = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
            format::check_file(&path, &field, entry.count, &curves)?;
        }
    }
    Ok(curves)
}

/// Name of shard number `k`.
pub(crate) fn shard_name(k: usize) -> String {
    format!("{k:05}")
}

/// Streams one shard's rows into a temporary directory; `finish` writes the headers, syncs
/// and renames the directory into place.
pub(crate) struct ShardWriter {
    temp: PathBuf,
    target: PathBuf,
    name: String,
    first_index: usize,
    count: usize,
    layout: Layout,
    fields: &'static [Field],
    files: Vec<(BufWriter<File>, crc32fast::Hasher)>,
}

impl ShardWriter {
    pub fn create(
        shards_dir: &Path,
        number: usize,
        first_index: usize,
        layout: Layout,
    ) -> Result<Self> {
        Self::create_named(shards_dir, shard_name(number), first_index, layout)
    }

    /// A shard directory `name` under `shards_dir`.
    pub fn create_named(
        shards_dir: &Path,
        name: String,
        first_index: usize,
        layout: Layout,
    ) -> Result<Self> {
        let fields = layout.fields();
        let temp = shards_dir.join(format!(".tmp-{name}"));
        let target = shards_dir.join(&name);
        if target.exists() {
            std::fs::remove_dir_all(&target).map_err(|e| Error::io(&target, e))?;
        }
        std::fs::create_dir_all(&temp).map_err(|e| Error::io(&temp, e))?;
        let mut files = Vec::with_capacity(fields.len());
        for field in fields {
            let path = temp.join(field.file);
            let file = File::create(&path).map_err(|e| Error::io(&path, e))?;
            let mut writer = BufWriter::with_capacity(1 << 18, file);
            writer
                .write_all(&npy_header(field, 0))
                .map_err(|e| Error::io(&path, e))?;
            files.push((writer, crc32fast::Hasher::new()));
        }
        Ok(Self {
            temp,
            target,
            name,
            first_index,
            count: 0,
            layout,
            fields,
            files,
        })
    }

    fn put(&mut self, field: usize, bytes: &[u8]) -> Result<()> {
        let (writer, crc) = &mut self.files[field];
        crc.update(bytes);
        writer
            .write_all(bytes)
            .map_err(|e| Error::io(self.temp.join(self.fields[field].file), e))
    }

    /// Appends one mechanism. A full-layout writer needs the record's full curve, which only
    /// a compact part lacks (and parts are merged into their own layout only).
    pub fn push(&mut self, id: u64, r: &Record) -> Result<()> {
        self.put_common(id, r.n, &r.ground, &r.adjacency, &r.positions)?;
        match (self.layout, &r.curve) {
            (Layout::Full, RecordCurve::Full(curve)) => {
                debug_assert_eq!(curve.len(), format::CURVE_POINTS);
                let bytes: Vec<u8> = curve
                    .iter()
                    .flatten()
                    .flat_map(|v| v.to_le_bytes())
                    .collect();
                self.put(slot::CURVE, &bytes)?;
            }
            (Layout::Full, RecordCurve::Scan(_)) => {
                return Err(Error::PartMismatch {
                    path: self.temp.clone(),
                    message: "a compact part's rows cannot be written into a full atlas".into(),
                });
            }
            (Layout::Compact, curve) => {
                let scan: Vec<u8> = curve
                    .scan()
                    .iter()
                    .flatten()
                    .flat_map(|v| v.to_le_bytes())
                    .collect();
                self.put(slot::CURVE, &scan)?;
            }
        }
        let frame: Vec<u8> = r.frame.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.put(slot::FRAMES, &frame)?;
        if self.layout == Layout::Compact {
            self.put(slot::HASHES, &r.hash.to_le_bytes())?;
        }
        self.count += 1;
        Ok(())
    }

    fn put_common(
        &mut self,
        id: u64,
        n: u8,
        ground: &[u8; MAX_JOINTS],
        adjacency: &[u32; MAX_JOINTS],
        positions: &[[f32; 2]; MAX_JOINTS],
    ) -> Result<()> {
        self.put(slot::IDS, &id.to_le_bytes())?;
        self.put(slot::JOINTS, &[n])?;
        self.put(slot::GROUND, ground)?;
        let adjacency: Vec<u8> = adjacency.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.put(slot::ADJACENCY, &adjacency)?;
        let positions: Vec<u8> = positions
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        self.put(slot::POSITIONS, &positions)
    }

    /// Mechanisms written so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Writes the headers, syncs the files and moves the shard into place.
    pub fn finish(self) -> Result<ShardEntry> {
        let mut files = BTreeMap::new();
        for (field, (writer, crc)) in self.fields.iter().zip(self.files) {
            let path = self.temp.join(field.file);
            let io = |e: std::io::Error| Error::io(&path, e);
            let mut file = writer.into_inner().map_err(|e| io(e.into_error()))?;
            file.seek(SeekFrom::Start(0)).map_err(io)?;
            file.write_all(&npy_header(field, self.count)).map_err(io)?;
            file.sync_all().map_err(io)?;
            files.insert(
                field.file.to_string(),
                FileEntry {
                    bytes: field.file_bytes(self.count),
                    crc32: crc.finalize(),
                },
            );
        }
        if let Ok(dir) = File::open(&self.temp) {
            let _ = dir.sync_all();
        }
        std::fs::rename(&self.temp, &self.target).map_err(|e| Error::io(&self.target, e))?;
        Ok(ShardEntry {
            name: self.name,
            first_index: self.first_index,
            count: self.count,
            chunks: [0, 0],
            files,
        })
    }

    /// Deletes the temporary directory.
    pub fn discard(self) {
        let temp = self.temp.clone();
        drop(self.files);
        let _ = std::fs::remove_dir_all(temp);
    }
}

impl JointStatistics {
    pub(crate) fn subtract(&mut self, other: &JointStatistics) {
        self.topologies -= other.topologies;
        self.position_sets -= other.position_sets;
        self.joint_samples -= other.joint_samples;
        self.unplaceable -= other.unplaceable;
        self.too_small -= other.too_small;
        self.near_circle -= other.near_circle;
        self.invalid -= other.invalid;
        self.locked -= other.locked;
        self.duplicates -= other.duplicates;
        self.surplus -= other.surplus;
        self.accepted -= other.accepted;
    }
}
