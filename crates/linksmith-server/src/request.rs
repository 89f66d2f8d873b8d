//! The bodies the API accepts, checked field by field: a job (`POST /api/jobs`) becomes a
//! prepared target and validated design options; an upload (`POST /api/parse`) becomes the
//! points of a CSV, JSON or SVG document. Every refusal names its field.

use linksmith_app::DesignOptions;
use linksmith_synth::Target;
use serde_json::{Map, Value};

use crate::Preset;

/// Fewest points a target may have.
pub const MIN_POINTS: usize = 3;
/// Most points a target may have.
pub const MAX_POINTS: usize = 10_000;
/// Largest coordinate magnitude (beyond, distances overflow; the CLI refuses them too).
pub const MAX_COORDINATE: f64 = 1e100;
/// Most solutions a job may ask for (each is refined, checked and drawn).
pub const MAX_SOLUTIONS: usize = 20;

/// Fields of a job body, in the order the API documents them.
pub(crate) const JOB_FIELDS: [&str; 13] = [
    "points",
    "closed",
    "name",
    "units",
    "preset",
    "max_joints",
    "min_transmission",
    "max_extent",
    "front",
    "manufacturable",
    "max_layers",
    "solutions",
    "seed",
];

/// A refused body: the HTTP status, the message, and the field it is about.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Invalid {
    pub status: u16,
    pub message: String,
    pub field: Option<String>,
}

impl Invalid {
    fn field(field: &str, message: impl Into<String>) -> Invalid {
        Invalid {
            status: 400,
            message: message.into(),
            field: Some(field.to_string()),
        }
    }

    fn body(message: impl Into<String>) -> Invalid {
        Invalid {
            status: 400,
            message: message.into(),
            field: None,
        }
    }
}

/// A checked job: what [`linksmith_app::design`] takes besides the atlas.
#[derive(Debug, Clone)]
pub(crate) struct JobRequest {
    pub target: Target,
    pub options: DesignOptions,
    /// The preset asked for.
    pub preset: String,
}

/// The body as a JSON object.
fn object(body: &[u8]) -> Result<Map<String, Value>, Invalid> {
    let value: Value = serde_json::from_slice(body)
        .map_err(|e| Invalid::body(format!("the body is not valid JSON: {e}")))?;
    match value {
        Value::Object(map) => Ok(map),
        _ => Err(Invalid::body("the body must be a JSON object")),
    }
}

fn whole(map: &Map<String, Value>, field: &str, range: (u64, u64)) -> Result<Option<u64>, Invalid> {
    match map.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(value) => match value.as_u64() {
            Some(n) if (range.0..=range.1).contains(&n) => Ok(Some(n)),
            _ => Err(Invalid::field(
                field,
                format!(
                    "{field} must be a whole number in {}..={}, got {value}",
                    range.0, range.1
                ),
            )),
        },
    }
}

fn number(map: &Map<String, Value>, field: &str) -> Result<Option<f64>, Invalid> {
    match map.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(value) => value
            .as_f64()
            .filter(|v| v.is_finite())
            .map(Some)
            .ok_or_else(|| Invalid::field(field, format!("{field} must be a number, got {value}"))),
    }
}

fn boolean(map: &Map<String, Value>, field: &str) -> Result<Option<bool>, Invalid> {
    match map.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Bool(b)) => Ok(Some(*b)),
        Some(value) => Err(Invalid::field(
            field,
            format!("{field} must be true or false, got {value}"),
        )),
    }
}

fn text<'a>(map: &'a Map<String, Value>, field: &str) -> Result<Option<&'a str>, Invalid> {
    match map.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::String(s)) => Ok(Some(s)),
        Some(value) => Err(Invalid::field(
            field,
            format!("{field} must be a string, got {value}"),
        )),
    }
}

