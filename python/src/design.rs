//! `synthesize` and its results (`Design`, `Solution`), and the runner every long call
//! uses: the work on its own thread with the GIL released, its progress events handed to a
//! Python callable as JSON text, and Ctrl-C turned into cancellation and a
//! `KeyboardInterrupt`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::Duration;

use linksmith_app::retrievers::{Mode, Retrievers};
use linksmith_app::{Design, DesignOptions, Progress};
use linksmith_atlas::Atlas;
use linksmith_synth::{Solution, Target};
use pyo3::prelude::*;

use crate::atlas::PyAtlas;
use crate::mechanism::PyMechanism;
use crate::value_error;

/// How often the waiting thread looks for Ctrl-C and progress.
const POLL: Duration = Duration::from_millis(50);

/// Runs `work` on its own thread (the GIL released), forwarding its progress events to
/// `callback` (their JSON form, one string each) and cancelling it on Ctrl-C or when the
/// callback raises; that error is raised once the work has stopped.
pub(crate) fn run_with_progress<T: Send>(
    py: Python<'_>,
    callback: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&(dyn Fn(Progress) + Sync), &AtomicBool) -> anyhow::Result<T> + Send,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let (sender, receiver) = channel::<Progress>();
    std::thread::scope(|scope| {
        let cancel = &cancel;
        let worker = scope.spawn(move || {
            let progress = move |event: Progress| {
                // The receiver outlives the work; a send cannot fail before it ends.
                let _ = sender.send(event);
            };
            work(&progress, cancel)
        });
        let mut receiver: Receiver<Progress> = receiver;
        let mut raised: Option<PyErr> = None;
        loop {
            let (back, next) = py.detach(move || {
                let next = receiver.recv_timeout(POLL);
                (receiver, next)
            });
            receiver = back;
            match next {
                Ok(event) => {
                    if let (Some(callback), None) = (callback, &raised) {
                        let text = serde_json::to_string(&event).unwrap_or_default();
                        if let Err(error) = callback.call1((text,)) {
                            cancel.store(true, Ordering::SeqCst);
                            raised = Some(error);
                        }
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            if raised.is_none()
                && let Err(error) = py.check_signals()
            {
                cancel.store(true, Ordering::SeqCst);
                raised = Some(error);
            }
        }
        let outcome = worker
            .join()
            .unwrap_or_else(|_| Err(anyhow::anyhow!("the work panicked")));
        match (raised, outcome) {
            (Some(error), _) => Err(error),
            (None, outcome) => outcome.map_err(value_error),
        }
    })
}

/// The atlas a call names: an `Atlas`, a directory, or `None` for the default atlas (built
/// on first use, as the CLI does).
pub(crate) enum AtlasChoice {
    Open(Arc<Atlas>),
    Dir(PathBuf),
    Default,
}

impl AtlasChoice {
    pub(crate) fn of(value: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let Some(value) = value.filter(|v| !v.is_none()) else {
            return Ok(Self::Default);
        };
        if let Ok(atlas) = value.cast::<PyAtlas>() {
            return Ok(Self::Open(atlas.get().inner.clone()));
        }
        let dir: PathBuf = value.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(
                "atlas must be a linksmith.Atlas, a directory path, or None for the default atlas",
            )
        })?;
        Ok(Self::Dir(dir))
    }

    pub(crate) fn is_default(&self) -> bool {
        matches!(self, Self::Default)
    }

    /// Opens (or builds, for the default) the atlas, checksums verified as the CLI does.
    pub(crate) fn open(
        &self,
        progress: &(dyn Fn(Progress) + Sync),
        cancel: &AtomicBool,
    ) -> anyhow::Result<Arc<Atlas>> {
        let dir = match self {
            Self::Open(atlas) => return Ok(atlas.clone()),
            Self::Dir(dir) => Some(dir.as_path()),
            Self::Default => None,
        };
        linksmith_app::atlas::open_or_build_default_atlas(
            dir,
            linksmith_app::atlas::DEFAULT_ATLAS_SIZE,
            progress,
            cancel,
        )
        .map(Arc::new)
    }
}

/// The options `synthesize` would use for `preset` with `overrides` (a JSON object of
/// option names to values), as a JSON object: the library's defaults, validated.
#[pyfunction]
#[pyo3(signature = (preset = "default", overrides = "{}"))]
pub fn default_options(preset: &str, overrides: &str) -> PyResult<String> {
    let options = design_options(preset, overrides)?;
    let mut value = serde_json::to_value(&options.synthesis).map_err(value_error)?;
    value["manufacturable"] = options.manufacturable.into();
    value["max_layers"] = options.max_layers.into();
    Ok(value.to_string())
}

