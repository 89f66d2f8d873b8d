//! The embedding index: one unit embedding per atlas mechanism, stored as a raw
//! little-endian `f16` or `f32` matrix beside a JSON header, memory-mapped for search.
//!
//! Search is an exact cosine top-k: a parallel scan in blocks (each block converted to
//! `f32` once and scored against every query variant), a bounded heap per block, merged.
//! The result does not depend on the thread count (ties break on the atlas index).

use std::cmp::Ordering as CmpOrdering;
use std::collections::BinaryHeap;
use std::path::{Path, PathBuf};

use half::f16;
use half::slice::HalfFloatSliceExt;
use memmap2::Mmap;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::checkpoint::write_atomic;
use crate::{Error, Result};

/// Header file name inside an index directory.
pub const HEADER_FILE: &str = "index.json";
/// Matrix file name inside an index directory.
pub const MATRIX_FILE: &str = "embeddings.bin";
const FORMAT: &str = "linksmith-embeddings";
const FORMAT_VERSION: u32 = 1;

/// Storage type of the embeddings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum IndexDtype {
    /// Half precision (2 bytes per value; the default).
    #[default]
    F16,
    /// Single precision.
    F32,
}

impl std::str::FromStr for IndexDtype {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "f16" => Ok(IndexDtype::F16),
            "f32" => Ok(IndexDtype::F32),
            other => Err(format!("unknown dtype {other:?} (f16 or f32)")),
        }
    }
}

impl IndexDtype {
    fn bytes(self) -> usize {
        match self {
            IndexDtype::F16 => 2,
            IndexDtype::F32 => 4,
        }
    }
}

/// What the index rows embed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum IndexSource {
    /// The mechanism encoder on each atlas mechanism (the paper's index).
    Mechanism,
    /// The full-curve encoder on each atlas mechanism's stored curve (the default: at the
    /// CPU training budget its recall is far higher; see the crate README).
    #[default]
    Curve,
}

impl std::str::FromStr for IndexSource {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "mechanism" => Ok(IndexSource::Mechanism),
            "curve" => Ok(IndexSource::Curve),
            other => Err(format!(
                "unknown index source {other:?} (mechanism or curve)"
            )),
        }
    }
}

/// The JSON header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndexHeader {
    /// Always `linksmith-embeddings`.
    pub format: String,
    /// Format version.
    pub format_version: u32,
    /// Rows (atlas mechanisms).
    pub count: usize,
    /// Embedding dimension.
    pub dim: usize,
    /// Storage type.
    pub dtype: IndexDtype,
    /// Fingerprint of the model weights the embeddings came from.
    pub model_fingerprint: String,
    /// Number of mechanisms of the atlas it indexes.
    pub atlas_count: usize,
    /// What the rows embed.
    #[serde(default)]
    pub source: IndexSource,
    /// Atlas index of the first row: 0 for a whole index, the start of its rows for a
    /// shard of one (`index --shard I/N`, joined by [`merge_indexes`]).
    #[serde(default)]
    pub first_row: usize,
}

/// Where the index of `model_fingerprint` (rows of `source`) for the atlas in `atlas_dir`
/// lives by default.
pub fn default_index_dir(
    atlas_dir: &Path,
    model_fingerprint: &str,
    source: IndexSource,
) -> PathBuf {
    match source {
        IndexSource::Mechanism => atlas_dir.join(format!("embeddings-{model_fingerprint}")),
        IndexSource::Curve => atlas_dir.join(format!("embeddings-{model_fingerprint}-curves")),
    }
}

enum Storage {
    Mapped(Mmap),
    Owned(Vec<u8>),
}

/// An opened index.
pub struct EmbeddingIndex {
    header: IndexHeader,
    storage: Storage,
}

impl std::fmt::Debug for EmbeddingIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmbeddingIndex")
            .field("header", &self.header)
            .finish()
    }
}

/// Writes an index incrementally (rows in order), then publishes it atomically.
pub struct IndexWriter {
    dir: PathBuf,
    header: IndexHeader,
    file: std::io::BufWriter<std::fs::File>,
    tmp: PathBuf,
    written: usize,
}

