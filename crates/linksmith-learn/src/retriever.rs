//! [`LearnedRetriever`]: cosine top-k of a query curve's embedding over the atlas index,
//! by the exact scan or (with the `ann` feature, when given one) the ANN graph.

use std::path::Path;

use linksmith_atlas::Atlas;
use linksmith_retrieve::{Candidate, Error as RetrieveError, Query, Retriever};

use crate::checkpoint::Encoder;
use crate::index::{EmbeddingIndex, IndexSource, default_index_dir};
use crate::{Error, Result};

/// The learned retriever: a trained model's curve encoders plus the atlas embedding index,
/// searched exactly or, after [`LearnedRetriever::with_ann`], through its ANN graph.
#[derive(Debug)]
pub struct LearnedRetriever {
    encoder: Encoder,
    index: EmbeddingIndex,
    #[cfg(feature = "ann")]
    ann: Option<crate::ann::AnnIndex>,
}

impl LearnedRetriever {
    /// Combines a model and an index built for the same atlas.
    pub fn new(encoder: Encoder, index: EmbeddingIndex) -> Result<LearnedRetriever> {
        if index.header().dim != encoder.dim() {
            return Err(Error::Index(format!(
                "the index holds {}-d embeddings, the model makes {}-d ones",
                index.header().dim,
                encoder.dim()
            )));
        }
        Ok(LearnedRetriever {
            encoder,
            index,
            #[cfg(feature = "ann")]
            ann: None,
        })
    }

    /// Searches through `ann` (built from this retriever's index: checked) instead of the
    /// exact scan.
    #[cfg(feature = "ann")]
    pub fn with_ann(mut self, ann: crate::ann::AnnIndex) -> Result<Self> {
        ann.header()
            .check_against(&self.index, ann.header_path().as_deref())?;
        self.ann = Some(ann);
        Ok(self)
    }

    /// [`LearnedRetriever::with_ann`] with the ANN files in `dir` (see
    /// [`crate::ann::default_ann_dir`]), searching with `expansion_search` candidates when
    /// given (else the build's setting).
    #[cfg(feature = "ann")]
    pub fn open_ann(mut self, dir: &Path, expansion_search: Option<usize>) -> Result<Self> {
        // `open` checks the files against this retriever's index.
        let mut ann = crate::ann::AnnIndex::open(dir, &self.index)?;
        if let Some(expansion) = expansion_search {
            ann.set_expansion_search(expansion);
        }
        self.ann = Some(ann);
        Ok(self)
    }

    /// The ANN graph searches go through, if any.
    #[cfg(feature = "ann")]
    pub fn ann(&self) -> Option<&crate::ann::AnnIndex> {
        self.ann.as_ref()
    }

    fn uses_ann(&self) -> bool {
        #[cfg(feature = "ann")]
        {
            self.ann.is_some()
        }
        #[cfg(not(feature = "ann"))]
        {
            false
        }
    }

    /// The top `k` rows for `queries` among rows `keep` accepts: through the ANN graph when
    /// there is one, else the exact scan.
    fn search(
        &self,
        queries: &[f32],
        k: usize,
        keep: &(dyn Fn(usize) -> bool + Sync),
    ) -> std::result::Result<Vec<crate::index::Hit>, RetrieveError> {
        #[cfg(feature = "ann")]
        {
            if let Some(ann) = &self.ann {
                return ann
                    .search(&self.index, queries, k, keep)
                    .map_err(|e| RetrieveError::Index(e.to_string()));
            }
        }
        Ok(self.index.search(queries, k, keep))
    }

    /// Combines `encoder` (whose weights have `fingerprint`) with its index for `atlas`
    /// (by default in the atlas directory, where `linksmith index` writes it).
    pub fn open(
        encoder: Encoder,
        fingerprint: &str,
        atlas: &Atlas,
        index_dir: Option<&Path>,
    ) -> Result<Self> {
        let dir = index_dir
            .map(Path::to_path_buf)
            .unwrap_or_else(|| default_index_dir(atlas.dir(), fingerprint, IndexSource::default()));
        if !dir.join(crate::index::HEADER_FILE).exists() {
            return Err(Error::Index(format!(
                "no embedding index for this model at {}; build it with `linksmith index --atlas {}` (and the same --model)",
                dir.display(),
                atlas.dir().display(),
            )));
        }
        let index = EmbeddingIndex::open(&dir)?;
        let header = index.header();
        if header.atlas_count != atlas.len() || header.count != atlas.len() {
            return Err(Error::Index(format!(
                "{}: built for an atlas of {} mechanisms, this one has {}; rebuild it with `linksmith index`",
                dir.display(),
                header.atlas_count,
                atlas.len()
            )));
        }
        if header.model_fingerprint != fingerprint {
            return Err(Error::Index(format!(
                "{}: built with another model (fingerprint {}, this model {fingerprint})",
                dir.display(),
                header.model_fingerprint
            )));
        }
        LearnedRetriever::new(encoder, index)
    }

    /// The encoder.
    pub fn encoder(&self) -> &Encoder {
        &self.encoder
    }

    /// The index.
    pub fn index(&self) -> &EmbeddingIndex {
        &self.index
    }
}

impl Retriever for LearnedRetriever {
    fn name(&self) -> &str {
        if self.uses_ann() {
            "learned-ann"
        } else {
            "learned"
        }
    }

    fn retrieve(
        &self,
        atlas: &Atlas,
        query: &Query,
        count: usize,
    ) -> linksmith_retrieve::Result<Vec<Candidate>> {
        if atlas.len() != self.index.len() {
            return Err(RetrieveError::Query(format!(
                "the embedding index has {} rows, the atlas {} mechanisms",
                self.index.len(),
                atlas.len()
            )));
        }
        let (curve, closed) = (query.target.as_slice(), query.closed);
        if curve.len() < 3 || curve.iter().flatten().any(|v| !v.is_finite()) {
            return Err(RetrieveError::Query(
                "the query curve needs at least 3 finite points".into(),
            ));
        }
        let (queries, mirrored) = self.encoder.embed_query(curve, closed, query.allow_mirror);
        let keep = |row: usize| query.eligible(atlas, row);
        let hits = self.search(&queries, count, &keep)?;
        if hits.is_empty() && count > 0 {
            return Err(RetrieveError::NothingEligible {
                max_joints: query.max_joints.unwrap_or(0),
            });
        }
        Ok(hits
            .into_iter()
            .map(|hit| Candidate {
                atlas_index: hit.row,
                score: f64::from(1.0 - hit.similarity),
                mirrored: mirrored[hit.variant],
            })
            .collect())
    }
}