fn design_options(preset: &str, overrides: &str) -> PyResult<DesignOptions> {
    let overrides: serde_json::Value = serde_json::from_str(overrides).map_err(value_error)?;
    let Some(map) = overrides.as_object() else {
        return Err(value_error(anyhow::anyhow!(
            "the options must be a JSON object"
        )));
    };
    DesignOptions::from_overrides(preset, map).map_err(value_error)
}

/// Designs mechanisms whose target joint traces `points` (`[m, 2]`): retrieval from the
/// atlas, refinement, the final check, as `linksmith synth`. `overrides` is a JSON object
/// of option names (see `default_options`) over the preset. With `out`, every solution's
/// JSON and picture is written there once the run is done (nothing when it is interrupted).
#[pyfunction]
#[pyo3(signature = (points, closed = None, *, atlas = None, name = "drawing", units = None, preset = "default", overrides = "{}", progress = None, out = None))]
#[allow(clippy::too_many_arguments)]
pub fn synthesize(
    py: Python<'_>,
    points: Vec<[f64; 2]>,
    closed: Option<bool>,
    atlas: Option<&Bound<'_, PyAny>>,
    name: &str,
    units: Option<String>,
    preset: &str,
    overrides: &str,
    progress: Option<&Bound<'_, PyAny>>,
    out: Option<PathBuf>,
) -> PyResult<PyDesign> {
    let mut options = design_options(preset, overrides)?;
    if units.is_some() {
        options.synthesis.units = units;
    }
    let target = Target::new(
        name,
        points,
        closed,
        linksmith_curve::preprocess::DEFAULT_HARMONICS,
    )
    .map_err(value_error)?;
    let choice = AtlasChoice::of(atlas)?;
    let retrievers = Retrievers::new(Mode::Auto, None, None, choice.is_default());
    let target = Arc::new(target);
    let design = run_with_progress(py, progress, |progress, cancel| {
        let atlas = choice.open(progress, cancel)?;
        let design =
            linksmith_app::design(&target, &atlas, &retrievers, &options, progress, cancel)?;
        if let Some(dir) = &out {
            linksmith_app::outputs::write_outputs(dir, &target, &design.result)?;
        }
        Ok(design)
    })?;
    Ok(PyDesign {
        design: Arc::new(design),
        target,
    })
}

/// The outcome of `synthesize`: solutions best first, the front (with `front=True`),
/// timings and counts; `to_json()` is what `linksmith synth --json` prints.
#[pyclass(name = "Design", module = "linksmith._linksmith", frozen)]
pub struct PyDesign {
    design: Arc<Design>,
    target: Arc<Target>,
}

impl PyDesign {
    fn solution(&self, in_front: bool, index: usize) -> PySolution {
        PySolution {
            design: self.design.clone(),
            target: self.target.clone(),
            in_front,
            index,
        }
    }
}

fn json_object<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = linksmith_app::to_json_text(value).map_err(value_error)?;
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl PyDesign {
    /// Solutions, best first.
    #[getter]
    fn solutions(&self) -> Vec<PySolution> {
        (0..self.design.result.solutions.len())
            .map(|k| self.solution(false, k))
            .collect()
    }

    /// With `front=True`: the best solution at each joint count, fewest joints first.
    #[getter]
    fn front(&self) -> Vec<PySolution> {
        if !self.design.options.synthesis.front {
            return Vec::new();
        }
        (0..self.design.result.front.len())
            .map(|k| self.solution(true, k))
            .collect()
    }

    /// Seconds per stage (`retrieval_s`, `stage1_s`, `stage2_s`, `verify_s`, `total_s`).
    #[getter]
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_object(py, &self.design.result.timings)
    }

    /// Candidates at each stage and why refused candidates were refused.
    #[getter]
    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_object(py, &self.design.result.counts)
    }

    /// The options the run used.
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_object(py, &self.design.options.synthesis)
    }

    #[getter]
    fn target_name(&self) -> String {
        self.design.target_name.clone()
    }

    #[getter]
    fn closed(&self) -> bool {
        self.design.closed
    }

    /// The target's points as given.
    #[getter]
    fn target(&self) -> Vec<[f64; 2]> {
        self.target.raw.clone()
    }

    /// The versioned JSON form (`"schema": 1`), as `synth --json` prints it.
    fn to_json(&self) -> PyResult<String> {
        linksmith_app::to_json_text(&self.design.to_json()).map_err(value_error)
    }

    /// Writes every solution's (and front entry's) mechanism JSON and picture into `dir`,
    /// as `synth --out` does.
    fn write(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        let (design, target) = (&self.design, &self.target);
        py.detach(|| linksmith_app::outputs::write_outputs(&dir, target, &design.result))
            .map_err(value_error)
    }

    fn __len__(&self) -> usize {
        self.design.result.solutions.len()
    }

    fn __repr__(&self) -> String {
        let best = self.design.result.solutions.first();
        format!(
            "Design({:?}, {} solutions{})",
            self.design.target_name,
            self.design.result.solutions.len(),
            best.map(|s| format!(
                ", best CD {:.4} OD {:.4} with {} joints",
                s.cd,
                s.od,
                s.joints()
            ))
            .unwrap_or_default()
        )
    }
}

