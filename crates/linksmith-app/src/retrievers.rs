//! Choosing the retriever: the exact FFT search or the learned embedding index (scanned, or
//! searched through its ANN graph with the `ann` feature), and the model built into
//! LinkSmith.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use linksmith_atlas::Atlas;
use linksmith_learn::ann::{AnnHeader, AnnOptions};
use linksmith_learn::index::{HEADER_FILE, IndexOptions, build_index, default_index_dir};
use linksmith_learn::{Encoder, IndexSource, LearnedRetriever};
use linksmith_retrieve::{ExactRetriever, Retriever};

use crate::Progress;
use crate::progress::RunningTotal;

/// The shipped model (trained by `linksmith train` on the default atlas; see
/// `models/README.md` at the workspace root).
const BUILTIN_CONFIG: &[u8] = include_bytes!("../../../models/ghop-default/config.json");
const BUILTIN_WEIGHTS: &[u8] = include_bytes!("../../../models/ghop-default/model.safetensors");

/// A loaded model and the fingerprint that names its index.
pub struct LoadedModel {
    pub encoder: Encoder,
    pub fingerprint: String,
}

/// The model in `dir`, or the built-in one.
pub fn load_model(dir: Option<&Path>) -> anyhow::Result<LoadedModel> {
    match dir {
        Some(dir) => Ok(LoadedModel {
            encoder: Encoder::load(dir)
                .with_context(|| format!("cannot load the model in {}", dir.display()))?,
            fingerprint: linksmith_learn::checkpoint::model_fingerprint(dir)?,
        }),
        None => Ok(LoadedModel {
            encoder: Encoder::from_bytes(BUILTIN_CONFIG, BUILTIN_WEIGHTS)
                .context("the built-in model does not load")?,
            fingerprint: linksmith_learn::checkpoint::fingerprint_bytes(BUILTIN_WEIGHTS),
        }),
    }
}

/// Which retriever a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Exact for closed targets, learned for open ones.
    Auto,
    /// Always the exact FFT ordered-distance search.
    Exact,
    /// Always the learned index.
    Learned,
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Mode::Auto),
            "exact" => Ok(Mode::Exact),
            "learned" => Ok(Mode::Learned),
            other => Err(format!(
                "unknown retriever {other:?} (auto, exact or learned)"
            )),
        }
    }
}

/// Whether this build has the `ann` feature (the ANN index of the learned retriever).
pub const ANN_AVAILABLE: bool = cfg!(feature = "ann");

const NO_ANN: &str = "this linksmith was built without the `ann` feature, so it has no ANN \
     index; rebuild it with `cargo build --release --features ann-simd` (or `ann`)";

/// The error of every ANN request in a build without the `ann` feature.
pub fn require_ann() -> anyhow::Result<()> {
    anyhow::ensure!(ANN_AVAILABLE, NO_ANN);
    Ok(())
}

/// The learned retriever's ANN graph: where its files are and how wide it searches.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AnnChoice {
    /// Directory of the ANN files (default: the embedding index's directory).
    pub dir: Option<PathBuf>,
    /// Candidate list size of a search (default: the build's setting; at least the
    /// candidates asked for).
    pub expansion_search: Option<usize>,
}

/// The retrievers of a run; the learned one is loaded (and its index built for the
/// default atlas) on first use.
pub struct Retrievers {
    mode: Mode,
    exact: ExactRetriever,
    model: Option<PathBuf>,
    index: Option<PathBuf>,
    build_missing_index: bool,
    ann: Option<AnnChoice>,
    learned: OnceLock<Result<LearnedRetriever, String>>,
}

impl Retrievers {
    /// `default_atlas`: the atlas is the default one, so a missing index may be built.
    pub fn new(
        mode: Mode,
        model: Option<PathBuf>,
        index: Option<PathBuf>,
        default_atlas: bool,
    ) -> Retrievers {
        Retrievers {
            mode,
            exact: ExactRetriever::default(),
            model,
            index,
            build_missing_index: default_atlas,
            ann: None,
            learned: OnceLock::new(),
        }
    }

