//! The approximate-nearest-neighbour (ANN) index over an [`EmbeddingIndex`]: an HNSW graph
//! (unum-cloud USearch, cosine metric) that finds an embedding index's top-k rows without
//! scanning every row.
//!
//! This module owns the ANN file pair inside a directory (by default the embedding index's
//! own): [`ANN_FILE`] (USearch's serialised graph with its copy of the vectors) and
//! [`ANN_HEADER_FILE`] (an [`AnnHeader`]: the build settings, the row count and the model
//! fingerprint of the embedding index it was built from, the file's size). It also owns the
//! build settings ([`AnnOptions`]) and the search. The settings, the header and the file
//! names are always compiled; [`AnnIndex`] (build, save, open, search) needs the crate's `ann`
//! feature, which brings in USearch's C++ library.
//!
//! **Search contract.** [`AnnIndex::search`] takes what [`EmbeddingIndex::search`] takes (query
//! variants of `dim` values each, `k`, a `keep(row)` predicate) and returns the same
//! [`Hit`]s, best first with ties broken by row. Each variant is searched with USearch's
//! filtered search (`keep` is applied while the graph is walked, so `k` eligible rows come
//! back whenever the walk reaches them); the union of the variants' rows is then re-scored
//! exactly from the embedding index's stored rows (the same `f32` dot product the exact scan
//! computes, maximum over variants), so the similarities are the exact search's numbers and
//! only the set of rows can differ. The union of the per-variant top-k always contains the
//! top-k of the maximum over variants, so an exact per-variant search would give the exact
//! answer; the approximation is USearch's alone.
//!
//! **Determinism.** A build with one thread ([`AnnOptions::threads`] 1, or a one-thread rayon
//! pool) adds rows in order from one USearch thread slot, whose level generator has a fixed
//! seed: it writes the same bytes every time. A parallel build does not: which thread slot
//! (each with its own fixed-seed level generator) adds which row, and the order rows enter the
//! graph, depend on scheduling, so the graph (and rarely a result) differs between builds.
//! USearch offers no seed of its own. Searching one file is deterministic.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

#[cfg(feature = "ann")]
pub use built::AnnIndex;

/// The serialised graph inside an ANN directory.
pub const ANN_FILE: &str = "ann.usearch";
/// The JSON header inside an ANN directory.
pub const ANN_HEADER_FILE: &str = "ann.json";
const FORMAT: &str = "linksmith-ann";
const FORMAT_VERSION: u32 = 1;

/// How USearch stores its copy of the vectors (the graph is walked with these; the returned
/// similarities are always recomputed from the embedding index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AnnQuantization {
    /// 4 bytes per value.
    F32,
    /// 2 bytes per value (the default: the embedding index's own precision).
    #[default]
    F16,
    /// 1 byte per value (USearch scales unit vectors to -127..127).
    I8,
}

impl std::str::FromStr for AnnQuantization {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "f32" => Ok(AnnQuantization::F32),
            "f16" => Ok(AnnQuantization::F16),
            "i8" => Ok(AnnQuantization::I8),
            other => Err(format!(
                "unknown ANN quantization {other:?} (f32, f16 or i8)"
            )),
        }
    }
}

impl std::fmt::Display for AnnQuantization {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AnnQuantization::F32 => "f32",
            AnnQuantization::F16 => "f16",
            AnnQuantization::I8 => "i8",
        })
    }
}

/// HNSW build and search settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AnnOptions {
    /// Graph neighbours per node on the upper levels (twice as many on the base level).
    pub connectivity: usize,
    /// Candidate list size while adding rows (higher: a better graph, a slower build).
    pub expansion_add: usize,
    /// Candidate list size while searching (higher: better recall, slower queries); a
    /// search uses at least `k`. Stored in the header as the default; a reader may override it.
    pub expansion_search: usize,
    /// Storage of USearch's copy of the vectors.
    pub quantization: AnnQuantization,
    /// Build threads: 0 for rayon's pool (the CLI's `--threads`), 1 for a reproducible build.
    pub threads: usize,
}