/// One solution of a `Design`.
#[pyclass(
    name = "Solution",
    module = "linksmith._linksmith",
    frozen,
    skip_from_py_object
)]
#[derive(Clone)]
pub struct PySolution {
    design: Arc<Design>,
    target: Arc<Target>,
    in_front: bool,
    index: usize,
}

impl PySolution {
    fn get(&self) -> &Solution {
        let result = &self.design.result;
        if self.in_front {
            &result.front[self.index]
        } else {
            &result.solutions[self.index]
        }
    }
}

#[pymethods]
impl PySolution {
    #[getter]
    fn mechanism(&self) -> PyMechanism {
        PyMechanism::new(self.get().mechanism.clone())
    }

    /// Chamfer distance to the target, in the target's units.
    #[getter]
    fn cd(&self) -> f64 {
        self.get().cd
    }

    /// Ordered distance (with the 2 pi factor), in the target's units squared.
    #[getter]
    fn od(&self) -> f64 {
        self.get().od
    }

    #[getter]
    fn joints(&self) -> usize {
        self.get().joints()
    }

    /// Smallest transmission angle over the motion, degrees (0 = a dead centre).
    #[getter]
    fn min_transmission_deg(&self) -> f64 {
        self.get().min_transmission_deg
    }

    /// The box of every joint over the motion, relative to the target's box (diagonals).
    #[getter]
    fn extent_ratio(&self) -> f64 {
        self.get().extent_ratio
    }

    /// What solutions are ranked by, lower first (floor-free Chamfer plus weighted OD,
    /// normalised by the target's size).
    #[getter]
    fn rank(&self) -> f64 {
        self.get().rank
    }

    /// The `synth --json` object of this solution.
    fn to_json(&self) -> PyResult<String> {
        let json = self.design.to_json();
        let list = if self.in_front {
            json.front.unwrap_or_default()
        } else {
            json.solutions
        };
        linksmith_app::to_json_text(&list[self.index]).map_err(value_error)
    }

    /// The animated SVG: the mechanism turning, its path, and the target under it.
    #[pyo3(signature = (frames = None, width = None))]
    fn animate(
        &self,
        py: Python<'_>,
        frames: Option<usize>,
        width: Option<u32>,
    ) -> PyResult<String> {
        let solution = self.get();
        let mut options = linksmith_app::outputs::solution_animation(
            linksmith_app::animation::AnimationKind::Svg,
            solution,
            &self.target,
        );
        options.frames = frames.unwrap_or(options.frames);
        options.width = width.or(options.width);
        let animation = py
            .detach(|| linksmith_app::animation::animate(&solution.mechanism, &options))
            .map_err(value_error)?;
        String::from_utf8(animation.bytes).map_err(value_error)
    }

    /// The still picture `synth` writes: the mechanism, its path and the target.
    fn svg(&self) -> String {
        linksmith_app::outputs::solution_svg(self.get(), &self.target)
    }

    fn _repr_svg_(&self, py: Python<'_>) -> PyResult<String> {
        self.animate(py, None, Some(480))
    }

    fn __repr__(&self) -> String {
        let s = self.get();
        format!(
            "Solution({} joints, CD {:.4}, OD {:.4}, transmission >= {:.1} deg, extent {:.2}x)",
            s.joints(),
            s.cd,
            s.od,
            s.min_transmission_deg,
            s.extent_ratio
        )
    }
}