/// `points`: `[[x, y], ...]`, within the point and coordinate limits.
fn points(map: &Map<String, Value>) -> Result<Vec<[f64; 2]>, Invalid> {
    let bad = |message: String| Invalid::field("points", message);
    let list = match map.get("points") {
        None | Some(Value::Null) => return Err(bad("points is required: [[x, y], ...]".into())),
        Some(Value::Array(list)) => list,
        Some(_) => return Err(bad("points must be an array of [x, y] pairs".into())),
    };
    if !(MIN_POINTS..=MAX_POINTS).contains(&list.len()) {
        return Err(bad(format!(
            "points must have {MIN_POINTS} to {MAX_POINTS} entries, got {}",
            list.len()
        )));
    }
    list.iter()
        .enumerate()
        .map(|(k, point)| {
            let pair = point.as_array().filter(|p| p.len() == 2);
            let xy = pair.and_then(|p| Some([p[0].as_f64()?, p[1].as_f64()?]));
            match xy {
                Some([x, y]) if x.abs() <= MAX_COORDINATE && y.abs() <= MAX_COORDINATE => {
                    Ok([x, y])
                }
                Some(_) => Err(bad(format!(
                    "points[{k}] is beyond the largest coordinate magnitude {MAX_COORDINATE:e}"
                ))),
                None => Err(bad(format!(
                    "points[{k}] must be a pair of numbers [x, y], got {point}"
                ))),
            }
        })
        .collect()
}

