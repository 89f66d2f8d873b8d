//! Fuzz-style property tests of the curve readers: CSV, JSON, SVG documents, bare SVG path
//! data and the entry that picks one by file extension.
//!
//! Whatever the input, a reader returns. Either a curve of at least 3 distinct points, all
//! finite and within +-1e100 ([`MAX_COORDINATE`]), or an error with a message that names the
//! line and column, the character or the element where the reader knows it. Three kinds of
//! input: arbitrary bytes and strings; valid inputs mutated (characters deleted, duplicated
//! or inserted, numbers replaced by huge, tiny, signed-zero, NaN, infinite or very long ones,
//! empty cells, extra columns, CRLF line ends, a byte order mark); and large or deeply nested
//! documents, which must return in bounded time without overflowing the stack.
//!
//! The plain `#[test]`s at the end are regressions for what these properties found.
//!
//! `FUZZ_CASES=20000 cargo test -p linksmith-curve --test fuzz_parsers` runs each property
//! on that many cases instead (a longer hunt than the default, sized for a debug build).

use std::time::{Duration, Instant};

use linksmith_curve::Error;
use linksmith_curve::io::{MAX_COORDINATE, parse_csv, parse_json, read_curve};
use linksmith_curve::svg::{
    SVG_SAMPLES, SvgOptions, parse_svg, parse_svg_path_data, parse_svg_with,
};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

type Curve = Vec<[f64; 2]>;
type Outcome = linksmith_curve::Result<Curve>;

// ---------------------------------------------------------------------------------------
// What every outcome must satisfy.