impl IndexWriter {
    /// Starts an index of `header.count` rows in `dir`.
    pub fn create(dir: &Path, header: IndexHeader) -> Result<IndexWriter> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let tmp = dir.join(format!("{MATRIX_FILE}.tmp"));
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(IndexWriter {
            dir: dir.to_path_buf(),
            header,
            file: std::io::BufWriter::new(file),
            tmp,
            written: 0,
        })
    }

    /// Appends rows (`rows.len()` a multiple of the dimension).
    pub fn push(&mut self, rows: &[f32]) -> Result<()> {
        use std::io::Write;
        self.file
            .write_all(&encode_rows(rows, self.header.dtype))
            .map_err(|e| Error::io(&self.tmp, e))?;
        self.written += rows.len() / self.header.dim;
        Ok(())
    }

    /// Finishes: checks the row count, renames the matrix, writes the header last.
    pub fn finish(self) -> Result<()> {
        use std::io::Write;
        if self.written != self.header.count {
            return Err(Error::Index(format!(
                "wrote {} rows, expected {}",
                self.written, self.header.count
            )));
        }
        let mut file = self.file;
        file.flush().map_err(|e| Error::io(&self.tmp, e))?;
        drop(file);
        let matrix = self.dir.join(MATRIX_FILE);
        std::fs::rename(&self.tmp, &matrix).map_err(|e| Error::io(&matrix, e))?;
        let json = serde_json::to_vec_pretty(&self.header).expect("header serialises");
        write_atomic(&self.dir.join(HEADER_FILE), &json)
    }
}

/// How an index is stored and what it embeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct IndexOptions {
    /// Storage type.
    pub dtype: IndexDtype,
    /// What the rows embed.
    pub source: IndexSource,
}

/// Rows embedded per batch when building an index.
const BUILD_CHUNK: usize = 8192;

/// The atlas rows of shard `shard` of an index over `atlas_len` mechanisms: whole build
/// batches, so a shard's rows are embedded in the very batches a whole build uses (and come
/// out bit for bit the same).
pub fn shard_rows(atlas_len: usize, shard: linksmith_atlas::ShardSpec) -> std::ops::Range<usize> {
    let batches = shard.range(atlas_len.div_ceil(BUILD_CHUNK));
    (batches.start * BUILD_CHUNK).min(atlas_len)..(batches.end * BUILD_CHUNK).min(atlas_len)
}

/// Embeds every mechanism of `atlas` with `encoder` into an index in `dir` (published
/// atomically at the end); with `shard`, only that shard's rows ([`shard_rows`]).
/// `progress` gets the rows done so far; `cancel` stops early with an error and no index.
#[allow(clippy::too_many_arguments)]
pub fn build_index(
    atlas: &linksmith_atlas::Atlas,
    encoder: &crate::Encoder,
    fingerprint: &str,
    dir: &Path,
    options: IndexOptions,
    shard: Option<linksmith_atlas::ShardSpec>,
    progress: &dyn Fn(usize),
    cancel: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    let IndexOptions { dtype, source } = options;
    let rows = shard.map_or(0..atlas.len(), |s| shard_rows(atlas.len(), s));
    if rows.is_empty() {
        return Err(Error::Index(format!(
            "shard {} of an index of {} mechanisms holds no rows (batches of {BUILD_CHUNK}): use fewer shards",
            shard.map(|s| s.to_string()).unwrap_or_default(),
            atlas.len()
        )));
    }
    let header = IndexHeader {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        count: rows.len(),
        dim: encoder.dim(),
        dtype,
        model_fingerprint: fingerprint.to_string(),
        atlas_count: atlas.len(),
        source,
        first_row: rows.start,
    };
    let mut writer = IndexWriter::create(dir, header)?;
    let mut done = rows.start;
    while done < rows.end {
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            let _ = std::fs::remove_file(&writer.tmp);
            return Err(Error::Index("cancelled; no index was written".into()));
        }
        let end = (done + BUILD_CHUNK).min(rows.end);
        let batch: Vec<usize> = (done..end).collect();
        let embeddings = match source {
            IndexSource::Mechanism => encoder.embed_mechanisms(atlas, &batch),
            IndexSource::Curve => {
                // In parallel: a compact atlas recomputes each curve by simulation.
                let curves: Vec<Vec<[f64; 2]>> = batch
                    .par_iter()
                    .map(|&i| crate::batch::atlas_curve_f64(atlas, i))
                    .collect();
                encoder.embed_full(&curves)
            }
        };
        writer.push(&embeddings)?;
        done = end;
        progress(done - rows.start);
    }
    writer.finish()
}