    /// The learned retriever searches through its ANN graph (`linksmith index --ann` builds
    /// it; it is never built on first use). Refused, before any work, in a build without
    /// the `ann` feature, with the exact retriever, and for a zero expansion.
    pub fn with_ann(mut self, ann: AnnChoice) -> anyhow::Result<Retrievers> {
        require_ann()?;
        anyhow::ensure!(
            self.mode != Mode::Exact,
            "the ANN index belongs to the learned retriever: use it with --retriever learned or auto, not exact"
        );
        anyhow::ensure!(
            ann.expansion_search != Some(0),
            "the ANN expansion_search must be at least 1"
        );
        self.ann = Some(ann);
        Ok(self)
    }

    /// The retriever for a closed or open target. The learned one is loaded on first use
    /// (building the default atlas's index if needed, as a stage named "index").
    pub fn for_target(
        &self,
        atlas: &Atlas,
        closed: bool,
        progress: &(dyn Fn(Progress) + Sync),
        cancel: &AtomicBool,
    ) -> anyhow::Result<&dyn Retriever> {
        let learned = match self.mode {
            Mode::Exact => false,
            Mode::Learned => true,
            Mode::Auto => !closed,
        };
        if !learned {
            return Ok(&self.exact);
        }
        let mut first = false;
        let loaded = self.learned.get_or_init(|| {
            first = true;
            self.open_learned(atlas, progress, cancel)
                .map_err(|e| format!("{e:#}"))
        });
        match (loaded, self.mode) {
            (Ok(retriever), _) => Ok(retriever),
            // `auto` falls back to the exact search (e.g. a custom atlas without an index).
            (Err(message), Mode::Auto) => {
                if first {
                    progress(Progress::Note(format!(
                        "using the exact retriever ({message})"
                    )));
                }
                Ok(&self.exact)
            }
            (Err(message), _) => anyhow::bail!("the learned retriever is unavailable: {message}"),
        }
    }

    /// The retriever a run turns to when the first one's candidates fit only poorly: the
    /// exact search, for an open target that `auto` gave to the learned one (its
    /// partial-curve match misses some strokes, X among them, that the exact search of the
    /// there-and-back loop finds). `None` where the retriever was chosen by hand, and where
    /// the first one is the exact search already.
    pub fn second_opinion(&self, first: &dyn Retriever) -> Option<&dyn Retriever> {
        (self.mode == Mode::Auto && first.name() != self.exact.name())
            .then_some(&self.exact as &dyn Retriever)
    }

    fn open_learned(
        &self,
        atlas: &Atlas,
        progress: &(dyn Fn(Progress) + Sync),
        cancel: &AtomicBool,
    ) -> anyhow::Result<LearnedRetriever> {
        let model = load_model(self.model.as_deref())?;
        let dir = self.index.clone().unwrap_or_else(|| {
            default_index_dir(atlas.dir(), &model.fingerprint, IndexSource::default())
        });
        if !dir.join(HEADER_FILE).exists() && self.build_missing_index && self.index.is_none() {
            // Another run may be building it: wait for it, then use what it built.
            let _lock = lock_index_dir(&dir, progress)?;
            if !dir.join(HEADER_FILE).exists() {
                progress(Progress::Note(format!(
                    "building the embedding index of the default atlas in {} (once)",
                    dir.display()
                )));
                build_unlocked(
                    atlas,
                    &model,
                    &dir,
                    IndexOptions::default(),
                    None,
                    progress,
                    cancel,
                )?;
            }
        }
        let retriever =
            LearnedRetriever::open(model.encoder, &model.fingerprint, atlas, Some(&dir))?;
        match &self.ann {
            None => Ok(retriever),
            Some(choice) => open_ann(retriever, &dir, choice),
        }
    }
}