/// A target name safe in file names and titles: letters, digits, `-`, `_`, `.`, at most 64.
fn clean_name(name: &str) -> String {
    let cleaned: String = name
        .chars()
        .filter(|c| !c.is_control())
        .map(|c| {
            if c.is_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    if cleaned.trim_matches(['_', '.']).is_empty() {
        "drawing".into()
    } else {
        cleaned
    }
}

/// The request field a library validation error is about: the option the error names, when
/// the API has a field of that name.
fn field_of(error: &anyhow::Error) -> Option<String> {
    match error.downcast_ref::<linksmith_synth::Error>() {
        Some(linksmith_synth::Error::Options { option, .. }) if JOB_FIELDS.contains(option) => {
            Some(option.to_string())
        }
        _ => None,
    }
}

/// Checks a job body and prepares its target and options.
pub(crate) fn parse_job(body: &[u8], presets: &[Preset]) -> Result<JobRequest, Invalid> {
    let map = object(body)?;
    if let Some(unknown) = map.keys().find(|k| !JOB_FIELDS.contains(&k.as_str())) {
        return Err(Invalid::field(
            unknown,
            format!(
                "unknown field {unknown:?}; the fields are {}",
                JOB_FIELDS.join(", ")
            ),
        ));
    }
    let points = points(&map)?;
    let closed = boolean(&map, "closed")?;
    let name = clean_name(text(&map, "name")?.unwrap_or("drawing"));
    let preset_name = text(&map, "preset")?.unwrap_or(&presets[0].name);
    let preset = presets
        .iter()
        .find(|p| p.name == preset_name)
        .ok_or_else(|| {
            let names: Vec<&str> = presets.iter().map(|p| p.name.as_str()).collect();
            Invalid::field(
                "preset",
                format!(
                    "unknown preset {preset_name:?}; the presets are {}",
                    names.join(", ")
                ),
            )
        })?;
    let mut synthesis = preset.options.clone();
    if let Some(n) = whole(&map, "max_joints", (0, 1000))? {
        synthesis.max_joints = Some(n as usize);
    }
    if let Some(deg) = number(&map, "min_transmission")? {
        synthesis.min_transmission_deg = deg;
    }
    match map.get("max_extent") {
        None => {}
        // null: no extent limit (the CLI's --no-max-extent).
        Some(Value::Null) => synthesis.max_extent = None,
        Some(_) => synthesis.max_extent = number(&map, "max_extent")?,
    }
    if let Some(front) = boolean(&map, "front")? {
        synthesis.front = front;
    }
    if let Some(n) = whole(&map, "solutions", (1, MAX_SOLUTIONS as u64))? {
        synthesis.solutions = n as usize;
    }
    if let Some(seed) = whole(&map, "seed", (0, u64::MAX))? {
        synthesis.seed = seed;
    }
    if let Some(units) = text(&map, "units")? {
        synthesis.units = Some(units.to_string());
    }
    let max_layers = whole(&map, "max_layers", (0, 1000))?.map(|n| n as usize);
    let options = DesignOptions {
        synthesis,
        manufacturable: boolean(&map, "manufacturable")?.unwrap_or(false),
        max_layers,
    };
    options.validate().map_err(|e| Invalid {
        status: 400,
        field: field_of(&e),
        message: e.to_string(),
    })?;
    let target = Target::new(
        &name,
        points,
        closed,
        linksmith_curve::preprocess::DEFAULT_HARMONICS,
    )
    .map_err(|e| Invalid::field("points", format!("points cannot be a target: {e}")))?;
    Ok(JobRequest {
        target,
        options,
        preset: preset.name.clone(),
    })
}

/// An uploaded curve, read.
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct Parsed {
    pub name: String,
    pub points: Vec<[f64; 2]>,
    /// Detected from the gap between the ends.
    pub closed: bool,
    /// An SVG document's physical unit.
    pub units: Option<String>,
}

/// `POST /api/parse`: `{"name": "file.svg", "text": "..."}`, the format from the name's
/// extension (`format` overrides: `csv`, `json` or `svg`).
pub(crate) fn parse_upload(body: &[u8]) -> Result<Parsed, Invalid> {
    let map = object(body)?;
    if let Some(unknown) = map
        .keys()
        .find(|k| !["name", "text", "format"].contains(&k.as_str()))
    {
        return Err(Invalid::field(
            unknown,
            format!("unknown field {unknown:?}; the fields are name, text, format"),
        ));
    }
    let file_name = text(&map, "name")?.unwrap_or("upload");
    let content = text(&map, "text")?
        .ok_or_else(|| Invalid::field("text", "text is required: the file's contents"))?;
    let extension = std::path::Path::new(file_name)
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let format = match text(&map, "format")? {
        Some(format) => format.to_ascii_lowercase(),
        None if extension.is_empty() => sniff(content).to_string(),
        None => extension,
    };
    let stem = std::path::Path::new(file_name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let curve_error = |e: linksmith_curve::Error| Invalid::field("text", e.to_string());
    let (points, units) = match format.as_str() {
        "csv" | "txt" | "tsv" => (
            linksmith_curve::parse_csv(content, file_name).map_err(curve_error)?,
            None,
        ),
        "json" => (
            linksmith_curve::parse_json(content, file_name).map_err(curve_error)?,
            None,
        ),
        "svg" => {
            let curve = linksmith_curve::parse_svg_with(
                content,
                file_name,
                &linksmith_curve::SvgOptions::default(),
            )
            .map_err(curve_error)?;
            (curve.points, curve.units.map(|u| u.unit))
        }
        other => {
            return Err(Invalid::field(
                "format",
                format!("unknown format {other:?}: use csv, json or svg"),
            ));
        }
    };
    if !(MIN_POINTS..=MAX_POINTS).contains(&points.len()) {
        return Err(Invalid::field(
            "text",
            format!(
                "the curve must have {MIN_POINTS} to {MAX_POINTS} points, got {}",
                points.len()
            ),
        ));
    }
    if let Some(k) = points
        .iter()
        .position(|p| !(p[0].abs() <= MAX_COORDINATE && p[1].abs() <= MAX_COORDINATE))
    {
        return Err(Invalid::field(
            "text",
            format!("point {} is beyond the largest coordinate magnitude", k + 1),
        ));
    }
    Ok(Parsed {
        name: clean_name(&stem),
        closed: linksmith_curve::detect_closed(&points).closed,
        points,
        units,
    })
}

/// The format of contents without a telling file name.
fn sniff(content: &str) -> &'static str {
    let start = content.trim_start_matches('\u{feff}').trim_start();
    if start.starts_with('<') {
        "svg"
    } else if start.starts_with('[') || start.starts_with('{') {
        "json"
    } else {
        "csv"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize) -> Value {
        Value::Array(
            (0..n)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / n as f64;
                    serde_json::json!([t.cos(), t.sin()])
                })
                .collect(),
        )
    }

    fn job(extra: Value) -> Result<JobRequest, Invalid> {
        let mut body = serde_json::json!({"points": circle(40)});
        for (k, v) in extra.as_object().unwrap() {
            body[k] = v.clone();
        }
        parse_job(body.to_string().as_bytes(), &Preset::library())
    }

    #[test]
    fn a_plain_body_gets_the_default_preset() {
        let request = job(serde_json::json!({})).unwrap();
        assert_eq!(request.preset, "default");
        assert!(request.target.closed);
        assert_eq!(request.target.name, "drawing");
        assert!(!request.options.manufacturable);
    }

    #[test]
    fn fields_map_onto_the_options() {
        let request = job(serde_json::json!({
            "preset": "reference", "max_joints": 7, "min_transmission": 15, "max_extent": null,
            "front": true, "manufacturable": true, "solutions": 3, "seed": 9, "closed": false,
            "name": "my curve/../x", "units": "mm",
        }))
        .unwrap();
        let s = &request.options.synthesis;
        assert_eq!(request.preset, "reference");
        assert_eq!(s.keep, linksmith_synth::SynthesisOptions::reference().keep);
        assert_eq!(s.max_joints, Some(7));
        assert_eq!(s.min_transmission_deg, 15.0);
        assert_eq!(s.max_extent, None);
        assert!(s.front && request.options.manufacturable);
        assert_eq!((s.solutions, s.seed), (3, 9));
        assert_eq!(s.units.as_deref(), Some("mm"));
        assert!(!request.target.closed);
        assert_eq!(request.target.name, "my_curve_.._x");
    }

    #[test]
    fn refusals_name_the_field() {
        for (extra, field) in [
            (serde_json::json!({"max_joints": 3}), "max_joints"),
            (serde_json::json!({"max_joints": 7.5}), "max_joints"),
            (
                serde_json::json!({"min_transmission": 95}),
                "min_transmission",
            ),
            (
                serde_json::json!({"min_transmission": "x"}),
                "min_transmission",
            ),
            (serde_json::json!({"max_extent": 0.5}), "max_extent"),
            (serde_json::json!({"preset": "nope"}), "preset"),
            (serde_json::json!({"solutions": 0}), "solutions"),
            (serde_json::json!({"solutions": 500}), "solutions"),
            (serde_json::json!({"closed": "yes"}), "closed"),
            (serde_json::json!({"max_layers": 0}), "max_layers"),
            (serde_json::json!({"units": "m m"}), "units"),
            (serde_json::json!({"colour": 1}), "colour"),
            (serde_json::json!({"points": [[0, 0], [1, 1]]}), "points"),
            (
                serde_json::json!({"points": [[0, 0], [1, 1], [2]]}),
                "points",
            ),
            (
                serde_json::json!({"points": [[0, 0], [1, 1], [1e300, 0]]}),
                "points",
            ),
            (
                serde_json::json!({"points": [[0, 0], [0, 0], [0, 0]]}),
                "points",
            ),
            (serde_json::json!({"points": "circle"}), "points"),
        ] {
            let error = job(extra.clone()).unwrap_err();
            assert_eq!(error.status, 400);
            assert_eq!(error.field.as_deref(), Some(field), "{extra}: {error:?}");
            assert!(error.message.contains(field), "{extra}: {}", error.message);
        }
        let many = serde_json::json!({"points": circle(MAX_POINTS + 1)});
        let error = parse_job(many.to_string().as_bytes(), &Preset::library()).unwrap_err();
        assert_eq!(error.field.as_deref(), Some("points"));
        for body in [&b"not json"[..], b"[1, 2]", b""] {
            let error = parse_job(body, &Preset::library()).unwrap_err();
            assert_eq!((error.status, error.field), (400, None));
        }
    }

    #[test]
    fn uploads_are_read_by_the_curve_parsers() {
        let csv = "x,y\n0,0\n1,0\n1,1\n0,1\n";
        let parsed = parse_upload(
            serde_json::json!({"name": "sq.csv", "text": csv})
                .to_string()
                .as_bytes(),
        )
        .unwrap();
        assert_eq!(parsed.points.len(), 4);
        assert_eq!(parsed.name, "sq");
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" viewBox="0 0 100 100"><path d="M 10 10 L 90 10 L 90 90 Z"/></svg>"#;
        let parsed = parse_upload(
            serde_json::json!({"name": "tri.svg", "text": svg})
                .to_string()
                .as_bytes(),
        )
        .unwrap();
        assert!(parsed.points.len() >= 3);
        assert!(parsed.closed);
        assert_eq!(parsed.units.as_deref(), Some("mm"));
        let sniffed = parse_upload(
            serde_json::json!({"text": "[[0,0],[1,0],[0,1]]"})
                .to_string()
                .as_bytes(),
        )
        .unwrap();
        assert_eq!(sniffed.points.len(), 3);
        let error = parse_upload(
            serde_json::json!({"name": "a.svg", "text": "<svg"})
                .to_string()
                .as_bytes(),
        )
        .unwrap_err();
        assert_eq!(error.field.as_deref(), Some("text"));
        let error = parse_upload(
            serde_json::json!({"name": "a.bmp", "text": "x"})
                .to_string()
                .as_bytes(),
        )
        .unwrap_err();
        assert_eq!(error.field.as_deref(), Some("format"));
    }
}