/// Joins index shards (`build_index` with a shard each, given in any order) into one index
/// in `dir`: the bytes a whole build writes. The shards must be of one model, atlas, dtype
/// and source, and cover the atlas's rows exactly once.
pub fn merge_indexes(parts: &[PathBuf], dir: &Path) -> Result<()> {
    let mut opened = parts
        .iter()
        .map(|p| EmbeddingIndex::open(p).map(|i| (p.clone(), i)))
        .collect::<Result<Vec<_>>>()?;
    opened.sort_by_key(|(_, i)| i.header.first_row);
    let Some((first_dir, first)) = opened.first() else {
        return Err(Error::Index("no index shards were given to merge".into()));
    };
    let base = first.header.clone();
    let mut next = 0;
    for (path, index) in &opened {
        let h = &index.header;
        let same = IndexHeader {
            count: base.count,
            first_row: base.first_row,
            ..h.clone()
        };
        if same != base {
            return Err(Error::Index(format!(
                "{}: a shard of another index than {} (model {}, atlas of {}, {:?}, {:?}; against model {}, atlas of {}, {:?}, {:?})",
                path.display(),
                first_dir.display(),
                h.model_fingerprint,
                h.atlas_count,
                h.dtype,
                h.source,
                base.model_fingerprint,
                base.atlas_count,
                base.dtype,
                base.source
            )));
        }
        if h.first_row != next {
            return Err(Error::Index(format!(
                "{}: starts at row {}, but the shards before it end at row {next} ({}): give every shard once",
                path.display(),
                h.first_row,
                if h.first_row < next { "overlap" } else { "gap" }
            )));
        }
        next += h.count;
    }
    if next != base.atlas_count {
        return Err(Error::Index(format!(
            "the shards cover rows 0..{next} of an atlas of {}: a shard is missing",
            base.atlas_count
        )));
    }
    let header = IndexHeader {
        count: base.atlas_count,
        first_row: 0,
        ..base
    };
    let mut writer = IndexWriter::create(dir, header)?;
    for (_, index) in &opened {
        use std::io::Write;
        writer
            .file
            .write_all(index.bytes())
            .map_err(|e| Error::io(&writer.tmp, e))?;
        writer.written += index.header.count;
    }
    writer.finish()
}

/// One search hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Row (atlas index).
    pub row: usize,
    /// Best cosine similarity over the query variants.
    pub similarity: f32,
    /// Which query variant gave it.
    pub variant: usize,
}

#[derive(PartialEq)]
struct HeapEntry(Hit);

impl Eq for HeapEntry {}

impl PartialOrd for HeapEntry {
    fn partial_cmp(&self, other: &Self) -> Option<CmpOrdering> {
        Some(self.cmp(other))
    }
}

impl Ord for HeapEntry {
    /// "Greater" = worse, so the max-heap's top is the worst kept hit.
    fn cmp(&self, other: &Self) -> CmpOrdering {
        other
            .0
            .similarity
            .total_cmp(&self.0.similarity)
            .then(self.0.row.cmp(&other.0.row))
    }
}

const BLOCK_ROWS: usize = 4096;