/// An `Ok` curve: at least 3 distinct points, all finite and within the documented bound.
/// An error: a message that is not empty and names a position consistent with the input.
fn check_outcome(outcome: &Outcome, input: &str) -> Result<(), TestCaseError> {
    match outcome {
        Ok(points) => {
            prop_assert!(points.len() >= 3, "Ok with {} points", points.len());
            for p in points {
                for v in p {
                    prop_assert!(v.is_finite(), "Ok curve with a non-finite coordinate {}", v);
                    prop_assert!(
                        v.abs() <= MAX_COORDINATE,
                        "Ok curve with coordinate {:e}, beyond +-1e100",
                        v
                    );
                }
            }
            let mut distinct: Vec<(u64, u64)> = points
                .iter()
                .map(|p| ((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits()))
                .collect();
            distinct.sort_unstable();
            distinct.dedup();
            prop_assert!(
                distinct.len() >= 3,
                "Ok with {} distinct points",
                distinct.len()
            );
        }
        Err(error) => check_error(error, input)?,
    }
    Ok(())
}

/// A non-empty message, and, for errors that carry one, a position within the input that
/// the message names.
fn check_error(error: &Error, input: &str) -> Result<(), TestCaseError> {
    let message = error.to_string();
    prop_assert!(!message.trim().is_empty(), "empty message for {:?}", error);
    // `str::lines` and the readers agree on line numbers; one more line for "at the end".
    let lines = input.lines().count().max(1) + 1;
    let chars = input.chars().count() + 1;
    match error {
        Error::NotANumber { line, column, .. }
        | Error::EmptyCell { line, column, .. }
        | Error::ColumnCount { line, column, .. } => {
            prop_assert!(
                (1..=lines).contains(line),
                "line {} of {}: {}",
                line,
                lines,
                message
            );
            prop_assert!(*column >= 1, "{}", message);
            prop_assert!(
                message.contains(&format!(":{line}:{column}:")),
                "{}",
                message
            );
        }
        Error::NonFinite { line, column, .. } | Error::TooLarge { line, column, .. } => {
            prop_assert!(*line >= 1 && *column >= 1, "{}", message);
            prop_assert!(
                message.contains(&format!(":{line}:{column}:")),
                "{}",
                message
            );
        }
        Error::Json { line, column, .. } => {
            prop_assert!(
                (1..=lines).contains(line),
                "line {} of {}: {}",
                line,
                lines,
                message
            );
            prop_assert!(
                message.contains(&format!(":{line}:{column}:")),
                "{}",
                message
            );
        }
        Error::JsonShape { location, .. } => {
            prop_assert!(!location.is_empty(), "{}", message);
        }
        Error::SvgSyntax { position, .. }
        | Error::UnsupportedSvgCommand { position, .. }
        | Error::SvgNumberTooLarge { position, .. }
        | Error::SvgPointTooLarge { position, .. } => {
            // In a document the position is within an attribute, so within the document too.
            prop_assert!(
                (1..=chars).contains(position),
                "position {}: {}",
                position,
                message
            );
            prop_assert!(
                message.contains(&format!("character {position}")),
                "{}",
                message
            );
        }
        _ => {}
    }
    Ok(())
}

/// For errors inside one element of an SVG document: the element is named.
fn check_svg_error_names_element(outcome: &Outcome) -> Result<(), TestCaseError> {
    if let Err(
        error @ (Error::SvgSyntax { source_name, .. }
        | Error::UnsupportedSvgCommand { source_name, .. }
        | Error::SvgNumberTooLarge { source_name, .. }
        | Error::SvgPointTooLarge { source_name, .. }
        | Error::SvgAttribute { source_name, .. }),
    ) = outcome
    {
        prop_assert!(
            source_name.contains('<') && source_name.contains('>'),
            "no element named: {}",
            error
        );
    }
    Ok(())
}

fn svg(text: &str) -> Outcome {
    parse_svg(text, "t.svg")
}

// ---------------------------------------------------------------------------------------
// Mutations of valid inputs.

/// Numbers that break readers: huge, at and past the bound, beyond f32 and f64, tiny and
/// subnormal, signed zeros, NaN and infinities in their spellings, very long, malformed.
const ODD_NUMBERS: &[&str] = &[
    "1e300",
    "-1e300",
    "1e100",
    "-1e100",
    "1.0000000000000002e100",
    "1e101",
    "1e39",
    "-3.5e38",
    "3.4e38",
    "1e400",
    "-1e400",
    "1e-320",
    "4.9e-324",
    "1e-400",
    "-0",
    "-0.0",
    "0",
    "+0",
    "NaN",
    "nan",
    "-NaN",
    "inf",
    "-inf",
    "Infinity",
    "123456789012345678901234567890123456789012345678901234567890",
    "0.000000000000000000000000000000000000000000000000000000000001",
    "99999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999",
    "",
    " ",
    "1e",
    "1e+",
    ".",
    "-",
    "+.5",
    "5.",
    "1.2.3",
    "0x10",
    "1_000",
    "1,5",
    "１",
    "٣",
    "18446744073709551616",
    "-9223372036854775809",
];

/// Text inserted at random places: separators, line ends, a byte order mark, comment and
/// quote characters, brackets, markup, path commands, non-ASCII.
const INSERTS: &[&str] = &[
    ",",
    ";",
    "\t",
    " ",
    "\n",
    "\r\n",
    "\r",
    "\u{feff}",
    "#",
    "\"",
    "'",
    "[",
    "]",
    "{",
    "}",
    "<",
    ">",
    "/",
    "=",
    "é",
    "\u{200b}",
    "\u{a0}",
    "\u{2028}",
    "😀",
    "\0",
    "M",
    "Z",
    "z",
    "C",
    "A",
    "L",
    "l",
    "h",
    "e",
    "E",
    "-",
    "+",
    ".",
    "1 2",
    ",,",
    ",5",
    "<g>",
    "</g>",
    "<!--",
    "-->",
    "&amp;",
    "&nope;",
    "]]>",
    "x,y\n",
    "null",
    "true",
    "[0,0]",
    ",[1,2,3]",
    " transform=\"scale(0)\"",
    " transform=\"scale(1e39)\"",
    " display=\"none\"",
];

/// One random edit; the `usize`s pick a place (modulo the length), `&str` a replacement.
#[derive(Clone, Debug)]
enum Edit {
    Delete(usize, usize),
    Duplicate(usize, usize),
    Insert(usize, &'static str),
    ReplaceNumber(usize, &'static str),
    ReplaceAllNumbers(&'static str),
    ExtraColumn(usize),
    EmptyField(usize),
    Crlf,
    Bom,
}

fn edit() -> impl Strategy<Value = Edit> {
    let pick = any::<usize>();
    prop_oneof![
        2 => (pick, 1..8usize).prop_map(|(at, n)| Edit::Delete(at, n)),
        1 => (pick, 1..12usize).prop_map(|(at, n)| Edit::Duplicate(at, n)),
        3 => (pick, prop::sample::select(INSERTS)).prop_map(|(at, s)| Edit::Insert(at, s)),
        5 => (pick, prop::sample::select(ODD_NUMBERS)).prop_map(|(k, s)| Edit::ReplaceNumber(k, s)),
        1 => prop::sample::select(ODD_NUMBERS).prop_map(Edit::ReplaceAllNumbers),
        1 => pick.prop_map(Edit::ExtraColumn),
        1 => pick.prop_map(Edit::EmptyField),
        1 => Just(Edit::Crlf),
        1 => Just(Edit::Bom),
    ]
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(edit(), 1..6)
}

/// Byte ranges of the numbers in `text` (`-1.5e3`, `.5`, `7`).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut k = 0;
    while k < b.len() {
        let start = k;
        let mut j = k;
        if j < b.len() && matches!(b[j], b'+' | b'-') {
            j += 1;
        }
        let digits_start = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        if j < b.len() && b[j] == b'.' {
            j += 1;
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
        }
        let has_digits = b[digits_start..j].iter().any(u8::is_ascii_digit);
        if has_digits {
            if j < b.len() && matches!(b[j], b'e' | b'E') {
                let mut e = j + 1;
                if e < b.len() && matches!(b[e], b'+' | b'-') {
                    e += 1;
                }
                let exp = e;
                while e < b.len() && b[e].is_ascii_digit() {
                    e += 1;
                }
                if e > exp {
                    j = e;
                }
            }
            spans.push((start, j));
            k = j;
        } else {
            k = start + 1;
        }
    }
    spans
}

/// Character boundaries of `text`, the end included.
fn boundaries(text: &str) -> Vec<usize> {
    text.char_indices()
        .map(|(i, _)| i)
        .chain(std::iter::once(text.len()))
        .collect()
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut text = text.to_string();
    for edit in edits {
        let cuts = boundaries(&text);
        let at = |k: usize| cuts[k % cuts.len()];
        match edit {
            Edit::Delete(k, n) => {
                let start = k % cuts.len();
                let end = (start + n).min(cuts.len() - 1);
                text.replace_range(cuts[start]..cuts[end], "");
            }
            Edit::Duplicate(k, n) => {
                let start = k % cuts.len();
                let end = (start + n).min(cuts.len() - 1);
                let copy = text[cuts[start]..cuts[end]].to_string();
                text.insert_str(cuts[end], &copy);
            }
            Edit::Insert(k, s) => text.insert_str(at(*k), s),
            Edit::ReplaceNumber(k, s) => {
                let spans = number_spans(&text);
                if !spans.is_empty() {
                    let (a, b) = spans[k % spans.len()];
                    text.replace_range(a..b, s);
                }
            }
            Edit::ReplaceAllNumbers(s) => {
                for (a, b) in number_spans(&text).into_iter().rev() {
                    text.replace_range(a..b, s);
                }
            }
            Edit::ExtraColumn(k) => {
                let ends: Vec<usize> = text.match_indices('\n').map(|(i, _)| i).collect();
                let end = if ends.is_empty() {
                    text.len()
                } else {
                    ends[k % ends.len()]
                };
                text.insert_str(end, ",5");
            }
            Edit::EmptyField(k) => {
                let spans = number_spans(&text);
                if !spans.is_empty() {
                    let (a, b) = spans[k % spans.len()];
                    text.replace_range(a..b, "");
                }
            }
            Edit::Crlf => text = text.replace("\r\n", "\n").replace('\n', "\r\n"),
            Edit::Bom => text.insert(0, '\u{feff}'),
        }
    }
    text
}

const CSV_SEEDS: &[&str] = &[
    "x,y\n0,0\n1,0\n1,1\n0,1\n",
    "# a square\n0;0\n1.5\t0\n1.5 1.5   # corner\n\n0 , 1.5\n",
    "X (mm),Y (mm)\r\n-1e-3,2e2\r\n3,4\r\n5,-6\r\n",
    "0 0\n10 0\n10 10\n",
];

const JSON_SEEDS: &[&str] = &[
    "[[0,0],[1,0],[1,1],[0,1]]",
    "{\"points\": [[0, 0], [1.5, 0], [1, 1e-3], [-2, 3]], \"name\": \"square\"}",
    "[\n  [0.0, -0.0],\n  [10, 0],\n  [10, 10]\n]\n",
];

const PATH_SEEDS: &[&str] = &[
    "M 0 0 C 10 0 10 10 0 10 S -10 0 0 0 Z",
    "m0,0 l10,0 a5 5 0 0 1 0 10 h-10 v-10 z",
    "M0 0 Q5 10 10 0 T20 0 L20 5",
    "M-5-5L5.5.5 5,-5a2,3 30 1,0 -10,0",
];

const SVG_SEEDS: &[&str] = &[
    r#"<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="50mm" viewBox="0 0 200 100"><rect width="200" height="100" fill="white"/><g transform="translate(10 20) rotate(30)"><path transform="scale(2)" d="M 0 0 C 10 0 10 10 0 10 S -10 0 0 0 Z"/></g></svg>"#,
    r#"<svg xmlns="http://www.w3.org/2000/svg"><polyline points="0,0 10,0 10,10 20,10" transform="matrix(1 0 0.5 1 3 4)"/></svg>"#,
    r#"<?xml version="1.0"?><svg xmlns="http://www.w3.org/2000/svg" viewBox="-10 -10 40 40"><g transform="skewX(10)"><circle cx="5" cy="5" r="4"/></g><path id="p" d="m0,0 l10,0 a5 5 0 0 1 0 10 h-10 v-10 z"/></svg>"#,
    r#"<svg xmlns="http://www.w3.org/2000/svg"><polygon points="0 0 4 0 4 3"/><ellipse cx="1" cy="2" rx="3" ry="1"/><line x1="0" y1="0" x2="5" y2="5"/></svg>"#,
];

/// Rows with content: not blank once the comment and a byte order mark are removed.
fn content_rows(text: &str) -> usize {
    text.lines()
        .map(|line| line.split('#').next().unwrap_or(""))
        .map(|row| row.trim_start_matches('\u{feff}'))
        .filter(|row| !row.trim().is_empty())
        .count()
}

// ---------------------------------------------------------------------------------------
// The properties.

/// `default` cases, or `FUZZ_CASES` from the environment.
fn cases(default: u32) -> ProptestConfig {
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        // Failures are kept as the plain regression tests below, not in a file.
        failure_persistence: None,
        ..ProptestConfig::with_cases(cases)
    }
}

proptest! {
    #![proptest_config(cases(384))]

    /// Arbitrary bytes (read as a file would be: lossy UTF-8) into every reader.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        check_outcome(&parse_csv(&text, "t.csv"), &text)?;
        check_outcome(&parse_json(&text, "t.json"), &text)?;
        check_outcome(&svg(&text), &text)?;
        check_outcome(&parse_svg_path_data(&text), &text)?;
    }

    /// Strings over the characters the readers care about, so that they get past the first
    /// character more often than random bytes do.
    #[test]
    fn arbitrary_strings_never_panic(
        text in "[-+0-9eE.,; \t\r\n#xyMmLlHhVvCcSsQqTtAaZz\\[\\]{}\"<>/=:!?é\u{feff}]{0,200}"
    ) {
        check_outcome(&parse_csv(&text, "t.csv"), &text)?;
        check_outcome(&parse_json(&text, "t.json"), &text)?;
        check_outcome(&parse_svg_path_data(&text), &text)?;
        let document = format!(r#"<svg xmlns="http://www.w3.org/2000/svg"><path d="{}"/></svg>"#,
            text.replace('&', "&amp;").replace('<', "&lt;").replace('"', "&quot;"));
        let outcome = svg(&document);
        check_outcome(&outcome, &document)?;
        check_svg_error_names_element(&outcome)?;
        check_outcome(&svg(&text), &text)?;
    }

    /// Any Unicode at all.
    #[test]
    fn any_unicode_never_panics(text in any::<String>()) {
        check_outcome(&parse_csv(&text, "t.csv"), &text)?;
        check_outcome(&parse_json(&text, "t.json"), &text)?;
        check_outcome(&svg(&text), &text)?;
        check_outcome(&parse_svg_path_data(&text), &text)?;
    }

    /// Valid CSV, mutated. An `Ok` keeps every row with content (at most a header dropped).
    #[test]
    fn mutated_csv(seed in prop::sample::select(CSV_SEEDS), edits in edits()) {
        let text = apply(seed, &edits);
        let outcome = parse_csv(&text, "t.csv");
        check_outcome(&outcome, &text)?;
        if let Ok(points) = &outcome {
            let rows = content_rows(&text);
            prop_assert!(
                points.len() == rows || points.len() + 1 == rows,
                "{} points from {} rows of {:?}", points.len(), rows, text
            );
        }
    }

    /// Valid JSON, mutated. An `Ok` holds one point per pair of the array.
    #[test]
    fn mutated_json(seed in prop::sample::select(JSON_SEEDS), edits in edits()) {
        let text = apply(seed, &edits);
        let outcome = parse_json(&text, "t.json");
        check_outcome(&outcome, &text)?;
        if let Ok(points) = &outcome {
            let value: serde_json::Value =
                serde_json::from_str(text.trim_start_matches('\u{feff}')).unwrap();
            let array = value.as_array().or_else(|| value["points"].as_array()).unwrap();
            prop_assert_eq!(points.len(), array.len());
        }
    }

    /// Valid path data, mutated, bare and inside a document. When both read, they trace
    /// the same curve, compared by bounding box: usvg keeps f32 and draws arcs as cubics
    /// within 0.1 user units.
    #[test]
    fn mutated_path_data(seed in prop::sample::select(PATH_SEEDS), edits in edits()) {
        let d = apply(seed, &edits);
        let bare = parse_svg_path_data(&d);
        check_outcome(&bare, &d)?;
        let escaped = d.replace('&', "&amp;").replace('<', "&lt;").replace('"', "&quot;");
        let document = format!(r#"<svg xmlns="http://www.w3.org/2000/svg"><path d="{escaped}"/></svg>"#);
        let in_document = svg(&document);
        check_outcome(&in_document, &document)?;
        check_svg_error_names_element(&in_document)?;
        if let (Ok(a), Ok(b)) = (&bare, &in_document) {
            let (box_a, box_b) = (bounds(a), bounds(b));
            let extent = box_a.iter().chain(&box_b).fold(1e-30f64, |m, v| m.max(v.abs()));
            for (x, y) in box_a.iter().zip(&box_b) {
                prop_assert!(
                    (x - y).abs() <= 0.1 + 2e-3 * extent,
                    "{:?}: bare {:?}, in a document {:?}", d, box_a, box_b
                );
            }
        }
    }

    /// Valid documents, mutated anywhere (most mutations break the XML: errors).
    #[test]
    fn mutated_svg_documents(seed in prop::sample::select(SVG_SEEDS), edits in edits()) {
        let text = apply(seed, &edits);
        for id in [None, Some("p")] {
            let options = SvgOptions { path_id: id.map(str::to_string) };
            let outcome = parse_svg_with(&text, "t.svg", &options).map(|c| c.points);
            check_outcome(&outcome, &text)?;
            check_svg_error_names_element(&outcome)?;
            if let Ok(points) = &outcome {
                prop_assert_eq!(points.len(), SVG_SAMPLES);
            }
        }
    }

    /// A background `<rect>` ahead of a `<path>` whose numbers (data and transforms) are
    /// replaced: the path is read, or there is an error. Never the rectangle instead (usvg
    /// passes over shapes with coordinates beyond f32 or a transform that overflows or
    /// scales to nothing, and the rectangle was read without a word).
    #[test]
    fn broken_path_is_never_replaced_by_another_shape(
        replacements in prop::collection::vec(
            (any::<usize>(), prop::sample::select(ODD_NUMBERS)), 1..4)
    ) {
        let body = r#"<g transform="translate(10 20) rotate(30)"><path transform="scale(2)" d="M 0 0 C 10 0 10 10 0 10 S -10 0 0 0 Z"/></g>"#;
        let edits: Vec<Edit> = replacements
            .iter()
            .map(|&(k, s)| Edit::ReplaceNumber(k, s))
            .collect();
        let body = apply(body, &edits);
        let rect = r#"<rect width="500" height="400" fill="white"/>"#;
        let text = format!(r#"<svg xmlns="http://www.w3.org/2000/svg">{rect}{body}</svg>"#);
        let outcome = svg(&text);
        check_outcome(&outcome, &text)?;
        check_svg_error_names_element(&outcome)?;
        if let Ok(points) = &outcome {
            let rect_only = svg(&format!(r#"<svg xmlns="http://www.w3.org/2000/svg">{rect}</svg>"#)).unwrap();
            prop_assert!(points != &rect_only, "the background rect was read: {}", text);
        }
    }
}

proptest! {
    // Each case writes and reads a file.
    #![proptest_config(cases(128))]

    /// The entry that picks the reader by extension, on arbitrary and mutated contents.
    #[test]
    fn read_curve_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..300),
        seed in prop::sample::select(vec![CSV_SEEDS[0], JSON_SEEDS[0], SVG_SEEDS[0], ""]),
        edits in edits(),
        extension in prop::sample::select(&["csv", "TXT", "tsv", "json", "Json", "svg", "SVG", "xyz", ""][..]),
        mutate_seed in any::<bool>(),
    ) {
        let contents = if mutate_seed { apply(seed, &edits).into_bytes() } else { bytes };
        let dir = std::env::temp_dir().join(format!("linksmith-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let name = if extension.is_empty() { "curve".to_string() } else { format!("curve.{extension}") };
        let path = dir.join(name);
        std::fs::write(&path, &contents).unwrap();
        let outcome = read_curve(&path).map(|c| c.points);
        let text = String::from_utf8_lossy(&contents).into_owned();
        std::fs::remove_file(&path).unwrap();
        let _ = std::fs::remove_dir(&dir);
        check_outcome(&outcome, &text)?;
    }
}

/// `[min x, min y, max x, max y]`.
fn bounds(points: &[[f64; 2]]) -> [f64; 4] {
    points.iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

// ---------------------------------------------------------------------------------------
// Bounded time and stack.

/// Runs `f`, failing when it took longer than `limit` (generous: debug builds, a loaded
/// machine).
fn timed<T>(what: &str, limit: Duration, f: impl FnOnce() -> T) -> T {
    let start = Instant::now();
    let value = f();
    let elapsed = start.elapsed();
    assert!(elapsed < limit, "{what} took {elapsed:?}");
    value
}

fn circle_points(n: usize) -> impl Iterator<Item = [f64; 2]> {
    (0..n).map(move |k| {
        let t = k as f64 / n as f64 * std::f64::consts::TAU;
        [t.cos(), t.sin()]
    })
}

#[test]
fn large_inputs_return_in_bounded_time() {
    let limit = Duration::from_secs(10);
    let n = 200_000;
    let csv: String = circle_points(n)
        .map(|[x, y]| format!("{x},{y}\n"))
        .collect();
    let points = timed("200k-point CSV", limit, || parse_csv(&csv, "big.csv")).unwrap();
    assert_eq!(points.len(), n);
    let json = format!(
        "[{}]",
        circle_points(n)
            .map(|[x, y]| format!("[{x},{y}]"))
            .collect::<Vec<_>>()
            .join(",")
    );
    let points = timed("200k-point JSON", limit, || parse_json(&json, "big.json")).unwrap();
    assert_eq!(points.len(), n);
    let list: String = circle_points(n).map(|[x, y]| format!("{x},{y} ")).collect();
    let polyline = format!(r#"<svg><polyline points="{list}"/></svg>"#);
    let points = timed("200k-point polyline", limit, || svg(&polyline)).unwrap();
    assert_eq!(points.len(), SVG_SAMPLES);
    let d = format!("M{list}");
    timed("200k-point path data", limit, || parse_svg_path_data(&d)).unwrap();
    let document = format!(r#"<svg><path d="{d}"/></svg>"#);
    timed("200k-point <path>", limit, || svg(&document)).unwrap();
}

/// A path of very many tiny curves: sampled within a bounded number of points (64 per
/// curve made 300k curves 19M points, 300 MB per pass; a 64 MiB file of them, gigabytes).
#[test]
fn many_curved_segments_stay_bounded() {
    let limit = Duration::from_secs(10);
    let d = format!("M0 0{}", "c1,1,2,1,3,0".repeat(300_000));
    let points = timed("300k cubics in path data", limit, || {
        parse_svg_path_data(&d)
    })
    .unwrap();
    assert_eq!(points.len(), SVG_SAMPLES);
    let last = points[SVG_SAMPLES - 1];
    assert!(
        (last[0] - 900_000.0).abs() < 1e-6 && last[1].abs() < 1e-9,
        "{last:?}"
    );
    let document = format!(r#"<svg><path d="{d}"/></svg>"#);
    let in_document = timed("300k cubics in a <path>", limit, || svg(&document)).unwrap();
    assert_eq!(in_document.len(), SVG_SAMPLES);
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let limit = Duration::from_secs(10);
    let nested = |depth: usize| {
        format!(
            "<svg>{}<path d='M0 0 L1 0 L1 1'/>{}</svg>",
            r#"<g transform="translate(1 0)">"#.repeat(depth),
            "</g>".repeat(depth)
        )
    };
    let curve = timed("1000 nested groups", limit, || svg(&nested(1000))).unwrap();
    assert!((curve[0][0] - 1000.0).abs() < 1e-9, "{:?}", curve[0]);
    for depth in [1030, 20_000] {
        let e = timed("deeper nesting", limit, || svg(&nested(depth))).unwrap_err();
        assert!(matches!(e, Error::SvgDocument { .. }), "{e}");
    }
    // Unclosed groups, nested <svg>s, and a <use> chain.
    let unclosed = format!("<svg>{}", "<g>".repeat(50_000));
    assert!(timed("unclosed groups", limit, || svg(&unclosed)).is_err());
    let svgs = format!(
        "<svg>{}<path d='M0 0 L1 0 L1 1'/>{}</svg>",
        "<svg x='1'>".repeat(500),
        "</svg>".repeat(500)
    );
    check_outcome(&timed("nested <svg>s", limit, || svg(&svgs)), &svgs).unwrap();
    let mut chain = String::from(
        r#"<svg xmlns="http://www.w3.org/2000/svg"><defs><path id="u0" d="M0 0 L1 0 L1 1"/>"#,
    );
    for k in 1..300 {
        chain.push_str(&format!(
            r##"<g id="u{k}"><use href="#u{}" x="1"/></g>"##,
            k - 1
        ));
    }
    chain.push_str(r##"</defs><use href="#u299"/></svg>"##);
    let curve = timed("a chain of 300 <use>", limit, || svg(&chain)).unwrap();
    assert!((curve[0][0] - 299.0).abs() < 1e-3, "{:?}", curve[0]);
    // JSON nested far deeper than serde_json's recursion limit.
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let e = timed("deep JSON", limit, || parse_json(&deep, "deep.json")).unwrap_err();
    assert!(matches!(e, Error::Json { .. }), "{e}");
}

/// `<use>` copies of copies: 10^k shapes from a few lines. usvg stops at a million nodes;
/// below that, all of them are read when asked for.
#[test]
fn use_bombs_are_bounded() {
    let limit = Duration::from_secs(10);
    let bomb = |levels: usize| {
        let mut s = String::from(
            r#"<svg xmlns="http://www.w3.org/2000/svg"><defs><path id="g0" d="M0 0 L1 0 L1 1"/>"#,
        );
        for l in 1..=levels {
            s.push_str(&format!("<g id=\"g{l}\">"));
            for _ in 0..10 {
                s.push_str(&format!(r##"<use href="#g{}"/>"##, l - 1));
            }
            s.push_str("</g>");
        }
        s.push_str(&format!(
            r##"</defs><use id="top" href="#g{levels}"/></svg>"##
        ));
        s
    };
    let text = bomb(4);
    let options = SvgOptions {
        path_id: Some("top".into()),
    };
    let curve = timed("10^4 copies", limit, || {
        parse_svg_with(&text, "t.svg", &options)
    })
    .unwrap();
    assert_eq!(curve.points.len(), SVG_SAMPLES);
    // usvg stops at a million nodes; this is refused before, by the count of what it
    // would draw (3e9 segments).
    let e = timed("10^9 copies", limit, || svg(&bomb(9))).unwrap_err();
    assert!(
        e.to_string()
            .contains("usvg would draw about 3.000e9 segments"),
        "{e}"
    );
    let e = timed("10^6 copies", limit, || svg(&bomb(6))).unwrap_err();
    assert!(matches!(e, Error::SvgDocument { .. }), "{e}");
}

/// Was: minutes to hours, and gigabytes, for a few hundred bytes. usvg draws a copy of a
/// path for every `<use>` of it (10^5 copies of 2000 segments here), and would have to.
#[test]
fn use_copies_of_a_heavy_path_are_refused() {
    let limit = Duration::from_secs(10);
    let mut s = String::from(r#"<svg xmlns="http://www.w3.org/2000/svg"><defs>"#);
    s.push_str(&format!(
        r#"<path id="g0" d="M0 0{}"/>"#,
        " l1 1".repeat(2000)
    ));
    for l in 1..=5 {
        s.push_str(&format!("<g id=\"g{l}\">"));
        for _ in 0..10 {
            s.push_str(&format!(r##"<use href="#g{}"/>"##, l - 1));
        }
        s.push_str("</g>");
    }
    s.push_str(r##"</defs><use href="#g5"/></svg>"##);
    let e = timed("10^5 copies of 2000 segments", limit, || svg(&s)).unwrap_err();
    assert!(
        e.to_string()
            .contains("usvg would draw about 2.001e8 segments"),
        "{e}"
    );
}

/// Was: a hang (found by `mutated_path_data`). usvg's path parser turns an arc into
/// `(11 r)^(1/6)` cubic curves, 3e5 for a radius of 1e30, and takes them from the front
/// of a queue one by one: time quadratic in their number.
#[test]
fn arcs_usvg_would_take_forever_on_are_refused() {
    let limit = Duration::from_secs(10);
    let e = timed("an arc of radius 1e30", limit, || {
        svg(r#"<svg><path d="M0 0 L1e20 0 A 1e30 1e30 0 0 1 2e20 0"/></svg>"#)
    })
    .unwrap_err();
    assert!(
        e.to_string().starts_with(
            "t.svg <path> number 1: invalid d attribute \"M0 0 L1e20 0 A 1e30 1e30 0 0 1 2e20 0\": the arc at character 14 has radius 1e30"
        ),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("usvg would draw it as 1.495e5 cubic curves"),
        "{e}"
    );
    // Eccentric: the small radius scaled up to reach the end point, and the large with it.
    let e = timed("an eccentric arc", limit, || {
        svg(r#"<svg><path d="M0 0 A 1e25 1e-4 0 0 1 0 10"/></svg>"#)
    })
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("is over 1e12 times the distance between its ends (1e1)"),
        "{e}"
    );
    // Circles and ellipses: usvg turns them into arcs too.
    for shape in [
        r#"<circle r="1e30"/>"#,
        r#"<ellipse rx="1" ry="1e30in"/>"#,
        r#"<rect width="9" height="9" rx="1e25"/>"#,
    ] {
        let e = timed("a huge circle", limit, || {
            svg(&format!("<svg>{shape}</svg>"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("cubic curves"), "{shape}: {e}");
    }
    // Tiny radii: usvg (kurbo) draws a straight line, browsers the arc or the circle.
    let e = svg(r#"<svg><path id="p" d="M0 0 L10 10 A 1e-6 1e-6 0 0 1 20 0"/></svg>"#).unwrap_err();
    assert!(
        e.to_string().contains("the arc at character 13 has radius 1e-6: usvg draws arcs, circles and ellipses with a radius up to 1e-5 as straight lines"),
        "{e}"
    );
    let e = svg(r#"<svg><circle r="1e-6"/></svg>"#).unwrap_err();
    assert!(
        matches!(&e, Error::SvgAttribute { attribute, .. } if attribute == "r"),
        "{e}"
    );
    // Large but ordinary radii read.
    let curve = svg(r#"<svg><path d="M0 0 A 1e12 1e12 0 0 1 10 0 L 5 5"/></svg>"#).unwrap();
    assert_eq!(curve.len(), SVG_SAMPLES);
    assert!(svg(r#"<svg><circle r="1e15"/></svg>"#).is_ok());
}

#[test]
fn long_numbers_and_lines_return() {
    let limit = Duration::from_secs(10);
    let digits = "1".repeat(100_000);
    let csv = format!("0,0\n{digits},0\n0,1\n");
    let e = timed("a 100k-digit CSV number", limit, || {
        parse_csv(&csv, "t.csv")
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFinite {
                line: 2,
                column: 1,
                ..
            }
        ),
        "{e}"
    );
    // The message cuts the number short (it held all 100k digits).
    assert!(e.to_string().len() < 200, "{e}");
    let small = format!("0.{digits}");
    let csv = format!("0,0\n{small},0\n0,1\n");
    timed("a 100k-digit fraction", limit, || parse_csv(&csv, "t.csv")).unwrap();
    let d = format!("M0 0 L{small} 0 L1 1");
    timed("a 100k-digit path number", limit, || {
        parse_svg_path_data(&d)
    })
    .unwrap();
    let d = format!("M0 0 L{digits} 0 L1 1");
    let e = parse_svg_path_data(&d).unwrap_err();
    assert!(
        matches!(e, Error::SvgNumberTooLarge { position: 7, .. }),
        "{e}"
    );
    // The message cuts the number short.
    assert!(e.to_string().len() < 400, "{e}");
    let line = "0 ".repeat(500_000);
    let e = timed("a 1M-character row", limit, || parse_csv(&line, "t.csv")).unwrap_err();
    assert!(
        matches!(
            e,
            Error::ColumnCount {
                line: 1,
                column: 5,
                ..
            }
        ),
        "{e}"
    );
    // The message cuts the row short (it held the whole row).
    assert!(e.to_string().len() < 200, "{e}");
}

// ---------------------------------------------------------------------------------------
// Regressions: what the properties above found.

fn doc(body: &str) -> String {
    format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg"><rect width="500" height="400" fill="white"/>{body}</svg>"#
    )
}

/// Was: "SVG path data:2:1: 4.542160034179688e298 is too large", a sampled point's value
/// and its index in the polyline as "line" and "column".
#[test]
fn huge_path_number_is_named_with_its_position() {
    let e = parse_svg_path_data("M0 0 C 1e300 0 1 1 2 2").unwrap_err();
    assert_eq!(
        e.to_string(),
        "SVG path data: the number 1e300 at character 8 of the path data is too large: coordinates must lie within +-1e100, or distances overflow; scale the drawing down"
    );
    assert!(matches!(e, Error::SvgNumberTooLarge { position: 8, value, .. } if value == 1e300));
    // In a document: the element too.
    let e = svg(r#"<svg><path id="p" d="M0 0 C 1e300 0 1 1 2 2"/></svg>"#).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("t.svg <path id=\"p\">: the number 1e300 at character 8"),
        "{e}"
    );
    // Past f64 too (was "\"1e400\" is not a finite number"), and negative.
    let e = parse_svg_path_data("M0 0 L-1e400 5 L1 1").unwrap_err();
    assert!(
        e.to_string().contains("the number -1e400 at character 7"),
        "{e}"
    );
    // Numbers at the bound are read.
    assert!(parse_svg_path_data("M0 0 L1e100 0 L1e100 -1e100").is_ok());
}

/// Relative coordinates add up, and arcs bulge: the command is named, not a polyline point.
#[test]
fn points_beyond_the_bound_name_the_command() {
    let e = parse_svg_path_data("m1e100 0 l 1e100 0 l 0 1").unwrap_err();
    assert_eq!(
        e.to_string(),
        "SVG path data: the 'l' command at character 10 of the path data reaches 2e100: coordinates must lie within +-1e100, or distances overflow; scale the drawing down"
    );
    let e = parse_svg_path_data("M0 0 A 1e100 1e100 0 0 1 1e100 1e100").unwrap_err();
    assert!(
        matches!(
            e,
            Error::SvgPointTooLarge {
                command: 'A',
                position: 6,
                ..
            }
        ),
        "{e}"
    );
}

/// Was: the background rect, read without a word (usvg dropped the path, whose
/// coordinates are infinite in f32).
#[test]
fn path_beyond_f32_is_an_error_not_the_next_shape() {
    let e = svg(&doc(r#"<path d="M0 0 L1e39 0 L1e39 1e39"/>"#)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.svg <path> number 1: the number 1e39 at character 7 of the path data is too large: coordinates in an SVG document must lie within +-1.7e38, half the largest f32 (usvg reads them in single precision, and a shape's width must be one too); scale the drawing down"
    );
    // Relative coordinates adding up past it.
    let e = svg(&doc(r#"<path d="m1e38 0 l1e38 0 l0 1"/>"#)).unwrap_err();
    assert!(
        matches!(e, Error::SvgPointTooLarge { command: 'l', .. }),
        "{e}"
    );
    // Each coordinate within f32, but not the width, which usvg needs too (found: the
    // path was dropped and the rect read).
    let e = svg(&doc(
        r#"<path d="M 0 0 C 10 0 3.4e38 10 0 10 S -10 0 0 0 Z"/>"#,
    ))
    .unwrap_err();
    assert!(
        matches!(e, Error::SvgNumberTooLarge { position: 14, .. }),
        "{e}"
    );
    // Within f32 and scaled in f64: read.
    let curve = svg(&doc(
        r#"<path d="M0 0 L1e30 0 L1e30 1e30" transform="scale(1e30)"/>"#,
    ))
    .unwrap();
    assert!(
        curve.iter().any(|p| p[0] > 9e59),
        "{:?}",
        curve[SVG_SAMPLES - 1]
    );
}

/// Was: the rect (or "no shape found" alone): usvg does not draw under a transform that
/// is infinite in f32 or scales to nothing.
#[test]
fn undrawable_transform_is_an_error_not_the_next_shape() {
    for (body, value) in [
        (
            r#"<path d="M0 0 L1 0 L1 1" transform="scale(0)"/>"#,
            "scale(0)",
        ),
        (
            r#"<path d="M0 0 L1 0 L1 1" transform="scale(1e-320)"/>"#,
            "scale(1e-320)",
        ),
        (
            r#"<g transform="matrix(1 0 0 1 1e300 0)"><path d="M0 0 L1 0 L1 1"/></g>"#,
            "matrix(1 0 0 1 1e300 0)",
        ),
        (
            r#"<g id="outer" transform="scale(1e39)"><g><path d="M0 0 L1 0 L1 1"/></g></g>"#,
            "scale(1e39)",
        ),
    ] {
        let e = svg(&doc(body)).unwrap_err();
        assert!(
            matches!(&e, Error::SvgAttribute { attribute, value: v, .. } if attribute == "transform" && v == value),
            "{body}: {e}"
        );
        assert!(
            e.to_string().contains("usvg draws no shape under it"),
            "{e}"
        );
    }
    let e = svg(&doc(
        r#"<g id="outer" transform="scale(0 1)"><path d="M0 0 L1 0 L1 1"/></g>"#,
    ))
    .unwrap_err();
    assert!(e.to_string().starts_with("t.svg <g id=\"outer\">: invalid transform attribute \"scale(0 1)\": it scales to nothing"), "{e}");
    // A transform that does not parse is ignored, by usvg as by browsers.
    let curve = svg(&doc(
        r#"<path d="M0 0 L1 0 L1 1" transform="matrix(NaN 0 0 1 0 0)"/>"#,
    ))
    .unwrap();
    assert_eq!(curve[SVG_SAMPLES - 1], [1.0, -1.0]);
    // A degenerate transform elsewhere, over no shape that could be read, is left alone.
    let curve = svg(&doc(
        r#"<g transform="scale(0)"><text>label</text></g><path d="M0 0 L1 0 L1 1"/>"#,
    ))
    .unwrap();
    assert_eq!(curve[SVG_SAMPLES - 1], [1.0, -1.0]);
    // With an id: only the transforms over that element count.
    let text =
        doc(r#"<path d="M0 0 L1 0 L1 1" transform="scale(0)"/><path id="p" d="M0 0 L2 0 L2 2"/>"#);
    let options = SvgOptions {
        path_id: Some("p".into()),
    };
    let curve = parse_svg_with(&text, "t.svg", &options).unwrap();
    assert_eq!(curve.points[SVG_SAMPLES - 1], [2.0, -2.0]);
}

/// Was: the path drawn up to the arc, without a word. Whitespace between an arc flag and
/// the comma after it is valid SVG, but usvg's parser (svgtypes) stops there.
#[test]
fn path_data_usvg_stops_on_is_an_error() {
    let d = "M-5-5L5.5.5 5,-5a2,3 30 1\t,0 -10,0";
    // The hand parser reads it all, as the specification has it.
    let bare = parse_svg_path_data(d).unwrap();
    assert!(bare.iter().any(|p| p[1] > 11.0), "{:?}", bounds(&bare));
    let e = svg(&format!(r#"<svg><path d="{d}"/></svg>"#)).unwrap_err();
    assert!(
        e.to_string().starts_with("t.svg <path> number 1: invalid SVG path data at character 27: usvg's path parser stops here"),
        "{e}"
    );
    // Two commas in a row in a points list.
    let e = svg(r#"<svg><polyline points="0,0 1,,0 1,1"/></svg>"#).unwrap_err();
    assert!(
        e.to_string()
            .contains("usvg reads only the first 1 of its 3 points"),
        "{e}"
    );
}

/// Was: the bare path data and the same in a document disagreed (found by
/// `mutated_path_data`): a rotation of 1.4e18 degrees, meaningless in f64 (its last digit
/// is 256 degrees), reduced one way here and another in usvg.
#[test]
fn meaningless_arc_rotation_is_an_error() {
    let d = "M-5-5L5.5.5 5,-5a2,3 1446744073709551616 1,0 -10,0";
    let e = parse_svg_path_data(d).unwrap_err();
    assert_eq!(
        e.to_string(),
        "SVG path data: invalid SVG path data at character 22: the arc rotation 1.4467440737095516e18 (degrees) is beyond +-1e9, too large for f64 to keep the angle (usvg and this reader would draw different ellipses); write it within -360..360"
    );
    let e = svg(&format!(r#"<svg><path d="{d}"/></svg>"#)).unwrap_err();
    assert!(matches!(e, Error::SvgSyntax { position: 22, .. }), "{e}");
    // Large but meaningful rotations read, the same both ways.
    let d = "M-5-5L5.5.5 5,-5a2,3 123456789 1,0 -10,0";
    let bare = bounds(&parse_svg_path_data(d).unwrap());
    let in_document = bounds(&svg(&format!(r#"<svg><path d="{d}"/></svg>"#)).unwrap());
    for (a, b) in bare.iter().zip(&in_document) {
        assert!((a - b).abs() < 0.1, "{bare:?} vs {in_document:?}");
    }
}

/// Was: the bare path data read as the whole of a 4e19-wide ellipse (as the specification
/// has it), the same in a document as nothing at all: usvg lost the arc's sweep to
/// rounding (found by `mutated_path_data`; its debug build also tripped an assertion in
/// kurbo on a like case, which became "the SVG parser (usvg) failed").
#[test]
fn arc_far_larger_than_its_chord_is_an_error() {
    let d = "M-5-5L5.5.5 5,-5a18446744073709551616,3 1e-320 1,0 -10,0";
    let e = parse_svg_path_data(d).unwrap_err();
    assert!(
        e.to_string().starts_with("SVG path data: invalid SVG path data at character 17: the arc's radius 1.8446744073709552e19 is over 1e12 times the distance between its ends (1e1)"),
        "{e}"
    );
    let e = svg(&format!(r#"<svg><path d="{d}"/></svg>"#)).unwrap_err();
    assert!(matches!(e, Error::SvgSyntax { position: 17, .. }), "{e}");
    // Ends a rounding apart.
    let e = parse_svg_path_data("M0 0 L5 5 A 1 1 0 0 1 5 5.000000000000001").unwrap_err();
    assert!(e.to_string().contains("over 1e12 times"), "{e}");
    // A flat arc, but not that flat, reads.
    assert!(parse_svg_path_data("M0 0 L5 5 A 1e9 1e9 0 0 1 6 5").is_ok());
}

/// Was: the points before the error (usvg, like browsers, stops there), or the rect when
/// no two were left.
#[test]
fn points_list_cut_short_is_an_error() {
    let e = svg(&doc(r#"<polyline points="0,0 1,0 1,1 NaN 5,5"/>"#)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.svg <polyline> number 1: invalid points attribute \"0,0 1,0 1,1 NaN 5,5\": at character 13: expected a number, found 'N' (usvg would draw the points before it only)"
    );
    let e = svg(&doc(r#"<polygon id="tri" points="0,0 1,0 1,1 2"/>"#)).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("t.svg <polygon id=\"tri\">: invalid points attribute"),
        "{e}"
    );
    assert!(
        e.to_string().contains("odd number of coordinates (7)"),
        "{e}"
    );
    let e = svg(&doc(r#"<polyline points="0,0 1e39,0 1,1"/>"#)).unwrap_err();
    assert!(
        matches!(e, Error::SvgNumberTooLarge { position: 5, .. }),
        "{e}"
    );
    // Valid lists still read.
    let curve = svg(r#"<svg><polyline points=" 0,0 1 0,1,1 "/></svg>"#).unwrap();
    assert_eq!(curve[SVG_SAMPLES - 1], [1.0, -1.0]);
}

/// Was: "t.svg:1:1: \"NaN\" is not a finite number", a point index as line and column.
#[test]
fn outline_overflowing_after_transforms_says_so() {
    let e = svg(r#"<svg viewBox="0 0 1e-30 1e-30" width="1e30" height="1e30"><path d="M0 0 L1 0 L1 1"/></svg>"#)
        .unwrap_err();
    assert!(
        e.to_string().starts_with("t.svg: cannot read the SVG document: the shape's outline becomes NaN (point 1 of its polyline) once its transforms and the page mapping"),
        "{e}"
    );
}

/// Was: `Ok` with 1000 copies of one point. The subnormal coordinates gave 3 distinct
/// points that the resampling rounded into one; squared distances underflow long before.
#[test]
fn vanishingly_small_curves_are_refused() {
    let d = "M 1e-320 1e-320 C 1e-320 1e-320 1e-320 1e-320 1e-320 1e-320 S 1e-320 1e-320 1e-320 1e-320 Z";
    let e = parse_svg_path_data(d).unwrap_err();
    assert!(matches!(e, Error::TooSmall { .. }), "{e}");
    assert!(
        e.to_string().contains("it must span at least 1e-100"),
        "{e}"
    );
    let e = parse_csv("1e-320,0\n2e-320,0\n1e-320,3e-320\n", "t.csv").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("t.csv: the curve spans only 3e-320"),
        "{e}"
    );
    let e = parse_json("[[0,0],[1e-101,0],[0,1e-101]]", "t.json").unwrap_err();
    assert!(matches!(e, Error::TooSmall { .. }), "{e}");
    // Small is fine, and so is small far from the origin.
    assert!(parse_csv("0,0\n1e-90,0\n0,1e-90\n", "t.csv").is_ok());
    assert!(parse_csv("5,5\n5.000001,5\n5,5.000001\n", "t.csv").is_ok());
}

/// Was: a hang, reading `/dev/zero` without end (a device has no size to check first).
#[cfg(unix)]
#[test]
fn endless_file_is_refused() {
    let dir = std::env::temp_dir().join(format!("linksmith-fuzz-zero-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("zero.csv");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let e = timed("/dev/zero as a curve", Duration::from_secs(20), || {
        read_curve(&link)
    })
    .unwrap_err();
    assert!(
        matches!(e, Error::FileTooLarge { size, limit, .. } if size == limit + 1),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Was: an error at line 1, column 1, for a file any editor shows as valid JSON.
#[test]
fn json_with_a_byte_order_mark_reads() {
    let points = parse_json("\u{feff}[[0,0],[1,0],[1,1]]", "t.json").unwrap();
    assert_eq!(points, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
    assert!(matches!(
        parse_json("\u{feff}", "t.json").unwrap_err(),
        Error::Empty { .. }
    ));
}

/// Was: the first row dropped without a word, taken for a header.
#[test]
fn broken_first_row_is_not_a_header() {
    let e = parse_csv("1.0.0,2.0.0\n0,0\n1,0\n1,1\n", "t.csv").unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.csv:1:1: cannot read \"1.0.0\" as a number"
    );
    let e = parse_csv("-.5x,+2y\n0,0\n1,0\n1,1\n", "t.csv").unwrap_err();
    assert!(
        matches!(
            e,
            Error::NotANumber {
                line: 1,
                column: 1,
                ..
            }
        ),
        "{e}"
    );
    // Headers still are.
    for header in ["x,y", "X (mm);Y (mm)", "x1 y1", "-x,+y", ".x,.y"] {
        let text = format!("{header}\n0,0\n1,0\n1,1\n");
        assert_eq!(parse_csv(&text, "t.csv").unwrap().len(), 3, "{header}");
    }
}
