//! Making a mechanism: its links assigned to layers (checked by an independent replay of the
//! motion), and the files to build it from (layer table, 3-D view, cutting sheets), each in
//! the forms the front ends hand out.

use std::fmt::Write as _;

use anyhow::Context;
use linksmith_make::fabrication::{BuildFile, FabricationOptions, Scale, build_files};
use linksmith_make::{LayerOptions, Layering, Motion, layer_assignment, verify};
use linksmith_mech::Mechanism;
use serde_json::json;

/// A layering and what its replay check found (empty when valid).
#[derive(Debug, Clone)]
pub struct LayerReport {
    pub layering: Layering,
    pub violations: Vec<String>,
}

/// Assigns `mechanism`'s links to layers and replays the motion to check the result.
pub fn layer_mechanism(
    mechanism: &Mechanism,
    options: &LayerOptions,
) -> anyhow::Result<LayerReport> {
    let layering = layer_assignment(mechanism, options)?;
    let violations = verify(mechanism, &layering, options.steps);
    Ok(LayerReport {
        layering,
        violations,
    })
}

impl LayerReport {
    /// The JSON form (`layers --json`).
    pub fn to_json(&self, mechanism: &Mechanism) -> serde_json::Value {
        let layering = &self.layering;
        json!({
            "layers": layering.layers,
            "verified": self.violations.is_empty(),
            "optimal": layering.optimal,
            "greedy_fallback": layering.greedy_fallback,
            "lower_bound": layering.lower_bound,
            "backend": linksmith_make::BACKEND,
            "links": mechanism.edges().iter().zip(&layering.link_layers)
                .map(|(e, z)| json!({"joints": e, "layer": z}))
                .collect::<Vec<_>>(),
            "pins": layering.pins.iter()
                .map(|p| json!({"joint": p.joint, "span": p.span}))
                .collect::<Vec<_>>(),
            "parts": layering.parts.iter().enumerate()
                .map(|(i, p)| json!({
                    "kind": p.kind, "links": p.links, "joints": p.joints, "layer": layering.part_layer(i),
                }))
                .collect::<Vec<_>>(),
            "plates": layering.plate_count(),
            "split_plates": layering.split_plates.iter()
                .map(|p| json!({"links": p.links, "joints": p.joints}))
                .collect::<Vec<_>>(),
            "violations": self.violations,
            "seconds": layering.seconds,
        })
    }

    /// One line per rigid part that had to be cut as bars.
    pub fn split_plate_lines(&self, mechanism: &Mechanism) -> Vec<String> {
        self.layering
            .split_plates
            .iter()
            .map(|part| {
                format!(
                    "{} is cut as bars: as one plate, its outline blocks every stacking",
                    part.describe(mechanism.edges())
                )
            })
            .collect()
    }

    /// The layer table, the split plates, the solver's verdict and the replay check, as text.
    pub fn to_text(&self, mechanism: &Mechanism) -> String {
        let layering = &self.layering;
        let mut out = linksmith_make::fabrication::layer_table(mechanism, layering).to_text();
        out.push('\n');
        for line in self.split_plate_lines(mechanism) {
            let _ = writeln!(out, "{line}");
        }
        let _ = writeln!(
            out,
            "{} layers ({}; lower bound {}), solved in {:.3} s with {}",
            layering.layers,
            if layering.optimal {
                "optimal"
            } else if layering.greedy_fallback {
                "greedy fallback: the MILP gave up"
            } else {
                "not proven optimal: time limit"
            },
            layering.lower_bound,
            layering.seconds,
            linksmith_make::BACKEND
        );
        if self.violations.is_empty() {
            let _ = writeln!(out, "replay check: valid");
        } else {
            let _ = writeln!(out, "replay check: {} violations", self.violations.len());
            for v in &self.violations {
                let _ = writeln!(out, "  {v}");
            }
        }
        out
    }
}

/// What `build` makes: the layering it used, the scale, and every file (not yet written).
#[derive(Debug, Clone)]
pub struct Build {
    pub layers: LayerReport,
    pub scale: Scale,
    pub files: Vec<BuildFile>,
}