impl EmbeddingIndex {
    /// Opens (memory-maps) the index in `dir`.
    pub fn open(dir: &Path) -> Result<EmbeddingIndex> {
        let header_path = dir.join(HEADER_FILE);
        let text = std::fs::read_to_string(&header_path).map_err(|e| Error::io(&header_path, e))?;
        let header: IndexHeader = serde_json::from_str(&text)
            .map_err(|e| Error::Index(format!("{}: {e}", header_path.display())))?;
        if header.format != FORMAT || header.format_version != FORMAT_VERSION {
            return Err(Error::Index(format!(
                "{}: not a version {FORMAT_VERSION} {FORMAT} header",
                header_path.display()
            )));
        }
        let path = dir.join(MATRIX_FILE);
        let file = std::fs::File::open(&path).map_err(|e| Error::io(&path, e))?;
        // SAFETY: the file is only read; the index is published by rename and never
        // modified in place, so the mapping stays valid while it is open.
        let map = unsafe { Mmap::map(&file) }.map_err(|e| Error::io(&path, e))?;
        let expected = header.count * header.dim * header.dtype.bytes();
        if map.len() != expected {
            return Err(Error::Index(format!(
                "{}: {} bytes, expected {expected} for {} rows of {} {:?} (truncated or from another build)",
                path.display(),
                map.len(),
                header.count,
                header.dim,
                header.dtype
            )));
        }
        Ok(EmbeddingIndex {
            header,
            storage: Storage::Mapped(map),
        })
    }

    /// An in-memory index of unit rows (for tests and synthetic benchmarks).
    pub fn from_rows(rows: &[f32], dim: usize, dtype: IndexDtype) -> EmbeddingIndex {
        let count = rows.len() / dim;
        let bytes = encode_rows(rows, dtype);
        EmbeddingIndex {
            header: IndexHeader {
                format: FORMAT.into(),
                format_version: FORMAT_VERSION,
                count,
                dim,
                dtype,
                model_fingerprint: String::new(),
                atlas_count: count,
                source: IndexSource::Mechanism,
                first_row: 0,
            },
            storage: Storage::Owned(bytes),
        }
    }

    /// The header.
    pub fn header(&self) -> &IndexHeader {
        &self.header
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.header.count
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.header.count == 0
    }

    fn bytes(&self) -> &[u8] {
        match &self.storage {
            Storage::Mapped(m) => m,
            Storage::Owned(v) => v,
        }
    }

    /// Rows `range` as `f32`, row-major, into `out`.
    pub(crate) fn block(&self, range: std::ops::Range<usize>, out: &mut Vec<f32>) {
        let dim = self.header.dim;
        let bytes = self.bytes();
        let width = self.header.dtype.bytes();
        let raw = &bytes[range.start * dim * width..range.end * dim * width];
        out.resize(range.len() * dim, 0.0);
        match self.header.dtype {
            IndexDtype::F16 => {
                let halves: Vec<f16> = raw
                    .chunks_exact(2)
                    .map(|b| f16::from_le_bytes([b[0], b[1]]))
                    .collect();
                halves.convert_to_f32_slice(out);
            }
            IndexDtype::F32 => {
                for (o, b) in out.iter_mut().zip(raw.chunks_exact(4)) {
                    *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                }
            }
        }
    }

    /// Row `row` as `f32`.
    pub fn row(&self, row: usize) -> Vec<f32> {
        let mut out = Vec::new();
        self.block(row..row + 1, &mut out);
        out
    }

    /// The `k` rows most similar to any of the query variants (`queries`: variants of
    /// `dim` values each), among rows that `keep` accepts, best first.
    pub fn search(
        &self,
        queries: &[f32],
        k: usize,
        keep: &(dyn Fn(usize) -> bool + Sync),
    ) -> Vec<Hit> {
        let dim = self.header.dim;
        let variants = queries.len() / dim;
        if k == 0 || variants == 0 {
            return Vec::new();
        }
        let scan = Scan {
            dim,
            queries,
            variants,
            k,
            keep,
        };
        let blocks = self.len().div_ceil(BLOCK_ROWS);
        let partial: Vec<Vec<Hit>> = (0..blocks)
            .into_par_iter()
            .map_init(Vec::new, |buffer, b| {
                let start = b * BLOCK_ROWS;
                let end = (start + BLOCK_ROWS).min(self.len());
                self.block(start..end, buffer);
                let mut heap: BinaryHeap<HeapEntry> = BinaryHeap::with_capacity(k + 1);
                scan_rows(&scan, buffer, start, &mut heap);
                heap.into_iter().map(|e| e.0).collect()
            })
            .collect();
        let mut all: Vec<Hit> = partial.into_iter().flatten().collect();
        all.sort_by(|a, b| {
            b.similarity
                .total_cmp(&a.similarity)
                .then(a.row.cmp(&b.row))
        });
        all.truncate(k);
        all
    }
}

