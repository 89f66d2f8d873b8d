//! Reading curves: CSV-like text, JSON and SVG path data.
//!
//! * **CSV** (`.csv`, `.txt`, `.tsv`): one point `x,y` per line. Cells are separated by a
//!   comma, a semicolon, a tab or spaces (runs of whitespace count once; whitespace around a
//!   comma or semicolon is allowed). Blank lines are skipped, and `#` starts a comment that
//!   runs to the end of the line. The first non-comment line may be a header whose cells are
//!   all non-numeric (`x,y`; a cell that starts like a number, such as `1.2.3`, is a broken
//!   number, not a header). Rows must have exactly two cells: extra columns are an error
//!   (rather than silently dropping data), naming the first extra cell.
//! * **JSON** (`.json`): `[[x, y], ...]` or `{"points": [[x, y], ...]}` (a leading byte
//!   order mark is skipped, as in CSV).
//! * **SVG** (`.svg`): the **first** `<path>` element drawn (without one, the first rect,
//!   circle, ellipse, line, polyline or polygon), or the element [`ReadOptions::svg_path_id`]
//!   names, as drawn: every `transform` applied (see [`crate::svg`]). y is flipped (SVG's y axis points down)
//!   so the curve appears upright. A document sized in mm, cm, in, pt or pc gives points in
//!   that unit, named in [`RawCurve::units`].
//!
//! Every reader checks the result ([`validate`]): at least 3 distinct points, all finite
//! and within [`MAX_COORDINATE`], positive length, spanning at least [`MIN_EXTENT`]. Files
//! over [`MAX_FILE_BYTES`] are refused before reading.

use std::path::Path;

use crate::error::{Error, Result};

pub use crate::points::{MAX_COORDINATE, MAX_FILE_BYTES, MIN_EXTENT, validate};

/// Points as read from a file, before any resampling.
#[derive(Clone, Debug, PartialEq)]
pub struct RawCurve {
    /// The points in file order.
    pub points: Vec<[f64; 2]>,
    /// The file name (or other label) the points came from, for messages.
    pub source_name: String,
    /// The physical unit of the points (`"mm"`, `"cm"`, `"in"`, `"pt"`, `"pc"`), known only
    /// for SVG documents sized in one; `None` for unitless coordinates.
    pub units: Option<String>,
}

/// Options for [`read_curve_with`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// For `.svg` files: the `id` of the element to read instead of the first path (see
    /// [`crate::svg::SvgOptions::path_id`]). The other formats have no ids and ignore it.
    pub svg_path_id: Option<String>,
}

/// Reads a curve file, choosing the format by extension (case-insensitive): `.csv`,
/// `.txt`, `.tsv` as CSV; `.json`; `.svg`. [`read_curve_with`] with default options.
pub fn read_curve(path: impl AsRef<Path>) -> Result<RawCurve> {
    read_curve_with(path, &ReadOptions::default())
}

/// [`read_curve`] with [`ReadOptions`] (which SVG element to read).
pub fn read_curve_with(path: impl AsRef<Path>, options: &ReadOptions) -> Result<RawCurve> {
    let path = path.as_ref();
    let source_name = path.display().to_string();
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if !matches!(extension.as_str(), "csv" | "txt" | "tsv" | "json" | "svg") {
        return Err(Error::UnsupportedExtension {
            path: path.to_path_buf(),
            extension,
        });
    }
    let io_error = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let size = std::fs::metadata(path).map_err(io_error)?.len();
    if size > MAX_FILE_BYTES {
        return Err(Error::FileTooLarge {
            path: path.to_path_buf(),
            size,
            limit: MAX_FILE_BYTES,
        });
    }
    // Read at most one byte past the limit: a device or a pipe (a link to `/dev/zero`
    // named `.csv`) has no size to check first, and would be read without end.
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(
        &mut std::io::Read::take(
            std::fs::File::open(path).map_err(io_error)?,
            MAX_FILE_BYTES + 1,
        ),
        &mut bytes,
    )
    .map_err(io_error)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(Error::FileTooLarge {
            path: path.to_path_buf(),
            size: bytes.len() as u64,
            limit: MAX_FILE_BYTES,
        });
    }
    let text = String::from_utf8_lossy(&bytes);
    let (points, units) = match extension.as_str() {
        "json" => (parse_json(&text, &source_name)?, None),
        "svg" => {
            let svg_options = crate::svg::SvgOptions {
                path_id: options.svg_path_id.clone(),
            };
            let curve = crate::svg::parse_svg_with(&text, &source_name, &svg_options)?;
            (curve.points, curve.units.map(|u| u.unit))
        }
        _ => (parse_csv(&text, &source_name)?, None),
    };
    Ok(RawCurve {
        points,
        source_name,
        units,
    })
}