impl Default for AnnOptions {
    fn default() -> Self {
        AnnOptions {
            connectivity: 16,
            expansion_add: 128,
            expansion_search: 64,
            quantization: AnnQuantization::F16,
            threads: 0,
        }
    }
}

impl AnnOptions {
    /// Checks the settings (before any work).
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(2..=256).contains(&self.connectivity) {
            return Err(format!(
                "ANN connectivity {} is out of range (2..=256)",
                self.connectivity
            ));
        }
        for (name, value) in [
            ("expansion_add", self.expansion_add),
            ("expansion_search", self.expansion_search),
        ] {
            if !(1..=100_000).contains(&value) {
                return Err(format!("ANN {name} {value} is out of range (1..=100000)"));
            }
        }
        Ok(())
    }
}

/// The JSON header beside the graph file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnnHeader {
    /// Always `linksmith-ann`.
    pub format: String,
    /// Format version.
    pub format_version: u32,
    /// Graph neighbours per node (upper levels).
    pub connectivity: usize,
    /// Candidate list size the graph was built with.
    pub expansion_add: usize,
    /// Default candidate list size for searches.
    pub expansion_search: usize,
    /// Storage of the vectors in the graph file.
    pub quantization: AnnQuantization,
    /// Rows in the graph (keys 0..count, the embedding index's row numbers).
    pub count: usize,
    /// Embedding dimension.
    pub dim: usize,
    /// Fingerprint of the model the embedding index came from.
    pub model_fingerprint: String,
    /// Row count of the embedding index it was built from.
    pub index_count: usize,
    /// Atlas size of the embedding index it was built from.
    pub atlas_count: usize,
    /// What the embedding index's rows embed.
    pub source: crate::IndexSource,
    /// Storage type of the embedding index it was built from.
    pub index_dtype: crate::IndexDtype,
    /// Size of the graph file in bytes.
    pub file_bytes: u64,
    /// Threads the build used (1: a reproducible build).
    pub threads: usize,
    /// Seconds the build took (adding the rows; saving excluded).
    pub build_seconds: f64,
    /// USearch version that wrote the file.
    pub usearch_version: String,
}

impl AnnHeader {
    /// Reads the header in `dir` (an [`crate::Error::AnnMissing`] when there is none).
    pub fn read(dir: &Path) -> crate::Result<AnnHeader> {
        let path = dir.join(ANN_HEADER_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(crate::Error::AnnMissing { path });
            }
            Err(e) => return Err(crate::Error::io(&path, e)),
        };
        let header: AnnHeader = serde_json::from_str(&text).map_err(|e| crate::Error::Ann {
            path: path.clone(),
            message: format!("not an ANN header: {e}"),
        })?;
        if header.format != FORMAT || header.format_version != FORMAT_VERSION {
            return Err(crate::Error::Ann {
                path,
                message: format!(
                    "format {:?} version {}, expected {FORMAT:?} version {FORMAT_VERSION}",
                    header.format, header.format_version
                ),
            });
        }
        Ok(header)
    }

    /// Checks that this header describes a graph of `index` (same rows, dimension, model,
    /// atlas, source and storage); `header` names its file in the error (`None`: an unsaved
    /// build).
    pub fn check_against(
        &self,
        index: &crate::EmbeddingIndex,
        header: Option<&Path>,
    ) -> crate::Result<()> {
        let h = index.header();
        let mismatch = |what: &'static str, ann: String, index: String| crate::Error::AnnMismatch {
            header: header.map(Path::to_path_buf),
            what,
            ann,
            index,
        };
        if self.index_count != h.count || self.count != h.count {
            return Err(mismatch(
                "rows",
                self.count.to_string(),
                h.count.to_string(),
            ));
        }
        if self.dim != h.dim {
            return Err(mismatch(
                "dimension",
                self.dim.to_string(),
                h.dim.to_string(),
            ));
        }
        if self.model_fingerprint != h.model_fingerprint {
            return Err(mismatch(
                "model fingerprint",
                self.model_fingerprint.clone(),
                h.model_fingerprint.clone(),
            ));
        }
        if self.atlas_count != h.atlas_count {
            return Err(mismatch(
                "atlas size",
                self.atlas_count.to_string(),
                h.atlas_count.to_string(),
            ));
        }
        if self.source != h.source {
            return Err(mismatch(
                "source",
                format!("{:?}", self.source),
                format!("{:?}", h.source),
            ));
        }
        if self.index_dtype != h.dtype {
            return Err(mismatch(
                "embedding dtype",
                format!("{:?}", self.index_dtype),
                format!("{:?}", h.dtype),
            ));
        }
        Ok(())
    }
}