/// Little-endian bytes of `rows` in `dtype`.
fn encode_rows(rows: &[f32], dtype: IndexDtype) -> Vec<u8> {
    match dtype {
        IndexDtype::F16 => rows
            .iter()
            .flat_map(|&v| f16::from_f32(v).to_le_bytes())
            .collect(),
        IndexDtype::F32 => rows.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

/// What the scan's inner loop compares every row with.
struct Scan<'a> {
    dim: usize,
    /// The query variants, `dim` values each.
    queries: &'a [f32],
    variants: usize,
    /// How many rows to keep.
    k: usize,
    keep: &'a (dyn Fn(usize) -> bool + Sync),
}

/// Pushes the rows of `buffer` (row `first` on) that can make the best `k` into `heap`, each
/// with its best query variant: the scan's inner loop. Compiled for AVX2 where the CPU has it
/// (twice the lanes for the products; no fused multiply-add, so the similarities, and with
/// them the candidates, are the same bit for bit either way).
fn scan_rows(scan: &Scan<'_>, buffer: &[f32], first: usize, heap: &mut BinaryHeap<HeapEntry>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { scan_rows_avx2(scan, buffer, first, heap) };
    }
    scan_rows_portable(scan, buffer, first, heap)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn scan_rows_avx2(scan: &Scan<'_>, buffer: &[f32], first: usize, heap: &mut BinaryHeap<HeapEntry>) {
    scan_rows_portable(scan, buffer, first, heap)
}

#[inline(always)]
fn scan_rows_portable(
    scan: &Scan<'_>,
    buffer: &[f32],
    first: usize,
    heap: &mut BinaryHeap<HeapEntry>,
) {
    let dim = scan.dim;
    for (offset, row_values) in buffer.chunks_exact(dim).enumerate() {
        let row = first + offset;
        let mut best = f32::NEG_INFINITY;
        let mut best_variant = 0;
        for v in 0..scan.variants {
            let s = dot(row_values, &scan.queries[v * dim..(v + 1) * dim]);
            if s > best {
                best = s;
                best_variant = v;
            }
        }
        if heap.len() == scan.k && heap.peek().is_some_and(|worst| worst.0.similarity >= best) {
            continue;
        }
        if !(scan.keep)(row) {
            continue;
        }
        heap.push(HeapEntry(Hit {
            row,
            similarity: best,
            variant: best_variant,
        }));
        if heap.len() > scan.k {
            heap.pop();
        }
    }
}

#[inline(always)]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    // Eight independent accumulators let the compiler vectorise the reduction; fixed-size
    // chunks leave it no bounds checks (indexing by `c * 8 + l` kept it scalar).
    let mut acc = [0.0f32; 8];
    let (a_chunks, a_rest) = a.as_chunks::<8>();
    let (b_chunks, b_rest) = b[..a.len()].as_chunks::<8>();
    for (x, y) in a_chunks.iter().zip(b_chunks) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut sum: f32 = acc.iter().sum();
    for (x, y) in a_rest.iter().zip(b_rest) {
        sum += x * y;
    }
    sum
}