/// One cell of a CSV row: 1-based column and text.
struct Cell<'a> {
    column: usize,
    text: &'a str,
}

/// Splits a row into cells; `Err(column)` for an empty cell (a comma or semicolon at the
/// start of the row or right after another one). A trailing separator is ignored.
fn split_cells(row: &str) -> std::result::Result<Vec<Cell<'_>>, usize> {
    let chars: Vec<(usize, char)> = row.char_indices().collect();
    let is_separator = |c: char| c == ',' || c == ';';
    let mut cells = Vec::new();
    let mut pending_separator = false;
    let mut k = 0;
    while k < chars.len() {
        let (start, ch) = chars[k];
        if ch.is_whitespace() {
            k += 1;
            continue;
        }
        if is_separator(ch) {
            if pending_separator || cells.is_empty() {
                return Err(k + 1);
            }
            pending_separator = true;
            k += 1;
            continue;
        }
        let column = k + 1;
        while k < chars.len() && !chars[k].1.is_whitespace() && !is_separator(chars[k].1) {
            k += 1;
        }
        let end = chars.get(k).map_or(row.len(), |&(i, _)| i);
        cells.push(Cell {
            column,
            text: &row[start..end],
        });
        pending_separator = false;
    }
    Ok(cells)
}

/// A header cell: not a number, nor something that starts like one (`1.2.3` is a broken
/// number, not a column name, and a first row of them is an error rather than a header
/// dropped without a word).
fn is_header_cell(text: &str) -> bool {
    if text.parse::<f64>().is_ok() {
        return false;
    }
    let rest = text.strip_prefix(['+', '-']).unwrap_or(text);
    let rest = rest.strip_prefix('.').unwrap_or(rest);
    !rest.starts_with(|c: char| c.is_ascii_digit())
}

/// Parses CSV-like text (see the module docs); `source_name` labels error messages.
pub fn parse_csv(text: &str, source_name: &str) -> Result<Vec<[f64; 2]>> {
    let mut points = Vec::new();
    let mut seen_content = false;
    for (index, full_line) in text.lines().enumerate() {
        let line = index + 1;
        let row = match full_line.find('#') {
            Some(k) => &full_line[..k],
            None => full_line,
        };
        let row = row.strip_prefix('\u{feff}').unwrap_or(row);
        if row.trim().is_empty() {
            continue;
        }
        let cells = split_cells(row).map_err(|column| Error::EmptyCell {
            source_name: source_name.to_string(),
            line,
            column,
            row: cut(row.trim()),
        })?;
        let first_content = !seen_content;
        seen_content = true;
        if first_content && cells.iter().all(|c| is_header_cell(c.text)) {
            continue; // header
        }
        if cells.len() != 2 {
            let column = match cells.get(2) {
                Some(extra) => extra.column,
                None => row.trim_end().chars().count() + 1,
            };
            return Err(Error::ColumnCount {
                source_name: source_name.to_string(),
                line,
                column,
                found: cells.len(),
                row: cut(row.trim()),
            });
        }
        let mut point = [0.0; 2];
        for (slot, cell) in point.iter_mut().zip(&cells) {
            let value: f64 = cell.text.parse().map_err(|_| Error::NotANumber {
                source_name: source_name.to_string(),
                line,
                column: cell.column,
                text: cut(cell.text),
            })?;
            if !value.is_finite() {
                return Err(Error::NonFinite {
                    source_name: source_name.to_string(),
                    line,
                    column: cell.column,
                    text: cut(cell.text),
                });
            }
            if value.abs() > MAX_COORDINATE {
                return Err(Error::TooLarge {
                    source_name: source_name.to_string(),
                    line,
                    column: cell.column,
                    value,
                    max: MAX_COORDINATE,
                });
            }
            *slot = value;
        }
        points.push(point);
    }
    validate(&points, source_name)?;
    Ok(points)
}

