//! The files of a finished job, made with the facade on first request and kept (within a
//! server-wide byte budget) until the job is forgotten.
//!
//! Names: `result.json` (the `synth --json` object), `report.html`, and per solution `k`
//! (from 1, best first) `solution-k.json` (the mechanism), `solution-k.svg` (animated),
//! `solution-k.gif`, `solution-k-build.zip` and each build file as
//! `solution-k-build/<name>` (`layers.txt`, `layers.json`, `assembly.html`, `layer-N.svg`,
//! `layer-N.dxf`, `pylinkage.json`); front entries as `front-J-joints.json/.svg/.gif`.

use std::collections::HashMap;
use std::io::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use linksmith_app::Design;
use linksmith_app::animation::{AnimationKind, animate};
use linksmith_app::outputs::{named_solutions, solution_animation};
use linksmith_make::LayerOptions;
use linksmith_make::fabrication::{BuildFile, FabricationOptions};
use linksmith_synth::Solution;

use crate::jobs::{Outcome, lock};

/// A file's bytes and type.
#[derive(Clone)]
pub(crate) struct File {
    pub bytes: axum::body::Bytes,
    pub content_type: &'static str,
}

/// Why a file cannot be served.
pub(crate) enum FileError {
    /// No such name for this job.
    NotFound,
    /// The facade could not make it (a build that cannot be cut, say): the message says why.
    Failed(String),
}

type Made = Result<File, String>;

/// The files of one job.
pub(crate) struct Files {
    /// File stems of the solutions, then the front entries (`linksmith_app::outputs`).
    stems: Vec<String>,
    made: Mutex<HashMap<String, Arc<OnceLock<Made>>>>,
    /// Build files per solution (front entries after the solutions), made once for the zip
    /// and the single files alike.
    builds: Vec<OnceLock<Result<Vec<BuildFile>, String>>>,
    held: AtomicUsize,
    server_bytes: Arc<AtomicUsize>,
    budget: usize,
}

impl Files {
    pub(crate) fn new(design: &Design, server_bytes: Arc<AtomicUsize>, budget: usize) -> Files {
        let stems: Vec<String> = named_solutions(&design.result)
            .into_iter()
            .map(|(stem, _)| stem)
            .collect();
        Files {
            builds: stems.iter().map(|_| OnceLock::new()).collect(),
            stems,
            made: Mutex::new(HashMap::new()),
            held: AtomicUsize::new(0),
            server_bytes,
            budget,
        }
    }

    /// The names a listing shows (build files are reachable too, by their own names).
    pub(crate) fn names(&self) -> Vec<String> {
        let mut names = vec!["result.json".to_string(), "report.html".to_string()];
        for stem in &self.stems {
            for suffix in [".json", ".svg", ".gif", "-build.zip"] {
                names.push(format!("{stem}{suffix}"));
            }
        }
        names
    }

    /// The file `name`, made now if it was not yet (blocking: call off the async threads).
    pub(crate) fn get(&self, outcome: &Outcome, name: &str) -> Result<File, FileError> {
        let Some(kind) = self.parse(name) else {
            return Err(FileError::NotFound);
        };
        if let Kind::BuildFile(index, file) = &kind {
            match self.build(outcome, *index) {
                Ok(files) if !files.iter().any(|f| f.name == *file) => {
                    return Err(FileError::NotFound);
                }
                Err(message) => return Err(FileError::Failed(message)),
                Ok(_) => {}
            }
        }
        let cell = lock(&self.made)
            .entry(name.to_string())
            .or_default()
            .clone();
        let mut fresh = false;
        let made = cell
            .get_or_init(|| {
                fresh = true;
                self.make(outcome, &kind)
            })
            .clone();
        if fresh && let Ok(file) = &made {
            let size = file.bytes.len();
            let total = self.server_bytes.fetch_add(size, Ordering::SeqCst) + size;
            if total > self.budget {
                // Over the budget: serve it, but do not keep it.
                self.server_bytes.fetch_sub(size, Ordering::SeqCst);
                lock(&self.made).remove(name);
            } else {
                self.held.fetch_add(size, Ordering::SeqCst);
            }
        }
        match made {
            Ok(file) => Ok(file),
            Err(message) => Err(FileError::Failed(message)),
        }
    }