/// `n` random unit rows of `dim` values (seeded), for this crate's search tests.
#[cfg(test)]
pub(crate) fn random_rows(n: usize, dim: usize, seed: u64) -> Vec<f32> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut rows = vec![0.0f32; n * dim];
    for r in rows.chunks_mut(dim) {
        for v in r.iter_mut() {
            *v = rng.random_range(-1.0..1.0);
        }
        let norm = r.iter().map(|v| v * v).sum::<f32>().sqrt();
        r.iter_mut().for_each(|v| *v /= norm);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scan's AVX2 build (where the CPU has it) keeps the same rows with the same
    /// similarities, bit for bit, as the portable one.
    #[test]
    fn the_avx2_scan_keeps_the_same_rows() {
        let (dim, rows) = (128, 3000);
        let buffer = random_rows(rows, dim, 21);
        let queries = random_rows(4, dim, 22);
        let keep = |row: usize| row % 7 != 3;
        let hits = |heap: BinaryHeap<HeapEntry>| -> Vec<(usize, u32, usize)> {
            let mut hits: Vec<_> = heap
                .into_iter()
                .map(|e| (e.0.row, e.0.similarity.to_bits(), e.0.variant))
                .collect();
            hits.sort_unstable();
            hits
        };
        let scan = Scan {
            dim,
            queries: &queries,
            variants: 4,
            k: 100,
            keep: &keep,
        };
        let (mut dispatched, mut portable) = (BinaryHeap::new(), BinaryHeap::new());
        scan_rows(&scan, &buffer, 500, &mut dispatched);
        scan_rows_portable(&scan, &buffer, 500, &mut portable);
        let (dispatched, portable) = (hits(dispatched), hits(portable));
        assert_eq!(dispatched.len(), 100);
        assert!(
            dispatched
                .iter()
                .all(|&(row, _, _)| row >= 500 && row % 7 != 3)
        );
        assert_eq!(dispatched, portable);
    }

    /// The dot product at every length around the lane width: the eight lanes summed in
    /// order, then the tail (the order that keeps the scan's scores, and so the retrieved
    /// candidates, the same as before it was vectorised), and close to an f64 sum.
    #[test]
    fn dot_sums_eight_lanes_then_the_tail() {
        for n in 0..27 {
            let a: Vec<f32> = (0..n).map(|i| (0.37 * i as f32).sin()).collect();
            let b: Vec<f32> = (0..n).map(|i| (0.11 * i as f32 + 1.0).cos()).collect();
            let mut lanes = [0.0f32; 8];
            let full = n / 8 * 8;
            for i in 0..full {
                lanes[i % 8] += a[i] * b[i];
            }
            let mut expected: f32 = lanes.iter().sum();
            for i in full..n {
                expected += a[i] * b[i];
            }
            assert_eq!(dot(&a, &b).to_bits(), expected.to_bits(), "length {n}");
            let exact: f64 = a
                .iter()
                .zip(&b)
                .map(|(x, y)| f64::from(*x) * f64::from(*y))
                .sum();
            assert!((f64::from(dot(&a, &b)) - exact).abs() < 1e-5, "length {n}");
        }
    }

    #[test]
    fn search_matches_brute_force_and_respects_the_filter() {
        let dim = 24;
        let rows = random_rows(10_000, dim, 1);
        let queries = random_rows(2, dim, 2);
        for dtype in [IndexDtype::F32, IndexDtype::F16] {
            let index = EmbeddingIndex::from_rows(&rows, dim, dtype);
            let keep = |r: usize| !r.is_multiple_of(3);
            let hits = index.search(&queries, 25, &keep);
            let mut brute: Vec<(usize, f32)> = (0..10_000)
                .filter(|&r| keep(r))
                .map(|r| {
                    let row = index.row(r);
                    let s = (0..2)
                        .map(|v| dot(&row, &queries[v * dim..(v + 1) * dim]))
                        .fold(f32::NEG_INFINITY, f32::max);
                    (r, s)
                })
                .collect();
            brute.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            let expected: Vec<usize> = brute.iter().take(25).map(|b| b.0).collect();
            let got: Vec<usize> = hits.iter().map(|h| h.row).collect();
            assert_eq!(got, expected, "{dtype:?}");
        }
    }

    #[test]
    fn merged_shards_are_the_whole_index_and_bad_sets_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let dim = 4;
        let rows = random_rows(100, dim, 9);
        let write = |name: &str, first: usize, count: usize, dim: usize| {
            let header = IndexHeader {
                format: FORMAT.into(),
                format_version: FORMAT_VERSION,
                count,
                dim,
                dtype: IndexDtype::F16,
                model_fingerprint: "m".into(),
                atlas_count: 100,
                source: IndexSource::Curve,
                first_row: first,
            };
            let path = dir.path().join(name);
            let mut w = IndexWriter::create(&path, header).unwrap();
            w.push(&rows[first * dim..(first + count) * dim]).unwrap();
            w.finish().unwrap();
            path
        };
        let whole = write("whole", 0, 100, dim);
        let (a, b, c) = (
            write("a", 0, 30, dim),
            write("b", 30, 50, dim),
            write("c", 80, 20, dim),
        );
        let merged = dir.path().join("merged");
        merge_indexes(&[c.clone(), a.clone(), b.clone()], &merged).unwrap();
        for file in [MATRIX_FILE, HEADER_FILE] {
            assert_eq!(
                std::fs::read(whole.join(file)).unwrap(),
                std::fs::read(merged.join(file)).unwrap(),
                "{file}"
            );
        }
        let message = |parts: &[PathBuf]| {
            merge_indexes(parts, &dir.path().join("bad"))
                .unwrap_err()
                .to_string()
        };
        assert!(message(&[a.clone(), c.clone()]).contains("gap"));
        assert!(message(&[a.clone(), a.clone(), b.clone(), c.clone()]).contains("overlap"));
        assert!(message(&[a.clone(), b.clone()]).contains("missing"));
        let other = write("other", 80, 20, 2);
        assert!(message(&[a, b, other]).contains("another index"));
    }

    /// The header of a whole index (not a shard) of `count` rows.
    fn whole_index_header(count: usize, dim: usize, dtype: IndexDtype) -> IndexHeader {
        IndexHeader {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            count,
            dim,
            dtype,
            model_fingerprint: "x".into(),
            atlas_count: count,
            source: IndexSource::Curve,
            first_row: 0,
        }
    }

    #[test]
    fn written_index_round_trips_and_rejects_truncation() {
        let dir = tempfile::tempdir().unwrap();
        let dim = 8;
        let rows = random_rows(100, dim, 3);
        let header = whole_index_header(100, dim, IndexDtype::F32);
        let mut w = IndexWriter::create(dir.path(), header).unwrap();
        w.push(&rows[..50 * dim]).unwrap();
        w.push(&rows[50 * dim..]).unwrap();
        w.finish().unwrap();
        let index = EmbeddingIndex::open(dir.path()).unwrap();
        assert_eq!(index.row(37), rows[37 * dim..38 * dim].to_vec());
        let matrix = dir.path().join(MATRIX_FILE);
        let bytes = std::fs::read(&matrix).unwrap();
        std::fs::write(&matrix, &bytes[..bytes.len() - 4]).unwrap();
        let error = EmbeddingIndex::open(dir.path()).unwrap_err().to_string();
        assert!(error.contains("truncated"), "{error}");
    }

    #[test]
    fn f16_blocks_decode_to_the_rounded_rows() {
        let dir = tempfile::tempdir().unwrap();
        // 7 values a row, read whole and from the middle.
        let (count, dim) = (300, 7);
        let rows = random_rows(count, dim, 5);
        let header = whole_index_header(count, dim, IndexDtype::F16);
        let mut w = IndexWriter::create(dir.path(), header).unwrap();
        w.push(&rows).unwrap();
        w.finish().unwrap();
        let index = EmbeddingIndex::open(dir.path()).unwrap();
        let rounded: Vec<f32> = rows.iter().map(|&v| f16::from_f32(v).to_f32()).collect();
        let mut block = vec![f32::NAN; 5];
        index.block(0..count, &mut block);
        assert_eq!(block, rounded);
        index.block(150..297, &mut block);
        assert_eq!(block, rounded[150 * dim..297 * dim]);
    }
}