/// Parses `[[x, y], ...]` or `{"points": [[x, y], ...]}`.
pub fn parse_json(text: &str, source_name: &str) -> Result<Vec<[f64; 2]>> {
    // A byte order mark (as some Windows editors write) is not JSON, but no content either.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(Error::Empty {
            source_name: source_name.to_string(),
        });
    }
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::Json {
        source_name: source_name.to_string(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    let shape_error = |location: String, message: String| Error::JsonShape {
        source_name: source_name.to_string(),
        location,
        message,
    };
    let (array, prefix) = match &value {
        serde_json::Value::Array(a) => (a, ""),
        serde_json::Value::Object(o) => match o.get("points") {
            Some(serde_json::Value::Array(a)) => (a, "points"),
            Some(other) => {
                return Err(shape_error(
                    "points".into(),
                    format!("expected an array of [x, y] pairs, found {}", brief(other)),
                ));
            }
            None => {
                return Err(shape_error(
                    "top level".into(),
                    "expected [[x, y], ...] or an object with a \"points\" array".into(),
                ));
            }
        },
        other => {
            return Err(shape_error(
                "top level".into(),
                format!(
                    "expected [[x, y], ...] or {{\"points\": ...}}, found {}",
                    brief(other)
                ),
            ));
        }
    };
    let mut points = Vec::with_capacity(array.len());
    for (i, item) in array.iter().enumerate() {
        let pair = match item.as_array() {
            Some(pair) if pair.len() == 2 => pair,
            _ => {
                return Err(shape_error(
                    format!("{prefix}[{i}]"),
                    format!("expected an [x, y] pair, found {}", brief(item)),
                ));
            }
        };
        let mut point = [0.0; 2];
        for (c, (slot, v)) in point.iter_mut().zip(pair).enumerate() {
            *slot = v.as_f64().ok_or_else(|| {
                shape_error(
                    format!("{prefix}[{i}][{c}]"),
                    format!("expected a number, found {}", brief(v)),
                )
            })?;
        }
        points.push(point);
    }
    validate(&points, source_name)?;
    Ok(points)
}

/// `text` for a message: at most 60 characters, `...` marking a cut (a row or a number can
/// be megabytes long).
fn cut(text: &str) -> String {
    match text.char_indices().nth(60) {
        Some((end, _)) => format!("{}...", &text[..end]),
        None => text.to_string(),
    }
}

fn brief(value: &serde_json::Value) -> String {
    let mut text = value.to_string();
    if text.len() > 60 {
        let mut cut = 57;
        while !text.is_char_boundary(cut) {
            cut -= 1;
        }
        text.truncate(cut);
        text.push_str("...");
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_variants() {
        let text = "# a comment\nx,y\n0,0\n\n1;0\n1\t1   # trailing comment\n 0  1 \n2 , 3\n";
        let p = parse_csv(text, "t.csv").unwrap();
        assert_eq!(
            p,
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [2.0, 3.0]]
        );
        let no_header = parse_csv("1e-3,2\n-1,.5\n3,4", "t").unwrap();
        assert_eq!(no_header[0], [1e-3, 2.0]);
    }

    /// Regression: a circle of radius 1e300 gave infinite arc lengths and null distances.
    #[test]
    fn coordinates_too_large_for_distances_are_named() {
        let e = parse_csv("# big\n0,0\n1e300,0\n0,1", "t.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.csv:3:1: 1e300 is too large (coordinates must lie within +-1e100, or distances overflow); scale the curve down"
        );
        let e = parse_json("[[0,0],[1,-2e150],[0,1]]", "t.json").unwrap_err();
        assert!(e.to_string().contains("-2e150 is too large"), "{e}");
        assert!(parse_csv("0,0\n1e99,0\n0,1", "t.csv").is_ok());
    }

    #[test]
    fn csv_errors_name_line_column_and_value() {
        let e = parse_csv("0,0\n1,abc\n2,2\n", "f.csv").unwrap_err();
        assert_eq!(e.to_string(), "f.csv:2:3: cannot read \"abc\" as a number");
        let e = parse_csv("0,0\n1,2,3\n2,2\n", "f.csv").unwrap_err();
        assert!(
            matches!(
                e,
                Error::ColumnCount {
                    line: 2,
                    column: 5,
                    found: 3,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_csv("0,0\n1\n2,2\n", "f.csv").unwrap_err();
        assert!(
            matches!(
                e,
                Error::ColumnCount {
                    line: 2,
                    found: 1,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_csv("0,0\n1,,2\n", "f.csv").unwrap_err();
        assert!(
            matches!(
                e,
                Error::EmptyCell {
                    line: 2,
                    column: 3,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_csv("0,0\n1,NaN\n2,2\n", "f.csv").unwrap_err();
        assert!(
            e.to_string().contains("f.csv:2:3") && e.to_string().contains("NaN"),
            "{e}"
        );
        let e = parse_csv("0,0\ninf,1\n2,2\n", "f.csv").unwrap_err();
        assert!(matches!(e, Error::NonFinite { .. }), "{e}");
        assert!(matches!(
            parse_csv("", "f").unwrap_err(),
            Error::Empty { .. }
        ));
        assert!(matches!(
            parse_csv("# only\n\n", "f").unwrap_err(),
            Error::Empty { .. }
        ));
        assert!(matches!(
            parse_csv("x,y\n", "f").unwrap_err(),
            Error::Empty { .. }
        ));
        let e = parse_csv("1,1\n1,1\n1,1\n", "f").unwrap_err();
        assert!(matches!(e, Error::ZeroLength { .. }), "{e}");
        let e = parse_csv("1,1\n", "f").unwrap_err();
        assert!(matches!(e, Error::TooFewPoints { distinct: 1, .. }), "{e}");
        let e = parse_csv("1,1\n2,2\n1,1\n2,2\n", "f").unwrap_err();
        assert!(
            matches!(
                e,
                Error::TooFewPoints {
                    distinct: 2,
                    total: 4,
                    ..
                }
            ),
            "{e}"
        );
        // A header only counts on the first content line.
        let e = parse_csv("0,0\nx,y\n", "f").unwrap_err();
        assert!(
            matches!(
                e,
                Error::NotANumber {
                    line: 2,
                    column: 1,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn json_variants_and_errors() {
        let a = parse_json("[[0,0],[1,0],[1,1]]", "j").unwrap();
        let b = parse_json("{\"points\": [[0,0],[1,0],[1,1]], \"name\": \"x\"}", "j").unwrap();
        assert_eq!(a, b);
        let e = parse_json("[[0,0],[1,\"a\"],[1,1]]", "j.json").unwrap_err();
        assert!(
            e.to_string().contains("[1][1]") && e.to_string().contains("\"a\""),
            "{e}"
        );
        let e = parse_json("[[0,0],[1,0,3]]", "j.json").unwrap_err();
        assert!(e.to_string().contains("[1]"), "{e}");
        let e = parse_json("[[0,0],\n[1,0", "j.json").unwrap_err();
        assert!(matches!(e, Error::Json { line: 2, .. }), "{e}");
        assert!(matches!(
            parse_json("  ", "j").unwrap_err(),
            Error::Empty { .. }
        ));
        assert!(parse_json("{\"pts\": []}", "j").is_err());
        assert!(matches!(
            parse_json("[]", "j").unwrap_err(),
            Error::Empty { .. }
        ));
    }

    #[test]
    fn read_curve_dispatches_and_checks() {
        let dir = std::env::temp_dir().join(format!("linksmith-curve-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("a.CSV");
        std::fs::write(&csv, "0 0\n1 0\n1 1\n").unwrap();
        assert_eq!(read_curve(&csv).unwrap().points.len(), 3);
        let json = dir.join("a.json");
        std::fs::write(&json, "[[0,0],[1,0],[1,1]]").unwrap();
        assert_eq!(read_curve(&json).unwrap().points.len(), 3);
        assert_eq!(read_curve(&json).unwrap().units, None);
        let svg = dir.join("a.svg");
        std::fs::write(&svg, "<svg><path d=\"M0 0 L10 0 L10 10\"/></svg>").unwrap();
        let curve = read_curve(&svg).unwrap();
        assert_eq!(curve.points.len(), crate::svg::SVG_SAMPLES);
        assert_eq!(curve.units, None);
        // A document in mm, and a shape picked by id (a rect 10 user units = 5 mm wide).
        let mm = dir.join("mm.svg");
        std::fs::write(
            &mm,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="50mm" height="20mm" viewBox="0 0 100 40">
                 <path d="M0 0 L100 0 L100 40"/><rect id="r" x="10" y="10" width="10" height="4"/>
               </svg>"#,
        )
        .unwrap();
        let curve = read_curve(&mm).unwrap();
        assert_eq!(curve.units.as_deref(), Some("mm"));
        let last = curve.points[curve.points.len() - 1];
        assert!(
            (last[0] - 50.0).abs() < 1e-4 && (last[1] + 20.0).abs() < 1e-4,
            "{last:?}"
        );
        let options = ReadOptions {
            svg_path_id: Some("r".into()),
        };
        let rect = read_curve_with(&mm, &options).unwrap();
        let width = rect.points.iter().map(|p| p[0]).fold(f64::MIN, f64::max)
            - rect.points.iter().map(|p| p[0]).fold(f64::MAX, f64::min);
        assert!((width - 5.0).abs() < 1e-4, "{width}");
        assert_eq!(rect.units.as_deref(), Some("mm"));
        let options = ReadOptions {
            svg_path_id: Some("nope".into()),
        };
        assert!(matches!(
            read_curve_with(&mm, &options).unwrap_err(),
            Error::SvgIdNotFound { .. }
        ));
        // Other formats have no ids: the option is ignored.
        assert_eq!(read_curve_with(&csv, &options).unwrap().points.len(), 3);
        assert!(matches!(
            read_curve(dir.join("a.xyz")).unwrap_err(),
            Error::UnsupportedExtension { .. }
        ));
        assert!(matches!(
            read_curve(dir.join("missing.csv")).unwrap_err(),
            Error::Io { .. }
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
