//! `chamfer`, `ordered_distance` and `register` on numpy curves, by the curve crate.

use linksmith_curve::metrics::{
    chamfer_distance, ordered_distance as od_closed, ordered_distance_open,
};
use linksmith_curve::registration::{RegistrationOptions, register as register_curves};
use numpy::{AllowTypeChange, PyArrayLike2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::value_error;

fn curve(array: &PyArrayLike2<'_, f64, AllowTypeChange>, name: &str) -> PyResult<Vec<[f64; 2]>> {
    let view = array.as_array();
    if view.ncols() != 2 || view.nrows() == 0 {
        return Err(value_error(anyhow::anyhow!(
            "{name} must have the shape [m, 2] with m >= 1, got {:?}",
            view.shape()
        )));
    }
    let points: Vec<[f64; 2]> = view.rows().into_iter().map(|r| [r[0], r[1]]).collect();
    if let Some(k) = points
        .iter()
        .position(|p| !p[0].is_finite() || !p[1].is_finite())
    {
        return Err(value_error(anyhow::anyhow!(
            "{name}[{k}] is {:?}: coordinates must be finite",
            points[k]
        )));
    }
    Ok(points)
}

/// Chamfer distance: the mean distance from each point of `a` to the nearest of `b`, plus
/// the same from `b` to `a` (curves of any lengths).
#[pyfunction]
pub fn chamfer(
    a: PyArrayLike2<'_, f64, AllowTypeChange>,
    b: PyArrayLike2<'_, f64, AllowTypeChange>,
) -> PyResult<f64> {
    Ok(chamfer_distance(&curve(&a, "a")?, &curve(&b, "b")?))
}

/// Ordered distance `2 pi * mean |a_i - b_match(i)|^2` of two curves with the same number of
/// points: over every cyclic shift and both directions when `closed`, ends matched (either
/// direction) otherwise.
#[pyfunction]
#[pyo3(signature = (a, b, closed = true))]
pub fn ordered_distance(
    a: PyArrayLike2<'_, f64, AllowTypeChange>,
    b: PyArrayLike2<'_, f64, AllowTypeChange>,
    closed: bool,
) -> PyResult<f64> {
    let (a, b) = (curve(&a, "a")?, curve(&b, "b")?);
    let best = if closed {
        od_closed(&a, &b)
    } else {
        ordered_distance_open(&a, &b)
    };
    best.map(|d| d.value).map_err(value_error)
}

/// The similarity transform (and correspondence) that best lays `target` onto `traced`
/// (equal point counts): a dict with `translation`, `scale`, `angle` (radians), `mirrored`,
/// `shift`, `reversed` and `residual` (mean squared distance after alignment, in the
/// traced curve's units). The aligned target is `scale * R(angle) @ (mirror(p)) +
/// translation`.
#[pyfunction]
#[pyo3(signature = (target, traced, closed = true, allow_mirror = false))]
pub fn register<'py>(
    py: Python<'py>,
    target: PyArrayLike2<'py, f64, AllowTypeChange>,
    traced: PyArrayLike2<'py, f64, AllowTypeChange>,
    closed: bool,
    allow_mirror: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let (target, traced) = (curve(&target, "target")?, curve(&traced, "traced")?);
    let found = register_curves(
        &target,
        &traced,
        RegistrationOptions {
            closed,
            allow_mirror,
        },
    )
    .map_err(value_error)?;
    let out = PyDict::new(py);
    out.set_item("translation", (found.translation[0], found.translation[1]))?;
    out.set_item("scale", found.scale)?;
    out.set_item("angle", found.angle)?;
    out.set_item("mirrored", found.mirrored)?;
    out.set_item("shift", found.shift)?;
    out.set_item("reversed", found.reversed)?;
    out.set_item("residual", found.residual)?;
    Ok(out)
}