    fn parse(&self, name: &str) -> Option<Kind> {
        match name {
            "result.json" => return Some(Kind::Result),
            "report.html" => return Some(Kind::Report),
            _ => {}
        }
        let (index, rest) = self
            .stems
            .iter()
            .enumerate()
            .find_map(|(k, stem)| Some((k, name.strip_prefix(stem.as_str())?)))?;
        // "solution-1" is a prefix of "solution-12": the rest must be a known suffix.
        match rest {
            ".json" => Some(Kind::Mechanism(index)),
            ".svg" => Some(Kind::Animation(index, AnimationKind::Svg)),
            ".gif" => Some(Kind::Animation(index, AnimationKind::Gif)),
            "-build.zip" => Some(Kind::BuildZip(index)),
            _ => rest
                .strip_prefix("-build/")
                .filter(|file| !file.is_empty())
                .map(|file| Kind::BuildFile(index, file.to_string())),
        }
    }

    fn solution(outcome: &Outcome, index: usize) -> &Solution {
        let result = &outcome.design.result;
        result
            .solutions
            .get(index)
            .unwrap_or_else(|| &result.front[index - result.solutions.len()])
    }

    fn build(&self, outcome: &Outcome, index: usize) -> Result<&[BuildFile], String> {
        self.builds[index]
            .get_or_init(|| {
                let mechanism = &Self::solution(outcome, index).mechanism;
                linksmith_app::making::build_mechanism(
                    mechanism,
                    &LayerOptions::default(),
                    &FabricationOptions::default(),
                    &|_| {},
                )
                .map(|build| build.files)
                .map_err(|e| format!("cannot make the build files: {e:#}"))
            })
            .as_ref()
            .map(Vec::as_slice)
            .map_err(Clone::clone)
    }

    fn make(&self, outcome: &Outcome, kind: &Kind) -> Made {
        let file = |bytes: Vec<u8>, content_type| File {
            bytes: bytes.into(),
            content_type,
        };
        match kind {
            Kind::Result => Ok(file(outcome.json.clone().into_bytes(), JSON)),
            Kind::Report => {
                let report = linksmith_app::report::synthesis_report(
                    &outcome.request.target,
                    &outcome.design,
                    linksmith_curve::preprocess::DEFAULT_HARMONICS,
                );
                let html = linksmith_viz::render_synthesis_report(&report);
                Ok(file(html.into_bytes(), HTML))
            }
            Kind::Mechanism(index) => {
                let mechanism = &Self::solution(outcome, *index).mechanism;
                Ok(file(mechanism.to_json_pretty().into_bytes(), JSON))
            }
            Kind::Animation(index, animation) => {
                let solution = Self::solution(outcome, *index);
                let options = solution_animation(*animation, solution, &outcome.request.target);
                let made = animate(&solution.mechanism, &options)
                    .map_err(|e| format!("cannot animate: {e:#}"))?;
                let content_type = if *animation == AnimationKind::Gif {
                    "image/gif"
                } else {
                    "image/svg+xml"
                };
                Ok(file(made.bytes, content_type))
            }
            Kind::BuildFile(index, name) => {
                let files = self.build(outcome, *index)?;
                let found = files
                    .iter()
                    .find(|f| f.name == *name)
                    .ok_or_else(|| format!("no build file {name:?}"))?;
                Ok(file(
                    found.contents.clone().into_bytes(),
                    content_type(&found.name),
                ))
            }
            Kind::BuildZip(index) => {
                let files = self.build(outcome, *index)?;
                let folder = format!("{}-build", self.stems[*index]);
                zip(&folder, files)
                    .map(|bytes| file(bytes, "application/zip"))
                    .map_err(|e| format!("cannot zip the build files: {e}"))
            }
        }
    }
}

impl Drop for Files {
    fn drop(&mut self) {
        self.server_bytes
            .fetch_sub(self.held.load(Ordering::SeqCst), Ordering::SeqCst);
    }
}

enum Kind {
    Result,
    Report,
    Mechanism(usize),
    Animation(usize, AnimationKind),
    BuildZip(usize),
    BuildFile(usize, String),
}

const JSON: &str = "application/json";
const HTML: &str = "text/html; charset=utf-8";

fn content_type(name: &str) -> &'static str {
    match name.rsplit('.').next().unwrap_or("") {
        "json" => JSON,
        "html" => HTML,
        "svg" => "image/svg+xml",
        "gif" => "image/gif",
        "zip" => "application/zip",
        _ => "text/plain; charset=utf-8",
    }
}

/// The build files in a zip, inside `folder/`.
fn zip(folder: &str, files: &[BuildFile]) -> zip::result::ZipResult<Vec<u8>> {
    let mut writer = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for file in files {
        writer.start_file(format!("{folder}/{}", file.name), options)?;
        writer.write_all(file.contents.as_bytes())?;
    }
    Ok(writer.finish()?.into_inner())
}
