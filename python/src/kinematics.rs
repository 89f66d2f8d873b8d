//! `simulate` and `simulate_with_grad`: batches of mechanisms as numpy arrays, through
//! [`linksmith_app::batch`].

use linksmith_app::batch::{Joints, PathLoss, gradient_many, simulate_many};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray3, PyArray4, PyArrayLike1, PyArrayLike2,
    PyArrayLikeDyn,
};
use pyo3::prelude::*;

use crate::mechanism::mechanisms_of;
use crate::value_error;

fn points(array: &PyArrayLike2<'_, f64, AllowTypeChange>, name: &str) -> PyResult<Vec<[f64; 2]>> {
    let view = array.as_array();
    if view.ncols() != 2 {
        return Err(value_error(anyhow::anyhow!(
            "{name} must have the shape [m, 2], got {:?}",
            view.shape()
        )));
    }
    Ok(view.rows().into_iter().map(|r| [r[0], r[1]]).collect())
}

/// Every joint of every mechanism at each absolute crank angle (radians):
/// `[B, n, T, 2]` float64 for `B` mechanisms (one mechanism gives `B = 1`), `n` the largest
/// joint count; with `target_only`, `[B, 1, T, 2]`: each mechanism's target joint (no
/// padding, far less memory for big batches). Padding joints, and a mechanism's positions
/// from the angle where it locks on, are NaN. The GIL is released while it runs, over all
/// cores.
#[pyfunction]
#[pyo3(signature = (mechanisms, angles, target_only = false))]
pub fn simulate<'py>(
    py: Python<'py>,
    mechanisms: &Bound<'py, PyAny>,
    angles: PyArrayLike1<'py, f64, AllowTypeChange>,
    target_only: bool,
) -> PyResult<Bound<'py, PyArray4<f64>>> {
    let mechanisms = mechanisms_of(mechanisms)?;
    let angles = angles.as_array().to_vec();
    let count = mechanisms.len();
    let kept = if target_only {
        Joints::Target
    } else {
        Joints::All
    };
    let motion = py
        .detach(|| simulate_many(&mechanisms, &angles, kept))
        .map_err(value_error)?;
    let array = numpy::ndarray::Array4::from_shape_vec(
        (count, motion.joints, motion.steps, 2),
        motion.positions,
    )
    .map_err(value_error)?;
    Ok(array.into_pyarray(py))
}

/// `(values [B], gradients [B, n, 2])`: a loss on the simulated paths and its gradient with
/// respect to every joint position (the stored configuration; link lengths follow it).
/// The loss is `sum(weights * X)` for `weights` shaped like `simulate`'s result, or with
/// `loss="chamfer"` the Chamfer distance from each target joint's path to `curve`, or with
/// `loss="ordered"` the ordered distance (`curve` with one point per angle; `closed` for
/// all cyclic shifts). A mechanism that locks within the angles gets NaN.
#[pyfunction]
#[pyo3(signature = (mechanisms, angles, weights = None, *, loss = None, curve = None, closed = true))]
#[allow(clippy::type_complexity)]
pub fn simulate_with_grad<'py>(
    py: Python<'py>,
    mechanisms: &Bound<'py, PyAny>,
    angles: PyArrayLike1<'py, f64, AllowTypeChange>,
    weights: Option<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    loss: Option<&str>,
    curve: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    closed: bool,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray3<f64>>)> {
    let mechanisms = mechanisms_of(mechanisms)?;
    let angles = angles.as_array().to_vec();
    let weights: Option<Vec<f64>> = weights.map(|w| w.as_array().iter().copied().collect());
    let curve = curve.map(|c| points(&c, "curve")).transpose()?;
    let path_loss = match (loss, &weights, &curve) {
        (None, Some(w), None) => PathLoss::Weighted(w),
        (Some("chamfer"), None, Some(c)) => PathLoss::Chamfer(c),
        (Some("ordered"), None, Some(c)) => PathLoss::OrderedDistance { curve: c, closed },
        _ => {
            return Err(value_error(anyhow::anyhow!(
                "give either weights (shaped like simulate's result) or loss=\"chamfer\" or \
                 loss=\"ordered\" with a curve"
            )));
        }
    };
    let joints = mechanisms
        .iter()
        .map(linksmith_mech::Mechanism::joint_count)
        .max()
        .unwrap_or(0);
    let results = py
        .detach(|| gradient_many(&mechanisms, &angles, path_loss))
        .map_err(value_error)?;
    let mut values = Vec::with_capacity(results.len());
    let mut gradients = vec![f64::NAN; results.len() * joints * 2];
    for (b, result) in results.iter().enumerate() {
        match result {
            Some((value, gradient)) => {
                values.push(*value);
                for (j, g) in gradient.iter().enumerate() {
                    gradients[(b * joints + j) * 2] = g[0];
                    gradients[(b * joints + j) * 2 + 1] = g[1];
                }
            }
            None => values.push(f64::NAN),
        }
    }
    let gradients = numpy::ndarray::Array3::from_shape_vec((results.len(), joints, 2), gradients)
        .map_err(value_error)?;
    Ok((values.into_pyarray(py), gradients.into_pyarray(py)))
}
