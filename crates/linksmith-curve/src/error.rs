//! The crate's one error type.
//!
//! Every message names where the problem is (file, line, column, or position in SVG path
//! data) and the offending value, so a user can fix their input without guessing.

use std::path::PathBuf;

/// Result with this crate's [`Error`] as the default error type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong reading, preprocessing or comparing curves.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The file could not be opened or read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The file is larger than [`crate::io::MAX_FILE_BYTES`].
    #[error("{} is {size} bytes, over the limit of {limit} bytes for a curve file", path.display())]
    FileTooLarge {
        /// The file.
        path: PathBuf,
        /// Its size in bytes (for a device or a pipe, the bytes read: one past the limit).
        size: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// The file extension is not one this crate reads.
    #[error(
        "{}: unsupported file extension {extension:?} (expected .csv, .txt, .tsv, .json or .svg)",
        path.display()
    )]
    UnsupportedExtension {
        /// The file.
        path: PathBuf,
        /// The extension found ("" when there is none).
        extension: String,
    },
    /// The input holds no points at all (empty, or only blank lines and comments).
    #[error("{source_name}: no points found (the input is empty or holds only comments)")]
    Empty {
        /// File name or other label of the input.
        source_name: String,
    },
    /// A cell is not a number.
    #[error("{source_name}:{line}:{column}: cannot read {text:?} as a number")]
    NotANumber {
        /// File name or other label of the input.
        source_name: String,
        /// 1-based line.
        line: usize,
        /// 1-based column (characters).
        column: usize,
        /// The cell text (cut to 60 characters).
        text: String,
    },
    /// A cell is a number but NaN or infinite.
    #[error("{source_name}:{line}:{column}: {text:?} is not a finite number")]
    NonFinite {
        /// File name or other label of the input.
        source_name: String,
        /// 1-based line (0 where the format has no lines, e.g. a parsed JSON array).
        line: usize,
        /// 1-based column (or, for JSON, the 1-based point index).
        column: usize,
        /// The offending value as text (cut to 60 characters).
        text: String,
    },
    /// A coordinate so large that distances between points would overflow.
    #[error(
        "{source_name}:{line}:{column}: {value:e} is too large (coordinates must lie within +-{max:e}, or distances overflow); scale the curve down"
    )]
    TooLarge {
        /// File name or other label of the input.
        source_name: String,
        /// 1-based line (for parsed formats without lines, the 1-based point index).
        line: usize,
        /// 1-based column (1 = x, 2 = y where the format has no columns).
        column: usize,
        /// The value.
        value: f64,
        /// The largest magnitude accepted.
        max: f64,
    },
    /// A row has the wrong number of cells.
    #[error(
        "{source_name}:{line}:{column}: expected 2 values (x, y) per row, found {found}: {row:?}"
    )]
    ColumnCount {
        /// File name or other label of the input.
        source_name: String,
        /// 1-based line.
        line: usize,
        /// 1-based column of the first extra cell (or of the row's end when one is missing).
        column: usize,
        /// Number of cells found.
        found: usize,
        /// The row text (cut to 60 characters).
        row: String,
    },
    /// Two separators with nothing between them.
    #[error("{source_name}:{line}:{column}: empty cell in row {row:?}")]
    EmptyCell {
        /// File name or other label of the input.
        source_name: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The row text (cut to 60 characters).
        row: String,
    },
    /// JSON that does not parse.
    #[error("{source_name}:{line}:{column}: invalid JSON: {message}")]
    Json {
        /// File name or other label of the input.
        source_name: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// JSON that parses but is not `[[x, y], ...]` or `{"points": [[x, y], ...]}`.
    #[error("{source_name}: {location}: {message}")]
    JsonShape {
        /// File name or other label of the input.
        source_name: String,
        /// Where in the document, e.g. `points[3][1]`.
        location: String,
        /// What is wrong, with the offending value.
        message: String,
    },
    /// An SVG path command this crate does not implement.
    #[error(
        "{source_name}: unsupported SVG path command {command:?} at character {position} of the path data"
    )]
    UnsupportedSvgCommand {
        /// File name or other label of the input.
        source_name: String,
        /// The command letter.
        command: char,
        /// 1-based character position in the `d` attribute.
        position: usize,
    },
    /// SVG path data that does not follow the grammar.
    #[error("{source_name}: invalid SVG path data at character {position}: {message}")]
    SvgSyntax {
        /// File name or other label of the input.
        source_name: String,
        /// 1-based character position in the `d` attribute.
        position: usize,
        /// What is wrong, with the offending text.
        message: String,
    },
    /// A number written in SVG path data (or in a `points` list) beyond the coordinates
    /// accepted: [`crate::io::MAX_COORDINATE`], or, in a document, what usvg's f32 holds.
    #[error(
        "{source_name}: the number {text} at character {position} of the {attribute} is too large: {reason}"
    )]
    SvgNumberTooLarge {
        /// File name or other label of the input (with the element, in a document).
        source_name: String,
        /// `"path data"` or `"points attribute"`.
        attribute: &'static str,
        /// 1-based character position of the number in the attribute.
        position: usize,
        /// The number as written.
        text: String,
        /// Its value.
        value: f64,
        /// The largest magnitude accepted.
        max: f64,
        /// Why, with the bound.
        reason: &'static str,
    },
    /// A path command whose points (end or control points, relative coordinates added up,
    /// or an arc's bulge) lie beyond the coordinates accepted, though every number written
    /// is within them.
    #[error(
        "{source_name}: the {command:?} command at character {position} of the path data reaches {value:e}: {reason}"
    )]
    SvgPointTooLarge {
        /// File name or other label of the input (with the element, in a document).
        source_name: String,
        /// The command letter (the previous one for an implicitly repeated command).
        command: char,
        /// 1-based character position of the command (or of its repeated coordinates).
        position: usize,
        /// The coordinate reached.
        value: f64,
        /// The largest magnitude accepted.
        max: f64,
        /// Why, with the bound.
        reason: &'static str,
    },
    /// An SVG attribute, other than path data, that would make usvg pass the shape over
    /// silently (a `points` list cut short, a transform that overflows or scales to nothing).
    #[error("{source_name}: invalid {attribute} attribute {value:?}: {message}")]
    SvgAttribute {
        /// File name or other label of the input, with the element.
        source_name: String,
        /// The attribute's name.
        attribute: String,
        /// Its value (cut to 60 characters).
        value: String,
        /// What is wrong, with the position where there is one.
        message: String,
    },
    /// Path data or shapes with more segments than a curve is read from.
    #[error(
        "{source_name}: the drawing has {segments} segments, over the limit of {max}; simplify it"
    )]
    TooManySegments {
        /// File name or other label of the input.
        source_name: String,
        /// Segments found (counted up to the first past the limit).
        segments: usize,
        /// The limit, [`crate::svg::MAX_SEGMENTS`].
        max: usize,
    },
    /// An SVG document that draws no shape (no path, rect, circle, ellipse, line, polyline
    /// or polygon that usvg renders).
    #[error(
        "{source_name}: no shape found (path, rect, circle, ellipse, line, polyline or polygon)"
    )]
    SvgNoPath {
        /// File name or other label of the input.
        source_name: String,
    },
    /// An SVG document that cannot be read: malformed XML, or a document usvg refuses (such
    /// as a zero width).
    #[error("{source_name}: cannot read the SVG document: {message}")]
    SvgDocument {
        /// File name or other label of the input.
        source_name: String,
        /// The parser's reason.
        message: String,
    },
    /// No drawn shape or group has the requested id.
    #[error(
        "{source_name}: no SVG element with id {id:?} (ids present: {})",
        id_list(ids)
    )]
    SvgIdNotFound {
        /// File name or other label of the input.
        source_name: String,
        /// The id asked for.
        id: String,
        /// Ids of the shapes and groups that can be picked, in document order.
        ids: Vec<String>,
    },
    /// The element with the requested id exists but draws no shape (text, an image, a
    /// gradient, something inside `<defs>` or under `display="none"`, an empty group).
    #[error(
        "{source_name}: the SVG element with id {id:?} (<{element}>) draws no shape to read as a curve (ids that do: {})",
        id_list(ids)
    )]
    SvgIdNotDrawn {
        /// File name or other label of the input.
        source_name: String,
        /// The id asked for.
        id: String,
        /// The element's tag name.
        element: String,
        /// Ids of the shapes and groups that can be picked, in document order.
        ids: Vec<String>,
    },
    /// Fewer than three distinct points.
    #[error(
        "{source_name}: a curve needs at least 3 distinct points, found {distinct} (of {total} points)"
    )]
    TooFewPoints {
        /// File name or other label of the input.
        source_name: String,
        /// Distinct points found.
        distinct: usize,
        /// All points found.
        total: usize,
    },
    /// The points span less than [`crate::io::MIN_EXTENT`].
    #[error(
        "{source_name}: the curve spans only {extent:e} (it must span at least {min:e}, or squared distances underflow); scale the curve up"
    )]
    TooSmall {
        /// File name or other label of the input.
        source_name: String,
        /// The larger side of the points' bounding box.
        extent: f64,
        /// The smallest extent accepted.
        min: f64,
    },
    /// All points coincide: the curve has zero arc length.
    #[error("{source_name}: the curve has zero length (all {total} points are at ({x}, {y}))")]
    ZeroLength {
        /// File name or other label of the input.
        source_name: String,
        /// Number of points.
        total: usize,
        /// The common x.
        x: f64,
        /// The common y.
        y: f64,
    },
    /// Two curves that must have the same number of points do not.
    #[error("curves must have the same number of points for {operation}: {left} vs {right}")]
    LengthMismatch {
        /// What needed equal counts.
        operation: &'static str,
        /// Points in the first curve.
        left: usize,
        /// Points in the second curve.
        right: usize,
    },
    /// An argument out of its documented range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidArgument {
        /// The argument.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// The accepted range.
        reason: &'static str,
    },
}

/// The ids in an error message: the first 20, comma separated, then how many more (a
/// generated drawing can hold thousands).
fn id_list(ids: &[String]) -> String {
    const SHOWN: usize = 20;
    if ids.is_empty() {
        return "none".into();
    }
    let mut text = ids[..ids.len().min(SHOWN)].join(", ");
    if ids.len() > SHOWN {
        text.push_str(&format!(" and {} more", ids.len() - SHOWN));
    }
    text
}
