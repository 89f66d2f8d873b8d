//! `linksmith.Mechanism`: a validated mechanism, read from and written to the mechanism
//! JSON form, or from the LINKS array layout.

use linksmith_mech::Mechanism;
use linksmith_mech::links::LinksArrays;
use ndarray::{Array2, ArrayD, Axis, IxDyn};
use numpy::{AllowTypeChange, PyArray2, PyArrayLikeDyn, ToPyArray};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::value_error;

/// A planar linkage: joint positions in its stored configuration, ground flags, links, the
/// crank (pivot, tip) and the joint whose path matters. Immutable; `with_positions` gives a
/// moved copy.
#[pyclass(
    name = "Mechanism",
    module = "linksmith._linksmith",
    frozen,
    skip_from_py_object
)]
#[derive(Clone)]
pub struct PyMechanism {
    pub(crate) inner: Mechanism,
}

impl PyMechanism {
    pub(crate) fn new(inner: Mechanism) -> Self {
        Self { inner }
    }
}

/// One mechanism or a sequence of them, as library values.
pub(crate) fn mechanisms_of(value: &Bound<'_, PyAny>) -> PyResult<Vec<Mechanism>> {
    if let Ok(one) = value.cast::<PyMechanism>() {
        return Ok(vec![one.get().inner.clone()]);
    }
    let mut out = Vec::new();
    for (k, item) in value.try_iter()?.enumerate() {
        let item = item?;
        let one = item.cast::<PyMechanism>().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "mechanisms[{k}] is a {}, not a linksmith.Mechanism",
                item.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
        out.push(one.get().inner.clone());
    }
    Ok(out)
}

