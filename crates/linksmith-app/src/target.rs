//! Reading a target for synthesis: the curve file, open or closed, the smoothing, and which
//! units the solutions are in (given, else the SVG document's physical size).

use std::path::Path;

use anyhow::Context;
use linksmith_synth::Target;

/// How to read a target file.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetSpec {
    /// SVG documents: the `id` of the element to read (default: the first path drawn).
    pub path_id: Option<String>,
    /// Open or closed; `None` detects it from the end gap.
    pub closed: Option<bool>,
    /// Fourier harmonics kept when smoothing the retrieval query.
    pub harmonics: usize,
    /// The solutions' units; `None` takes the SVG document's (mm, in, ...) if it has one.
    pub units: Option<String>,
}

impl Default for TargetSpec {
    fn default() -> Self {
        Self {
            path_id: None,
            closed: None,
            harmonics: linksmith_curve::preprocess::DEFAULT_HARMONICS,
            units: None,
        }
    }
}

/// A target read from a file.
#[derive(Debug, Clone)]
pub struct TargetFile {
    /// Named after the file's stem.
    pub target: Target,
    /// The units for [`linksmith_synth::SynthesisOptions::units`].
    pub units: Option<String>,
    /// True when the units came from the document rather than the spec.
    pub units_from_document: bool,
}

/// Reads and prepares the target in `path`.
pub fn read_target(path: &Path, spec: &TargetSpec) -> anyhow::Result<TargetFile> {
    let raw = linksmith_curve::read_curve_with(
        path,
        &linksmith_curve::ReadOptions {
            svg_path_id: spec.path_id.clone(),
        },
    )?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "target".into());
    let units_from_document = spec.units.is_none() && raw.units.is_some();
    let units = spec.units.clone().or(raw.units);
    let target = Target::new(&name, raw.points, spec.closed, spec.harmonics)
        .with_context(|| format!("cannot use {} as a target", path.display()))?;
    Ok(TargetFile {
        target,
        units,
        units_from_document,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_document_in_mm_gives_its_units_unless_units_are_given() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("stroke.svg");
        std::fs::write(
            &path,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="50mm" viewBox="0 0 100 50">
                 <path d="M 10 10 C 40 60 60 -10 90 40"/></svg>"#,
        )
        .unwrap();
        let read = read_target(&path, &TargetSpec::default()).unwrap();
        assert_eq!(read.units.as_deref(), Some("mm"));
        assert!(read.units_from_document);
        assert_eq!(read.target.name, "stroke");
        assert!(!read.target.closed);
        let given = TargetSpec {
            units: Some("in".into()),
            ..TargetSpec::default()
        };
        let read = read_target(&path, &given).unwrap();
        assert_eq!(read.units.as_deref(), Some("in"));
        assert!(!read.units_from_document);
    }
}
