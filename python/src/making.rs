//! `layers` and `build`: the layering of a mechanism and its build files, by
//! [`linksmith_app::making`].

use std::path::PathBuf;

use linksmith_make::LayerOptions;
use linksmith_make::fabrication::FabricationOptions;
use pyo3::prelude::*;

use crate::mechanism::PyMechanism;
use crate::value_error;

fn layer_options(max_layers: Option<usize>, plates: bool) -> LayerOptions {
    LayerOptions {
        max_layers,
        plates,
        ..LayerOptions::default()
    }
}

/// Assigns every link to a layer so that no two links that cross during the motion share
/// one (the layering MILP), with a replay check: the `linksmith layers --json` object as
/// JSON text (`layers`, `links`, `plates`, `optimal`, `violations`, ...).
#[pyfunction]
#[pyo3(signature = (mechanism, max_layers = None, plates = true))]
pub fn layers(
    py: Python<'_>,
    mechanism: &PyMechanism,
    max_layers: Option<usize>,
    plates: bool,
) -> PyResult<String> {
    let mechanism = &mechanism.inner;
    let options = layer_options(max_layers, plates);
    let report = py
        .detach(|| linksmith_app::making::layer_mechanism(mechanism, &options))
        .map_err(value_error)?;
    Ok(report.to_json(mechanism).to_string())
}

/// Layers the mechanism and writes its build files into `out_dir` (cutting sheets, bill
/// of materials, assembly drawing, 3-D view), each atomically; returns the written paths.
/// Raises when a part cannot be made (holes, walls), or (after writing, as `linksmith
/// build` does) when the layering fails its replay check.
#[pyfunction]
#[pyo3(signature = (mechanism, out_dir, mm_per_unit = None, hole_mm = 4.0, bar_width_mm = 10.0, min_wall_mm = None, max_layers = None))]
#[allow(clippy::too_many_arguments)]
pub fn build(
    py: Python<'_>,
    mechanism: &PyMechanism,
    out_dir: PathBuf,
    mm_per_unit: Option<f64>,
    hole_mm: f64,
    bar_width_mm: f64,
    min_wall_mm: Option<f64>,
    max_layers: Option<usize>,
) -> PyResult<Vec<PathBuf>> {
    let mechanism = &mechanism.inner;
    let defaults = FabricationOptions::default();
    let fabrication = FabricationOptions {
        mm_per_unit,
        hole_diameter_mm: hole_mm,
        bar_width_mm,
        min_wall_mm: min_wall_mm.unwrap_or(defaults.min_wall_mm),
        ..defaults
    };
    let layer = layer_options(max_layers, true);
    py.detach(|| {
        let build =
            linksmith_app::making::build_mechanism(mechanism, &layer, &fabrication, &|_| {})?;
        let written = build.write_to(&out_dir)?;
        build.replay_check()?;
        anyhow::Ok(written)
    })
    .map_err(value_error)
}
