//! The Python package's native module, `linksmith._linksmith`: it converts between Python
//! (numpy arrays, lists, JSON text) and the library, and calls [`linksmith_app`] and the
//! algorithm crates. It holds no pipeline logic: every option, default and result form is
//! the library's, the same the CLI and the web app use. Long calls release the GIL; a
//! synthesis runs on its own thread while this one delivers its progress to Python and
//! watches for Ctrl-C.

mod atlas;
mod design;
mod kinematics;
mod making;
mod mechanism;
mod metrics;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// An error of the library as a Python `ValueError`, with each cause its message does not
/// already include (as the CLI reports errors).
pub(crate) fn value_error(error: impl Into<anyhow::Error>) -> PyErr {
    let error = error.into();
    let mut message = error.to_string();
    for cause in error.chain().skip(1) {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
    }
    PyValueError::new_err(message)
}

#[pymodule]
fn _linksmith(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("JSON_SCHEMA", linksmith_app::JSON_SCHEMA)?;
    m.add(
        "PRESETS",
        linksmith_synth::SynthesisOptions::PRESETS
            .iter()
            .map(|(name, _)| *name)
            .collect::<Vec<_>>(),
    )?;
    m.add_class::<mechanism::PyMechanism>()?;
    m.add_class::<atlas::PyAtlas>()?;
    m.add_class::<design::PyDesign>()?;
    m.add_class::<design::PySolution>()?;
    m.add_function(wrap_pyfunction!(kinematics::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(kinematics::simulate_with_grad, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::chamfer, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::ordered_distance, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::register, m)?)?;
    m.add_function(wrap_pyfunction!(design::synthesize, m)?)?;
    m.add_function(wrap_pyfunction!(design::default_options, m)?)?;
    m.add_function(wrap_pyfunction!(making::layers, m)?)?;
    m.add_function(wrap_pyfunction!(making::build, m)?)?;
    Ok(())
}