impl Build {
    /// Writes every file into `dir` (created if missing), each atomically; returns their
    /// paths in the order of [`Build::files`].
    pub fn write_to(&self, dir: &std::path::Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create directory {}", dir.display()))?;
        self.files
            .iter()
            .map(|file| {
                let path = dir.join(&file.name);
                crate::write_atomic(&path, file.contents.as_bytes())?;
                Ok(path)
            })
            .collect()
    }

    /// An error unless the independent replay of the motion found the layering valid
    /// (callers write the files first, so that a failed layering can be looked at).
    pub fn replay_check(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.layers.violations.is_empty(),
            "the layering failed the replay check: {}",
            self.layers.violations.join("; ")
        );
        Ok(())
    }

    /// One line: layers, plates and bars, optimality, the replay check.
    pub fn summary(&self) -> String {
        let layering = &self.layers.layering;
        format!(
            "{} layers, {} plates and {} bars ({}), replay check {}",
            layering.layers,
            layering.plate_count(),
            layering.parts.len() - layering.plate_count(),
            if layering.optimal {
                "optimal"
            } else {
                "not proven optimal"
            },
            if self.layers.violations.is_empty() {
                "valid".to_string()
            } else {
                format!("FAILED: {}", self.layers.violations.join("; "))
            },
        )
    }
}

/// Layers `mechanism` and makes its build files. Every part is checked (holes, walls) and
/// every file made before anything is returned; a failed replay check is an error.
/// `announce` hears the scale before the work starts, so it is never applied silently.
pub fn build_mechanism(
    mechanism: &Mechanism,
    layer: &LayerOptions,
    fabrication: &FabricationOptions,
    announce: &dyn Fn(&Scale),
) -> anyhow::Result<Build> {
    fabrication.validate()?;
    let scale = fabrication.scale(mechanism);
    announce(&scale);
    let layers = layer_mechanism(mechanism, layer)?;
    let motion = Motion::replay(mechanism, layer.steps).context("cannot simulate the mechanism")?;
    let files =
        build_files(mechanism, &layers.layering, &motion, fabrication).with_context(|| {
            format!(
                "cannot build at {:.4} mm per unit, holes {} mm, bars {} mm wide, walls {} mm",
                scale.mm_per_unit,
                fabrication.hole_diameter_mm,
                fabrication.bar_width_mm,
                fabrication.min_wall_mm
            )
        })?;
    Ok(Build {
        layers,
        scale,
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fourbar() -> Mechanism {
        Mechanism::from_json_str(
            r#"{"positions": [[0,0],[0,1],[3,3],[4,0]], "ground": [true,false,false,true],
                "edges": [[0,1],[1,2],[2,3]], "crank": [0,1], "target": 2, "units": "cm"}"#,
            "test",
        )
        .unwrap()
    }

    #[test]
    fn a_fourbar_layers_verifies_and_builds() {
        let mechanism = fourbar();
        let report = layer_mechanism(&mechanism, &LayerOptions::default()).unwrap();
        assert!(report.violations.is_empty());
        let json = report.to_json(&mechanism);
        assert_eq!(json["verified"], true);
        assert_eq!(json["links"].as_array().unwrap().len(), 3);
        assert!(report.to_text(&mechanism).contains("replay check: valid"));
        let announced = std::cell::Cell::new(0.0);
        let build = build_mechanism(
            &mechanism,
            &LayerOptions::default(),
            &FabricationOptions::default(),
            &|scale| announced.set(scale.mm_per_unit),
        )
        .unwrap();
        assert_eq!(announced.get(), 10.0, "cm gives 10 mm per unit");
        assert!(!build.files.is_empty());
        assert!(build.summary().contains("replay check valid"));
    }

    #[test]
    fn bad_fabrication_options_are_refused_before_any_work() {
        let options = FabricationOptions {
            hole_diameter_mm: -1.0,
            ..FabricationOptions::default()
        };
        let called = std::cell::Cell::new(false);
        let error = build_mechanism(&fourbar(), &LayerOptions::default(), &options, &|_| {
            called.set(true)
        })
        .unwrap_err();
        assert!(error.to_string().contains("hole_diameter_mm"), "{error}");
        assert!(!called.get());
    }
}
