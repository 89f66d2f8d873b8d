//! `linksmith.Atlas`: open or generate an atlas, index its mechanisms, and look at its
//! curves as numpy arrays (read-only views of the memory-mapped shards of a full atlas, no
//! copy; a compact atlas's curves are recomputed).

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::Arc;

use linksmith_atlas::Atlas;
use numpy::ndarray::ArrayView3;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, ToPyArray};
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;

use crate::design::run_with_progress;
use crate::mechanism::PyMechanism;
use crate::value_error;

/// A mechanism atlas: random mechanisms with their target joints' normalised curves,
/// memory-mapped from its directory.
#[pyclass(name = "Atlas", module = "linksmith._linksmith", frozen, sequence)]
pub struct PyAtlas {
    pub(crate) inner: Arc<Atlas>,
}

impl PyAtlas {
    fn index(&self, index: isize) -> PyResult<usize> {
        let len = self.inner.len() as isize;
        let k = if index < 0 { index + len } else { index };
        if (0..len).contains(&k) {
            Ok(k as usize)
        } else {
            Err(PyIndexError::new_err(format!(
                "atlas index {index} is out of range for {len} mechanisms"
            )))
        }
    }
}

#[pymethods]
impl PyAtlas {
    /// Opens the atlas in `path`; with `verify` every shard file's checksum is checked (a
    /// damaged atlas is an error naming the file).
    #[staticmethod]
    #[pyo3(signature = (path, verify = true))]
    fn open(py: Python<'_>, path: PathBuf, verify: bool) -> PyResult<Self> {
        let atlas = py
            .detach(|| linksmith_app::atlas::open_atlas(&path, verify))
            .map_err(value_error)?;
        Ok(Self {
            inner: Arc::new(atlas),
        })
    }

    /// Generates (or resumes) an atlas of `count` mechanisms in `path`, seeded: the same
    /// seed and count give the same bytes whatever the thread count. Joint counts from
    /// `min_joints` to `max_joints` (the default atlas's 5..20). `layout` is `"compact"`
    /// (501 bytes per mechanism, curves recomputed when read) or `"full"` (1,893 bytes,
    /// curves lent without copying). `progress` gets the library's progress events as JSON
    /// text.
    #[staticmethod]
    #[pyo3(signature = (path, count, seed = 0, min_joints = 5, max_joints = 20, layout = "compact", progress = None))]
    #[allow(clippy::too_many_arguments)]
    fn generate(
        py: Python<'_>,
        path: PathBuf,
        count: usize,
        seed: u64,
        min_joints: usize,
        max_joints: usize,
        layout: &str,
        progress: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let layout: linksmith_atlas::Layout = layout
            .parse()
            .map_err(|e: String| pyo3::exceptions::PyValueError::new_err(format!("layout: {e}")))?;
        let options = linksmith_atlas::GenerateOptions {
            seed,
            joints: min_joints..=max_joints,
            layout,
            ..linksmith_app::atlas::default_atlas_options(count)
        };
        options.validate().map_err(value_error)?;
        let atlas = run_with_progress(py, progress, |progress, cancel| {
            linksmith_app::atlas::generate_atlas(&path, &options, progress, cancel)?;
            linksmith_app::atlas::open_atlas(&path, false)
        })?;
        Ok(Self {
            inner: Arc::new(atlas),
        })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// How the atlas stores its curves: `"compact"` or `"full"`.
    #[getter]
    fn layout(&self) -> &'static str {
        self.inner.layout().name()
    }

    /// Mechanism `index` (negative counts from the end).
    fn __getitem__(&self, index: isize) -> PyResult<PyMechanism> {
        let k = self.index(index)?;
        self.inner
            .try_mechanism(k)
            .map(PyMechanism::new)
            .map_err(value_error)
    }

    /// The directory.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.dir().to_path_buf()
    }

    /// Number of shards (each a contiguous range of mechanisms).
    #[getter]
    fn shard_count(&self) -> usize {
        self.inner.shard_count()
    }

    /// `(start, stop)` of the mechanisms in `shard`.
    fn shard_range(&self, shard: usize) -> PyResult<(usize, usize)> {
        self.check_shard(shard)?;
        let r = self.inner.shard_range(shard);
        Ok((r.start, r.end))
    }

    /// The normalised curve of mechanism `index` (a copy), `[points, 2]` float32.
    fn curve<'py>(&self, py: Python<'py>, index: isize) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let k = self.index(index)?;
        let curve = self.inner.try_curve(k).map_err(value_error)?;
        Ok(
            numpy::ndarray::Array2::from_shape_fn((curve.len(), 2), |(i, j)| curve[i][j])
                .to_pyarray(py),
        )
    }

    /// Every curve of `shard`, `[mechanisms, points, 2]` float32, read-only. From a full
    /// atlas: a view of the memory-mapped file (no copy), valid while this atlas object
    /// lives (the view keeps it alive). From a compact atlas: the curves recomputed by
    /// simulation (in parallel, without the GIL), in a new array.
    fn shard_curves<'py>(
        slf: Bound<'py, Self>,
        shard: usize,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let py = slf.py();
        let this = slf.get();
        this.check_shard(shard)?;
        let count = this.inner.shard_range(shard).len();
        let curves = py
            .detach(|| this.inner.shard_curves(shard))
            .map_err(value_error)?;
        let points = curves.len().checked_div(count).unwrap_or(0);
        let array = match curves {
            Cow::Borrowed(curves) => {
                let flat: &[f32] = curves.as_flattened();
                let view = ArrayView3::from_shape((count, points, 2), flat).map_err(value_error)?;
                // SAFETY: the data is the atlas's memory map, which lives as long as the
                // `Atlas` behind `slf` (held by the array as its base object) and is never
                // written.
                unsafe { PyArray3::borrow_from_array(&view, slf.clone().into_any()) }
            }
            Cow::Owned(curves) => {
                let flat: Vec<f32> = curves.into_iter().flatten().collect();
                numpy::ndarray::Array3::from_shape_vec((count, points, 2), flat)
                    .map_err(value_error)?
                    .into_pyarray(py)
            }
        };
        array.call_method1("setflags", (false,))?;
        Ok(array)
    }

    /// Joint count of every mechanism, `[len]` int64.
    fn joint_counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let counts: Vec<i64> = (0..self.inner.len())
            .map(|k| self.inner.joint_count(k) as i64)
            .collect();
        counts.to_pyarray(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Atlas({}, {} mechanisms in {} shards)",
            self.inner.dir().display(),
            self.inner.len(),
            self.inner.shard_count()
        )
    }
}

impl PyAtlas {
    fn check_shard(&self, shard: usize) -> PyResult<()> {
        if shard < self.inner.shard_count() {
            Ok(())
        } else {
            Err(PyIndexError::new_err(format!(
                "shard {shard} is out of range for {} shards",
                self.inner.shard_count()
            )))
        }
    }
}