/// Where the ANN files of the embedding index in `index_dir` live by default: beside it.
pub fn default_ann_dir(index_dir: &Path) -> PathBuf {
    index_dir.to_path_buf()
}

#[cfg(feature = "ann")]
mod built {
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Instant;

    use rayon::prelude::*;
    use usearch::{Index, IndexOptions, MetricKind, ScalarKind};

    use super::{ANN_FILE, ANN_HEADER_FILE, AnnHeader, AnnOptions, AnnQuantization, FORMAT};
    use crate::checkpoint::write_atomic;
    use crate::index::{EmbeddingIndex, Hit, dot};
    use crate::{Error, Result};

    /// Rows converted and added per step of a build (progress and cancellation between steps).
    const BUILD_STEP: usize = 16_384;

    /// An HNSW graph over an embedding index's rows (keys are row numbers), built in memory or
    /// opened as a memory-mapped view of its file.
    pub struct AnnIndex {
        header: AnnHeader,
        index: Index,
        /// The graph file once saved or opened (its header is beside it); `None` for a build
        /// not saved yet.
        path: Option<PathBuf>,
    }

    impl std::fmt::Debug for AnnIndex {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("AnnIndex")
                .field("header", &self.header)
                .field("path", &self.path)
                .finish()
        }
    }

    fn scalar(q: AnnQuantization) -> ScalarKind {
        match q {
            AnnQuantization::F32 => ScalarKind::F32,
            AnnQuantization::F16 => ScalarKind::F16,
            AnnQuantization::I8 => ScalarKind::I8,
        }
    }

    fn native(path: &Path, what: &str, e: impl std::fmt::Display) -> Error {
        Error::Ann {
            path: path.to_path_buf(),
            message: format!("{what}: {e}"),
        }
    }

    /// A USearch failure while building in memory (no file involved yet).
    fn unsaved(what: &str, e: impl std::fmt::Display) -> Error {
        Error::Index(format!("ANN build: {what}: {e}"))
    }

    fn utf8(path: &Path) -> Result<&str> {
        path.to_str().ok_or_else(|| Error::Ann {
            path: path.to_path_buf(),
            message: "USearch needs a UTF-8 path".into(),
        })
    }

    /// Search thread slots reserved on open: USearch refuses a search when every slot is
    /// busy, so leave room for the rayon pool and a few other callers (a server's threads).
    fn search_slots() -> usize {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        (4 * cores.max(rayon::current_num_threads())).max(8)
    }

    impl AnnIndex {
        /// Builds the graph of every row of `embeddings` (keys are row numbers). Rows are
        /// added in parallel on `options.threads` threads (0: rayon's pool; 1: in order on
        /// this thread, a reproducible build). `progress` gets the rows added so far;
        /// `cancel` stops with an error.
        pub fn build(
            embeddings: &EmbeddingIndex,
            options: &AnnOptions,
            progress: &dyn Fn(usize),
            cancel: &AtomicBool,
        ) -> Result<AnnIndex> {
            options.validate().map_err(Error::Index)?;
            let h = embeddings.header();
            let index = Index::new(&IndexOptions {
                dimensions: h.dim,
                metric: MetricKind::Cos,
                quantization: scalar(options.quantization),
                connectivity: options.connectivity,
                expansion_add: options.expansion_add,
                expansion_search: options.expansion_search,
                multi: false,
            })
            .map_err(|e| unsaved("cannot create the USearch index", e))?;
            let pool = match options.threads {
                0 | 1 => None,
                n => Some(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .build()
                        .map_err(|e| Error::Index(format!("cannot start {n} threads: {e}")))?,
                ),
            };
            let threads = match options.threads {
                0 => rayon::current_num_threads(),
                n => n,
            };
            index
                .reserve_capacity_and_threads(embeddings.len(), threads)
                .map_err(|e| unsaved(&format!("cannot reserve {} rows", embeddings.len()), e))?;
            let started = Instant::now();
            let dim = h.dim;
            let mut buffer = Vec::new();
            let mut done = 0;
            while done < embeddings.len() {
                if cancel.load(Ordering::Relaxed) {
                    return Err(Error::Index("cancelled; no ANN index was written".into()));
                }
                let end = (done + BUILD_STEP).min(embeddings.len());
                embeddings.block(done..end, &mut buffer);
                let add = |(offset, row): (usize, &[f32])| {
                    let key = (done + offset) as u64;
                    index
                        .add(key, row)
                        .map_err(|e| unsaved(&format!("cannot add row {key}"), e))
                };
                if threads == 1 {
                    buffer.chunks_exact(dim).enumerate().try_for_each(add)?;
                } else {
                    let run = || buffer.par_chunks_exact(dim).enumerate().try_for_each(add);
                    match &pool {
                        Some(pool) => pool.install(run)?,
                        None => run()?,
                    }
                }
                done = end;
                progress(done);
            }
            let build_seconds = started.elapsed().as_secs_f64();
            Ok(AnnIndex {
                header: AnnHeader {
                    format: FORMAT.into(),
                    format_version: super::FORMAT_VERSION,
                    connectivity: options.connectivity,
                    expansion_add: options.expansion_add,
                    expansion_search: options.expansion_search,
                    quantization: options.quantization,
                    count: embeddings.len(),
                    dim,
                    model_fingerprint: h.model_fingerprint.clone(),
                    index_count: h.count,
                    atlas_count: h.atlas_count,
                    source: h.source,
                    index_dtype: h.dtype,
                    file_bytes: index.serialized_length() as u64,
                    threads,
                    build_seconds,
                    usearch_version: usearch::version().to_string(),
                },
                index,
                path: None,
            })
        }

        /// Writes the graph and its header into `dir` (created if needed): the old header
        /// goes first, the graph is written under a temporary name and renamed, the header is
        /// written last, so a reader never pairs a header with another build's graph.
        pub fn save(&mut self, dir: &Path) -> Result<()> {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            let header_path = dir.join(ANN_HEADER_FILE);
            match std::fs::remove_file(&header_path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::io(&header_path, e)),
            }
            let path = dir.join(ANN_FILE);
            let tmp = dir.join(format!("{ANN_FILE}.tmp"));
            self.index
                .save(utf8(&tmp)?)
                .map_err(|e| native(&tmp, "cannot write the ANN index", e))?;
            let file = std::fs::File::open(&tmp).map_err(|e| Error::io(&tmp, e))?;
            file.sync_all().map_err(|e| Error::io(&tmp, e))?;
            let bytes = file.metadata().map_err(|e| Error::io(&tmp, e))?.len();
            drop(file);
            std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))?;
            self.header.file_bytes = bytes;
            self.path = Some(path);
            let json = serde_json::to_vec_pretty(&self.header).expect("header serialises");
            write_atomic(&header_path, &json)
        }

        /// Opens the ANN files in `dir` for `embeddings` (memory-mapped: USearch views the
        /// file), after checking that they were built from an index like it.
        pub fn open(dir: &Path, embeddings: &EmbeddingIndex) -> Result<AnnIndex> {
            let header = AnnHeader::read(dir)?;
            let header_path = dir.join(ANN_HEADER_FILE);
            header.check_against(embeddings, Some(&header_path))?;
            let path = dir.join(ANN_FILE);
            let bytes = match std::fs::metadata(&path) {
                Ok(m) => m.len(),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    return Err(Error::AnnMissing { path });
                }
                Err(e) => return Err(Error::io(&path, e)),
            };
            if bytes != header.file_bytes {
                return Err(Error::Ann {
                    path,
                    message: format!(
                        "{bytes} bytes, but its header {} says {}: truncated or from another build; rebuild it with `linksmith index --ann`",
                        header_path.display(),
                        header.file_bytes
                    ),
                });
            }
            let name = utf8(&path)?;
            let meta =
                Index::metadata(name).map_err(|e| native(&path, "not a USearch index file", e))?;
            if meta.count_present as usize != header.count
                || meta.dimensions as usize != header.dim
                || meta.quantization != scalar(header.quantization)
            {
                return Err(Error::Ann {
                    path,
                    message: format!(
                        "holds {} rows of {} {:?}, but its header {} says {} rows of {} {}: rebuild it with `linksmith index --ann`",
                        meta.count_present,
                        meta.dimensions,
                        meta.quantization,
                        header_path.display(),
                        header.count,
                        header.dim,
                        header.quantization
                    ),
                });
            }
            let index = Index::restore_view(name)
                .map_err(|e| native(&path, "cannot map the ANN index", e))?;
            index
                .reserve_capacity_and_threads(header.count, search_slots())
                .map_err(|e| native(&path, "cannot reserve search threads", e))?;
            index.change_expansion_search(header.expansion_search);
            Ok(AnnIndex {
                header,
                index,
                path: Some(path),
            })
        }

        /// The header (for a built, unsaved index: `file_bytes` is USearch's estimate).
        pub fn header(&self) -> &AnnHeader {
            &self.header
        }

        /// The graph file; `None` before [`AnnIndex::save`].
        pub fn path(&self) -> Option<&Path> {
            self.path.as_deref()
        }

        /// The header file beside the graph file; `None` before [`AnnIndex::save`].
        pub fn header_path(&self) -> Option<PathBuf> {
            self.path
                .as_ref()
                .map(|p| p.with_file_name(ANN_HEADER_FILE))
        }

        /// An error of USearch on this index, naming its file when it has one.
        fn failure(&self, what: &str, e: impl std::fmt::Display) -> Error {
            match &self.path {
                Some(path) => native(path, what, e),
                None => unsaved(what, e),
            }
        }

        /// The candidate list size searches use (at least `k`).
        pub fn expansion_search(&self) -> usize {
            self.index.expansion_search()
        }

        /// Sets the candidate list size of later searches.
        pub fn set_expansion_search(&mut self, expansion: usize) {
            self.index.change_expansion_search(expansion.max(1));
        }

        /// The distance kernels USearch uses for this index's vectors: `serial` (its portable
        /// code, the `ann` feature alone) or a NumKong SIMD target such as `haswell` or
        /// `sapphire` (`ann-simd`, chosen at run time for this CPU).
        pub fn kernels(&self) -> String {
            self.index.hardware_acceleration()
        }

        /// The graph and vectors in bytes as USearch would serialise them.
        pub fn serialized_bytes(&self) -> usize {
            self.index.serialized_length()
        }

        /// The `k` rows of `embeddings` most similar to any query variant (`queries`: variants
        /// of `dim` values each) among rows that `keep` accepts, best first: the contract of
        /// [`EmbeddingIndex::search`], found approximately (see the module documentation) and
        /// scored exactly. `embeddings` must be the index the graph was built from.
        pub fn search(
            &self,
            embeddings: &EmbeddingIndex,
            queries: &[f32],
            k: usize,
            keep: &(dyn Fn(usize) -> bool + Sync),
        ) -> Result<Vec<Hit>> {
            let dim = self.header.dim;
            if embeddings.len() != self.header.count || embeddings.header().dim != dim {
                return Err(Error::AnnMismatch {
                    header: self.header_path(),
                    what: "rows",
                    ann: self.header.count.to_string(),
                    index: embeddings.len().to_string(),
                });
            }
            if !queries.len().is_multiple_of(dim) {
                return Err(Error::Index(format!(
                    "{} query values are not whole {dim}-d variants",
                    queries.len()
                )));
            }
            let variants = queries.len() / dim;
            if k == 0 || variants == 0 {
                return Ok(Vec::new());
            }
            let per_variant: Vec<Vec<u64>> = queries
                .par_chunks_exact(dim)
                .map(|q| {
                    self.index
                        .filtered_search(q, k, |key| keep(key as usize))
                        .map(|m| m.keys)
                        .map_err(|e| self.failure("ANN search failed", e))
                })
                .collect::<Result<_>>()?;
            let mut rows: Vec<usize> = per_variant
                .into_iter()
                .flatten()
                .map(|key| key as usize)
                .filter(|&row| row < embeddings.len())
                .collect();
            rows.sort_unstable();
            rows.dedup();
            let mut buffer = Vec::with_capacity(dim);
            let mut hits: Vec<Hit> = rows
                .into_iter()
                .map(|row| {
                    embeddings.block(row..row + 1, &mut buffer);
                    let mut best = f32::NEG_INFINITY;
                    let mut best_variant = 0;
                    for (v, q) in queries.chunks_exact(dim).enumerate() {
                        let s = dot(&buffer, q);
                        if s > best {
                            best = s;
                            best_variant = v;
                        }
                    }
                    Hit {
                        row,
                        similarity: best,
                        variant: best_variant,
                    }
                })
                .collect();
            hits.sort_by(|a, b| {
                b.similarity
                    .total_cmp(&a.similarity)
                    .then(a.row.cmp(&b.row))
            });
            hits.truncate(k);
            Ok(hits)
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        use crate::IndexDtype;
        use crate::index::random_rows;
        use rand::{Rng, SeedableRng};

        /// Rows near a few hundred centres: like embeddings, clustered, so neighbours are
        /// meaningful (uniform random 32-d vectors have almost equidistant neighbours).
        fn clustered_rows(n: usize, dim: usize, seed: u64) -> Vec<f32> {
            let centres = random_rows(300, dim, seed ^ 0xC0FFEE);
            let mut noise = random_rows(n, dim, seed);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 1);
            for row in noise.chunks_mut(dim) {
                let c = rng.random_range(0..300);
                let centre = &centres[c * dim..(c + 1) * dim];
                for (v, m) in row.iter_mut().zip(centre) {
                    *v = m + 0.35 * *v;
                }
                let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt();
                row.iter_mut().for_each(|v| *v /= norm);
            }
            noise
        }

        fn recall(exact: &[Hit], approx: &[Hit]) -> f64 {
            let found = approx
                .iter()
                .filter(|a| exact.iter().any(|e| e.row == a.row))
                .count();
            found as f64 / exact.len().max(1) as f64
        }

        /// The tests build with one thread (a reproducible graph, so their recall figures do
        /// not vary between runs) unless they test the parallel build.
        fn build(index: &EmbeddingIndex, threads: usize) -> AnnIndex {
            let options = AnnOptions {
                threads,
                ..AnnOptions::default()
            };
            AnnIndex::build(index, &options, &|_| {}, &AtomicBool::new(false)).unwrap()
        }

        const DIM: usize = 32;

        #[test]
        fn recall_at_10_against_exact_search_is_high_and_scores_are_exact() {
            let rows = clustered_rows(20_000, DIM, 1);
            let index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F16);
            let ann = build(&index, 1);
            let queries = clustered_rows(100, DIM, 2);
            let mut total = 0.0;
            for q in queries.chunks_exact(DIM) {
                let exact = index.search(q, 10, &|_| true);
                let approx = ann.search(&index, q, 10, &|_| true).unwrap();
                assert_eq!(approx.len(), 10);
                total += recall(&exact, &approx);
                // Rows both found carry the exact search's similarity, bit for bit.
                for a in &approx {
                    if let Some(e) = exact.iter().find(|e| e.row == a.row) {
                        assert_eq!(a.similarity.to_bits(), e.similarity.to_bits());
                    }
                }
                assert!(
                    approx
                        .windows(2)
                        .all(|w| w[0].similarity >= w[1].similarity)
                );
            }
            let mean = total / 100.0;
            assert!(mean >= 0.95, "recall@10 {mean}");
        }

        #[test]
        fn the_filter_is_honoured() {
            let rows = clustered_rows(10_000, DIM, 3);
            let index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F16);
            let ann = build(&index, 1);
            let queries = clustered_rows(30, DIM, 4);
            let keep = |row: usize| row % 7 == 3;
            let mut total = 0.0;
            for q in queries.chunks_exact(DIM) {
                let approx = ann.search(&index, q, 20, &keep).unwrap();
                assert_eq!(approx.len(), 20);
                assert!(approx.iter().all(|h| keep(h.row)), "{approx:?}");
                total += recall(&index.search(q, 20, &keep), &approx);
            }
            assert!(total / 30.0 >= 0.9, "filtered recall@20 {}", total / 30.0);
            // Nothing eligible: nothing found.
            assert!(
                ann.search(&index, &queries[..DIM], 5, &|_| false)
                    .unwrap()
                    .is_empty()
            );
        }

        #[test]
        fn several_variants_score_by_their_best_variant() {
            let rows = clustered_rows(10_000, DIM, 5);
            let index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F32);
            let mut ann = build(&index, 1);
            // Two unrelated variants: the result mixes both variants' neighbourhoods.
            let queries = clustered_rows(2, DIM, 6);
            // A wider search than the default 64: these uniform-in-cluster rows are harder
            // than embeddings (recall@30 0.77 at 64, 0.93 at 128 for this graph).
            ann.set_expansion_search(256);
            let approx = ann.search(&index, &queries, 30, &|_| true).unwrap();
            let exact = index.search(&queries, 30, &|_| true);
            let found = recall(&exact, &approx);
            assert!(found >= 0.9, "recall@30 {found}");
            for hit in &approx {
                let row = index.row(hit.row);
                let scores: Vec<f32> = queries.chunks_exact(DIM).map(|q| dot(&row, q)).collect();
                let best = scores.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                assert_eq!(hit.similarity, best);
                assert_eq!(scores[hit.variant], best);
            }
            let variants: std::collections::BTreeSet<usize> =
                approx.iter().map(|h| h.variant).collect();
            assert_eq!(variants.len(), 2, "both variants contribute: {approx:?}");
            // A variant alone finds its own neighbours as the pair does.
            let first = ann.search(&index, &queries[..DIM], 30, &|_| true).unwrap();
            for hit in approx.iter().filter(|h| h.variant == 0).take(5) {
                assert!(first.iter().any(|f| f.row == hit.row));
            }
        }

        #[test]
        fn saved_index_opens_and_searches_the_same() {
            let dir = tempfile::tempdir().unwrap();
            let rows = clustered_rows(5_000, DIM, 7);
            let index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F16);
            let mut ann = build(&index, 1);
            ann.save(dir.path()).unwrap();
            assert!(!dir.path().join(format!("{ANN_FILE}.tmp")).exists());
            let opened = AnnIndex::open(dir.path(), &index).unwrap();
            assert_eq!(opened.header(), ann.header());
            // `serial` without NumKong, else the SIMD target this CPU runs.
            let kernels = opened.kernels();
            assert!(
                kernels == "serial" || cfg!(feature = "ann-simd"),
                "{kernels}"
            );
            assert_eq!(
                opened.header().file_bytes,
                std::fs::metadata(dir.path().join(ANN_FILE)).unwrap().len()
            );
            let queries = clustered_rows(10, DIM, 8);
            for q in queries.chunks_exact(DIM) {
                assert_eq!(
                    opened.search(&index, q, 10, &|_| true).unwrap(),
                    ann.search(&index, q, 10, &|_| true).unwrap()
                );
            }
        }

        #[test]
        fn a_parallel_build_holds_every_row_and_finds_neighbours() {
            let rows = clustered_rows(20_000, DIM, 12);
            let index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F16);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap();
            let ann = pool.install(|| build(&index, 0));
            assert_eq!(ann.header().threads, 2);
            assert_eq!(ann.index.size(), 20_000);
            // Every row finds itself first: each was added to the graph.
            for row in (0..20_000).step_by(997) {
                let hits = ann.search(&index, &index.row(row), 1, &|_| true).unwrap();
                assert_eq!(hits[0].row, row);
            }
            // Recall varies a little between parallel builds (insertion order); the bound is
            // loose where one-thread builds are checked tightly above.
            let queries = clustered_rows(50, DIM, 13);
            let total: f64 = queries
                .chunks_exact(DIM)
                .map(|q| {
                    recall(
                        &index.search(q, 10, &|_| true),
                        &ann.search(&index, q, 10, &|_| true).unwrap(),
                    )
                })
                .sum();
            assert!(total / 50.0 >= 0.85, "recall@10 {}", total / 50.0);
        }

        #[test]
        fn a_one_thread_build_is_reproducible() {
            let rows = clustered_rows(3_000, DIM, 9);
            let index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F16);
            let bytes = |ann: &AnnIndex| {
                let mut buffer = vec![0u8; ann.serialized_bytes()];
                ann.index.save_to_buffer(&mut buffer).unwrap();
                buffer
            };
            let (a, b) = (build(&index, 1), build(&index, 1));
            assert_eq!(a.header().threads, 1);
            assert!(bytes(&a) == bytes(&b), "two one-thread builds differ");
        }

        #[test]
        fn missing_and_mismatched_files_are_refused_by_name() {
            let dir = tempfile::tempdir().unwrap();
            let rows = clustered_rows(2_000, DIM, 10);
            let index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F16);
            match AnnIndex::open(dir.path(), &index).unwrap_err() {
                Error::AnnMissing { path } => assert!(path.ends_with(ANN_HEADER_FILE)),
                other => panic!("{other}"),
            }
            let mut ann = build(&index, 1);
            ann.save(dir.path()).unwrap();
            // Another embedding index (fewer rows): refused, naming the header and both counts.
            let smaller = EmbeddingIndex::from_rows(&rows[..1_000 * DIM], DIM, IndexDtype::F16);
            let error = AnnIndex::open(dir.path(), &smaller).unwrap_err();
            let message = error.to_string();
            assert!(
                matches!(&error, Error::AnnMismatch { what: "rows", .. }),
                "{message}"
            );
            assert!(message.contains(ANN_HEADER_FILE) && message.contains("2000"));
            assert!(message.contains("1000"), "{message}");
            // Another storage type of the same rows.
            let f32_index = EmbeddingIndex::from_rows(&rows, DIM, IndexDtype::F32);
            assert!(matches!(
                AnnIndex::open(dir.path(), &f32_index).unwrap_err(),
                Error::AnnMismatch {
                    what: "embedding dtype",
                    ..
                }
            ));
            // A truncated graph file.
            let file = dir.path().join(ANN_FILE);
            let data = std::fs::read(&file).unwrap();
            std::fs::write(&file, &data[..data.len() / 2]).unwrap();
            let error = AnnIndex::open(dir.path(), &index).unwrap_err();
            assert!(matches!(&error, Error::Ann { .. }), "{error}");
            assert!(
                error.to_string().contains(ANN_FILE) && error.to_string().contains("truncated")
            );
            // The graph file gone.
            std::fs::remove_file(&file).unwrap();
            assert!(matches!(
                AnnIndex::open(dir.path(), &index).unwrap_err(),
                Error::AnnMissing { .. }
            ));
        }

        #[test]
        fn a_cancelled_build_stops() {
            let rows = random_rows(40_000, 8, 11);
            let index = EmbeddingIndex::from_rows(&rows, 8, IndexDtype::F16);
            let cancel = AtomicBool::new(false);
            let steps = std::sync::atomic::AtomicUsize::new(0);
            let progress = |_: usize| {
                steps.fetch_add(1, Ordering::Relaxed);
                cancel.store(true, Ordering::Relaxed);
            };
            let error =
                AnnIndex::build(&index, &AnnOptions::default(), &progress, &cancel).unwrap_err();
            assert!(error.to_string().contains("cancelled"));
            assert_eq!(steps.load(Ordering::Relaxed), 1);
        }
    }
}