#[cfg(feature = "ann")]
fn open_ann(
    retriever: LearnedRetriever,
    index_dir: &Path,
    choice: &AnnChoice,
) -> anyhow::Result<LearnedRetriever> {
    let dir = choice
        .dir
        .clone()
        .unwrap_or_else(|| linksmith_learn::ann::default_ann_dir(index_dir));
    Ok(retriever.open_ann(&dir, choice.expansion_search)?)
}

#[cfg(not(feature = "ann"))]
fn open_ann(_: LearnedRetriever, _: &Path, _: &AnnChoice) -> anyhow::Result<LearnedRetriever> {
    anyhow::bail!(NO_ANN)
}

/// What [`build_ann_with_progress`] built.
#[derive(Debug, Clone)]
pub struct AnnBuilt {
    /// Where the ANN files are.
    pub dir: PathBuf,
    /// Their header (settings, rows, build seconds, file bytes).
    pub header: AnnHeader,
}

/// Builds the ANN graph of the embedding index in `index_dir` into `ann_dir` (default: the
/// index's directory) under that directory's lock, reporting a stage named "ann" (one unit
/// per row). Fails clearly in a build without the `ann` feature.
pub fn build_ann_with_progress(
    index_dir: &Path,
    ann_dir: Option<&Path>,
    options: &AnnOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<AnnBuilt> {
    require_ann()?;
    options.validate().map_err(anyhow::Error::msg)?;
    anyhow::ensure!(
        index_dir.join(HEADER_FILE).exists(),
        "no embedding index at {}: build it first with `linksmith index`",
        index_dir.display()
    );
    let dir = ann_dir
        .map(Path::to_path_buf)
        .unwrap_or_else(|| linksmith_learn::ann::default_ann_dir(index_dir));
    build_ann_under_lock(index_dir, &dir, options, progress, cancel)
}

#[cfg(feature = "ann")]
fn build_ann_under_lock(
    index_dir: &Path,
    dir: &Path,
    options: &AnnOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<AnnBuilt> {
    let embeddings = linksmith_learn::EmbeddingIndex::open(index_dir)?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let _lock = lock_index_dir(dir, progress)?;
    progress(Progress::Stage {
        name: "ann".into(),
        total: embeddings.len(),
    });
    let total = RunningTotal::new(progress);
    let on_done = |done: usize| total.reach(done);
    let mut ann = linksmith_learn::ann::AnnIndex::build(&embeddings, options, &on_done, cancel)?;
    ann.save(dir)
        .with_context(|| format!("cannot write the ANN index into {}", dir.display()))?;
    Ok(AnnBuilt {
        dir: dir.to_path_buf(),
        header: ann.header().clone(),
    })
}

#[cfg(not(feature = "ann"))]
fn build_ann_under_lock(
    _: &Path,
    _: &Path,
    _: &AnnOptions,
    _: &(dyn Fn(Progress) + Sync),
    _: &AtomicBool,
) -> anyhow::Result<AnnBuilt> {
    anyhow::bail!(NO_ANN)
}

/// Builds the embedding index of `atlas` in `dir` with `model`, reporting a stage named
/// "index" (one unit per mechanism). Holds the index directory's lock, so two builds of one
/// index never write the same files at once.
pub fn build_index_with_progress(
    atlas: &Atlas,
    model: &LoadedModel,
    dir: &Path,
    options: IndexOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<()> {
    let _lock = lock_index_dir(dir, progress)?;
    build_unlocked(atlas, model, dir, options, None, progress, cancel)
}

/// The lock of an index directory ([`linksmith_atlas::DirLock`]), with a note while waiting.
fn lock_index_dir(
    dir: &Path,
    progress: &(dyn Fn(Progress) + Sync),
) -> anyhow::Result<linksmith_atlas::DirLock> {
    Ok(linksmith_atlas::DirLock::acquire(dir, &|lock| {
        progress(Progress::Note(format!(
            "waiting for another run to finish with {} (lock {})",
            dir.display(),
            lock.display()
        )))
    })?)
}

/// [`build_index_with_progress`] with the lock already held.
fn build_unlocked(
    atlas: &Atlas,
    model: &LoadedModel,
    dir: &Path,
    options: IndexOptions,
    shard: Option<linksmith_atlas::ShardSpec>,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<()> {
    let rows = shard.map_or(atlas.len(), |s| {
        linksmith_learn::index::shard_rows(atlas.len(), s).len()
    });
    progress(Progress::Stage {
        name: match shard {
            Some(s) => format!("index shard {s}"),
            None => "index".into(),
        },
        total: rows,
    });
    let total = RunningTotal::new(progress);
    let on_done = |done: usize| total.reach(done);
    build_index(
        atlas,
        &model.encoder,
        &model.fingerprint,
        dir,
        options,
        shard,
        &on_done,
        cancel,
    )?;
    Ok(())
}

/// Embeds shard `shard` of the atlas's rows into the index shard at `out` (under its lock),
/// for [`merge_index_shards`] to join: the work of `index --shard I/N` on one machine. A
/// remote `out` is written locally, then uploaded with `index.json` last.
pub fn build_index_shard(
    atlas: &Atlas,
    model: &LoadedModel,
    out: &linksmith_store::Location,
    options: IndexOptions,
    shard: linksmith_atlas::ShardSpec,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<()> {
    let staged = linksmith_store::stage_output(out, None)?;
    {
        let _lock = lock_index_dir(staged.path(), progress)?;
        build_unlocked(
            atlas,
            model,
            staged.path(),
            options,
            Some(shard),
            progress,
            cancel,
        )?;
    }
    crate::atlas::publish(staged, linksmith_learn::index::HEADER_FILE, progress)
}

/// Joins index shards (local or remote: downloaded first) into the index `dir` (under its
/// lock): the bytes one `build_index_with_progress` writes
/// ([`linksmith_learn::index::merge_indexes`]).
pub fn merge_index_shards(
    parts: &[linksmith_store::Location],
    dir: &Path,
    progress: &(dyn Fn(Progress) + Sync),
) -> anyhow::Result<()> {
    let _lock = lock_index_dir(dir, progress)?;
    let fetched = crate::atlas::fetch_all(parts, linksmith_learn::index::HEADER_FILE, progress)?;
    let local: Vec<PathBuf> = fetched.iter().map(|f| f.path().to_path_buf()).collect();
    linksmith_learn::index::merge_indexes(&local, dir).with_context(|| {
        format!(
            "cannot merge {} index shards into {}",
            parts.len(),
            dir.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stands in for the learned retriever (only its name matters here).
    struct Named(&'static str);

    impl Retriever for Named {
        fn name(&self) -> &str {
            self.0
        }

        fn retrieve(
            &self,
            _: &Atlas,
            _: &linksmith_retrieve::Query,
            _: usize,
        ) -> linksmith_retrieve::Result<Vec<linksmith_retrieve::Candidate>> {
            Ok(Vec::new())
        }
    }

    #[test]
    fn only_auto_asks_the_exact_search_after_the_learned_one() {
        let retrievers = |mode| Retrievers::new(mode, None, None, false);
        let name = |r: Option<&dyn Retriever>| r.map(|r| r.name().to_string());
        for first in ["learned", "learned-ann"] {
            assert_eq!(
                name(retrievers(Mode::Auto).second_opinion(&Named(first))),
                Some("exact".into())
            );
            assert_eq!(
                name(retrievers(Mode::Learned).second_opinion(&Named(first))),
                None
            );
        }
        let auto = retrievers(Mode::Auto);
        assert_eq!(name(auto.second_opinion(&auto.exact)), None);
        let exact = retrievers(Mode::Exact);
        assert_eq!(name(exact.second_opinion(&exact.exact)), None);
    }
}