#[pymethods]
impl PyMechanism {
    /// Reads the mechanism JSON form (`positions`, `ground`, `edges`, `crank`, `target`,
    /// optional `name`, `units`, `crank_angle_range`); refuses an invalid mechanism with a
    /// message naming the joint or link.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_json(text: &str, source: &str) -> PyResult<Self> {
        Mechanism::from_json_str(text, source)
            .map(Self::new)
            .map_err(value_error)
    }

    /// Reads a mechanism JSON file.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        Mechanism::from_path(&path)
            .map(Self::new)
            .map_err(value_error)
    }

    /// Mechanisms in the LINKS layout: `A` adjacency `[n, n]` (or `[N, n, n]`), `x0`
    /// positions `[n, 2]` (or `[N, n, 2]`), `node_types` `[n]` (1 = ground), crank 0 -> 1,
    /// target the last real joint; padding joints (unconnected ground joints at the end) are
    /// dropped. One mechanism for 2-D `A`, a list for 3-D.
    #[staticmethod]
    #[pyo3(signature = (a, x0, node_types, joint_counts = None))]
    fn from_links<'py>(
        py: Python<'py>,
        a: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        x0: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        node_types: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        joint_counts: Option<Vec<i64>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        // One mechanism (2-D `A`) is a batch of one to the library.
        let single = a.as_array().ndim() == 2;
        let batch = |array: &PyArrayLikeDyn<'py, f64, AllowTypeChange>| {
            let owned = array.as_array().to_owned();
            if single {
                owned.insert_axis(Axis(0))
            } else {
                owned
            }
        };
        let counts = joint_counts
            .map(|counts| {
                ArrayD::from_shape_vec(
                    IxDyn(&[counts.len()]),
                    counts.iter().map(|&n| n as f64).collect(),
                )
            })
            .transpose()
            .map_err(value_error)?;
        let arrays = LinksArrays::from_arrays(
            batch(&a),
            batch(&x0),
            batch(&node_types),
            counts,
            "LINKS arrays",
        )
        .map_err(value_error)?;
        let mechanisms = arrays.mechanisms("LINKS arrays").map_err(value_error)?;
        if single {
            let one = mechanisms.into_iter().next().expect("one mechanism");
            return Ok(Bound::new(py, Self::new(one))?.into_any());
        }
        let list = PyList::new(py, mechanisms.into_iter().map(Self::new))?;
        Ok(list.into_any())
    }

    /// The mechanism JSON form (pretty-printed).
    fn to_json(&self) -> String {
        self.inner.to_json_pretty()
    }

    /// The mechanism in pylinkage's JSON format (`pylinkage.mechanism.mechanism_from_json`),
    /// as `linksmith build` writes it: joints at the start of the crank-angle range, the
    /// crank a driver link stepping through the range in `steps` steps. pylinkage turns
    /// the driver before it yields a pose, so its first pose is one step past the start;
    /// `linksmith.to_pylinkage` takes care of that.
    #[pyo3(signature = (steps = 120))]
    fn to_pylinkage_json(&self, steps: usize) -> PyResult<String> {
        let motion = linksmith_make::Motion::replay(&self.inner, steps).map_err(value_error)?;
        Ok(linksmith_make::fabrication::pylinkage_json(&self.inner, &motion).to_string())
    }

    /// Joint positions in the stored configuration, `[n, 2]`.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let p = self.inner.positions();
        Array2::from_shape_fn((p.len(), 2), |(j, k)| p[j][k]).to_pyarray(py)
    }

    /// Whether each joint is fixed to the frame.
    #[getter]
    fn ground(&self) -> Vec<bool> {
        self.inner.ground().to_vec()
    }

    /// Links as joint index pairs.
    #[getter]
    fn edges(&self) -> Vec<(usize, usize)> {
        self.inner.edges().iter().map(|e| (e[0], e[1])).collect()
    }

    /// `(pivot, tip)`: the tip is at `pivot + r (cos t, sin t)` for crank angle `t`.
    #[getter]
    fn crank(&self) -> (usize, usize) {
        let c = self.inner.crank();
        (c.pivot, c.tip)
    }

    /// The joint whose path is designed.
    #[getter]
    fn target(&self) -> usize {
        self.inner.target()
    }

    /// Number of joints.
    #[getter]
    fn joints(&self) -> usize {
        self.inner.joint_count()
    }

    /// `(start, end)` of the crank angle in radians (a full turn unless the JSON sets it).
    #[getter]
    fn crank_angle_range(&self) -> (f64, f64) {
        let [a, b] = self.inner.crank_angle_range();
        (a, b)
    }

    #[getter]
    fn name(&self) -> Option<String> {
        self.inner.name().map(str::to_string)
    }

    #[getter]
    fn units(&self) -> Option<String> {
        self.inner.units().map(str::to_string)
    }

    /// A copy at other joint positions (`[n, 2]`); link lengths follow the positions.
    fn with_positions(&self, positions: Vec<[f64; 2]>) -> PyResult<Self> {
        self.inner
            .with_positions(positions)
            .map(Self::new)
            .map_err(value_error)
    }

    /// A copy turning over `(start, end)` radians instead (`None`: a full turn from 0).
    #[pyo3(signature = (range))]
    fn with_crank_angle_range(&self, range: Option<(f64, f64)>) -> PyResult<Self> {
        self.inner
            .with_crank_angle_range(range.map(|(a, b)| [a, b]))
            .map(Self::new)
            .map_err(value_error)
    }

    /// The animated SVG of one crank turn (or sweep of the crank-angle range).
    #[pyo3(signature = (frames = 120, width = 640, duration = 4.0, target = None))]
    fn animate(
        &self,
        py: Python<'_>,
        frames: usize,
        width: u32,
        duration: f64,
        target: Option<Vec<[f64; 2]>>,
    ) -> PyResult<String> {
        let options = linksmith_app::animation::AnimateOptions {
            kind: linksmith_app::animation::AnimationKind::Svg,
            frames,
            width: Some(width),
            duration,
            target,
            title: self.inner.name().map(str::to_string),
            all_paths: false,
        };
        let mechanism = &self.inner;
        let animation = py
            .detach(|| linksmith_app::animation::animate(mechanism, &options))
            .map_err(value_error)?;
        String::from_utf8(animation.bytes).map_err(value_error)
    }

    fn _repr_svg_(&self, py: Python<'_>) -> PyResult<String> {
        self.animate(py, 120, 480, 4.0, None)
    }

    fn __repr__(&self) -> String {
        format!(
            "Mechanism({}{} joints, {} links, crank {:?}, target {})",
            self.inner
                .name()
                .map(|n| format!("{n:?}, "))
                .unwrap_or_default(),
            self.inner.joint_count(),
            self.inner.edges().len(),
            self.crank(),
            self.inner.target()
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner.spec() == other.inner.spec()
    }
}
