//! SVG documents and SVG path data.
//!
//! **Documents** ([`parse_svg`], [`parse_svg_with`]) are read by [usvg], the parser behind
//! resvg, so they come out as a browser draws them: every `transform` (on groups, shapes,
//! `<use>` and nested `<svg>`) is applied, CSS and `<use>` are resolved, and `<rect>`,
//! `<circle>`, `<ellipse>`, `<line>`, `<polyline>` and `<polygon>` become paths. The curve
//! is the first `<path>` element drawn, or the first other shape in a document without one
//! (a page background `<rect>` ahead of the path, as in LinkSmith's own pictures, is passed
//! over); with [`SvgOptions::path_id`], the element with that id (a `<g>` or `<use>` gives
//! every shape inside it, joined in order). Shapes that are not rendered (under
//! `display="none"`, in `<defs>` unless used) are not found; shapes with no fill and no
//! stroke or `visibility="hidden"` are, since a guide curve needs no ink.
//! Text and images are ignored, and images are never loaded. Path data or a `points` list
//! with an error is an error naming the element and the character (a browser would draw it
//! up to the error: a target cut short would be a silently wrong answer); so is data that
//! usvg's own parser stops on, where its grammar is stricter than the specification's
//! (whitespace between an arc flag and the comma after it). usvg keeps coordinates in f32
//! and passes over, without a word, shapes it cannot hold (a coordinate beyond f32, a width
//! whose f32 overflows) or draw (under a transform infinite in f32 or scaling to nothing):
//! another shape would be read instead, so a written number beyond +-1.7e38 (half the
//! largest f32), and such a transform over a shape that could be read, are errors naming
//! the element. usvg replaces arcs (also those of circles, ellipses and rounded rectangles) by cubic
//! Béziers within 0.1 user units, at least one per quarter turn: within about 3e-4 of the
//! radius.
//!
//! Coordinates are user units (those of the path data, after the elements' transforms)
//! unless the root `<svg>`'s `width` and `height` are in a physical unit (`mm`, `cm`, `in`,
//! `pt`, `pc`). Then they are in that unit, measured on the page from its top-left corner,
//! so a drawing 50 mm wide spans x 0..50 whatever its `viewBox`; [`SvgCurve::units`] names
//! the unit and the length of one user unit. `px` and unitless sizes count as unitless.
//!
//! **Path data** ([`parse_svg_path_data`], a bare `d` attribute) is parsed here: `M L H V C
//! S Q T A Z`, absolute (upper case) and relative (lower case), with implicit repeated
//! commands (extra coordinate sets repeat the command; after `M`/`m` they are `L`/`l`),
//! numbers in every SVG form (`-1-2`, `.5.5`, `1e-3`) and compact arc flags
//! (`a1 1 0 0110 10`). Errors give the character position: a number written beyond
//! +-1e100 ([`crate::points::MAX_COORDINATE`]) is named as written, and a command whose points
//! go beyond it (relative coordinates adding up, an arc bulging out) is named by its letter.
//! Arcs f64 cannot draw are errors too: a rotation beyond +-1e9 degrees, a radius over 1e12
//! times the distance between the arc's ends.
//!
//! In documents, what usvg would take without end is refused before it runs: an arc,
//! circle or ellipse it would turn into over 4096 cubic curves (radii beyond about 4e20),
//! and documents that would draw over [`MAX_SEGMENTS`] segments, every `<use>` copy
//! counted (a few hundred bytes of `<use>` copies of copies can ask for billions). So are
//! radii up to 1e-5, which usvg draws as straight lines where browsers draw the curve.
//!
//! Sampling (both): every curved segment (Bezier or arc) is sampled at [`SEGMENT_SAMPLES`]
//! points uniform in its parameter (fewer past `MAX_DENSE_POINTS / SEGMENT_SAMPLES` curved
//! segments: see [`MAX_DENSE_POINTS`]; more than [`MAX_SEGMENTS`] segments are an error),
//! straight segments by their end points; the resulting
//! dense polyline is then resampled to [`SVG_SAMPLES`] points equidistant along its arc
//! length (as a closed curve, with no repeated end point, when the path is one subpath ended
//! by `Z`). Several subpaths (or shapes) are joined in order, the jump between them becoming
//! a straight segment. SVG's y axis points down, so y is negated: the curve appears upright.
//!
//! [usvg]: https://docs.rs/usvg

use std::f64::consts::PI;

use usvg::roxmltree;
use usvg::tiny_skia_path::{PathSegment, Point, Transform};

use crate::error::{Error, Result};
use crate::preprocess::resample;

/// The SVG namespace; a root `<svg>` without a namespace counts as SVG too, as for usvg.
const SVG_NS: &str = "http://www.w3.org/2000/svg";

/// Points a parsed SVG path is resampled to.
pub const SVG_SAMPLES: usize = 1000;

/// Samples per curved segment before the arc-length resampling.
pub const SEGMENT_SAMPLES: usize = 64;

/// Which shape of a document to read.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SvgOptions {
    /// The `id` of the element to read; `None` reads the first `<path>` drawn (or, without
    /// one, the first shape). A `<g>` or `<use>` gives all the shapes inside it, joined in
    /// document order.
    pub path_id: Option<String>,
}

/// The physical unit of a document whose root `<svg>` has its size in mm, cm, in, pt or pc.
#[derive(Clone, Debug, PartialEq)]
pub struct SvgUnits {
    /// `"mm"`, `"cm"`, `"in"`, `"pt"` or `"pc"`: the unit of the returned points.
    pub unit: String,
    /// Length in [`unit`](Self::unit) of one user unit along x (the `viewBox` scale; the
    /// same along y unless `preserveAspectRatio="none"` stretches the drawing).
    pub per_user_unit: f64,
}

/// A curve read from an SVG document.
#[derive(Clone, Debug, PartialEq)]
pub struct SvgCurve {
    /// [`SVG_SAMPLES`] points, y up (see the module docs).
    pub points: Vec<[f64; 2]>,
    /// The physical unit of `points`; `None` when they are in user units.
    pub units: Option<SvgUnits>,
}

/// Parses an SVG document: the first `<path>` drawn (else the first shape), in the units the
/// module docs describe.
pub fn parse_svg(text: &str, source_name: &str) -> Result<Vec<[f64; 2]>> {
    parse_svg_with(text, source_name, &SvgOptions::default()).map(|curve| curve.points)
}

/// Stack of the thread an SVG document is parsed on: room for the deepest nesting usvg
/// accepts (1024 levels) in any build (reserved, not committed, until used).
const PARSE_STACK_BYTES: usize = 64 << 20;

/// Parses an SVG document: the shape [`SvgOptions`] picks, and the document's unit.
///
/// The parsers recurse once per nesting level: a release build's frames for 1000 levels
/// overflow the 2 MiB stack of a test, tokio or rayon thread and abort the process (a web
/// upload could stop the server), so the parse runs on a scoped thread of its own.
pub fn parse_svg_with(text: &str, source_name: &str, options: &SvgOptions) -> Result<SvgCurve> {
    std::thread::scope(|scope| {
        match std::thread::Builder::new()
            .name("svg-parse".into())
            .stack_size(PARSE_STACK_BYTES)
            .spawn_scoped(scope, || parse_svg_here(text, source_name, options))
        {
            Ok(parser) => parser
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            // No thread to be had: parse here (only a deeply nested document needs more).
            Err(_) => parse_svg_here(text, source_name, options),
        }
    })
}

/// [`parse_svg_with`] on the calling thread's stack.
fn parse_svg_here(text: &str, source_name: &str, options: &SvgOptions) -> Result<SvgCurve> {
    if text.trim().is_empty() {
        return Err(Error::Empty {
            source_name: source_name.to_string(),
        });
    }
    let document_error = |message: String| Error::SvgDocument {
        source_name: source_name.to_string(),
        message,
    };
    // Parsed here, with the options usvg's own from_str uses, so that the root's raw
    // width/height and the `<path>` elements can be read too.
    let parse = |text| {
        roxmltree::Document::parse_with_options(
            text,
            roxmltree::ParsingOptions {
                allow_dtd: true,
                ..Default::default()
            },
        )
    };
    let original = parse(text).map_err(|e| document_error(e.to_string()))?;
    let root = original.root_element();
    if root.tag_name().name() != "svg" || !is_svg_namespace(root) {
        // usvg would only say "the document does not have a root node".
        let namespace = root
            .tag_name()
            .namespace()
            .map(|n| format!(" in namespace {n}"))
            .unwrap_or_default();
        return Err(document_error(format!(
            "the root element is <{}>{namespace}, not SVG's <svg>",
            root.tag_name().name()
        )));
    }
    // usvg draws path data and points lists up to their first error, as browsers do; a
    // target curve cut short would be a silently wrong answer, so they are checked here
    // first. So are coordinates beyond f32 and transforms usvg cannot draw under: usvg
    // passes those shapes over without a word, and another shape would be read instead.
    check_shapes(&original, options, source_name)?;
    let tagged = match options.path_id {
        None => tag_path_elements(text, &original),
        Some(_) => None,
    };
    // Should the tagged copy not parse (it always should), the original still reads.
    let retagged = tagged.as_deref().and_then(|t| parse(t).ok());
    let xml = retagged.as_ref().unwrap_or(&original);
    // usvg is fuzzed and returns errors, but a curve file is untrusted input: a panic
    // inside it becomes an error rather than taking the caller down.
    let tree = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        usvg::Tree::from_xmltree(xml, &usvg_options())
    }))
    .map_err(|_| document_error("the SVG parser (usvg) failed on this document".into()))?
    .map_err(|e| document_error(e.to_string()))?;

    let paths = select_paths(xml, &tree, options, source_name)?;
    let page = page_mapping(xml, &tree);
    let points = sample_paths(&paths, page.to_output, source_name)?;
    Ok(SvgCurve {
        points,
        units: page.units,
    })
}

/// The checks [`parse_svg_with`] makes before usvg reads the document: every `<path>`'s
/// data and every `<polyline>`'s and `<polygon>`'s points parse to the end, with no number
/// beyond [`DOCUMENT_BOUND`]; no transform above the shapes that could be read makes usvg
/// pass them over; and what usvg would draw stays within [`MAX_SEGMENTS`] and
/// [`MAX_ARC_WORK`], `<use>` copies included.
fn check_shapes(xml: &roxmltree::Document, options: &SvgOptions, source_name: &str) -> Result<()> {
    let mut counts = std::collections::HashMap::<&str, usize>::new();
    let mut loads = std::collections::HashMap::new();
    for node in xml.descendants().filter(|n| n.is_element()) {
        let name = node.tag_name().name();
        if !matches!(
            name,
            "path" | "polyline" | "polygon" | "circle" | "ellipse" | "rect" | "line"
        ) {
            continue;
        }
        let count = counts.entry(name).or_default();
        *count += 1;
        let which = node
            .attribute("id")
            .map(|id| format!("{source_name} <{name} id=\"{id}\">"))
            .unwrap_or_else(|| format!("{source_name} <{name}> number {count}"));
        let load = match name {
            "path" => match node.attribute("d") {
                Some(d) => {
                    let load = check_path_data(d, &which)?;
                    check_usvg_reads_path(d, &which)?;
                    load
                }
                None => Load::default(),
            },
            "polyline" | "polygon" => match node.attribute("points") {
                Some(points) => Load {
                    segments: check_points(points, &which)? as f64,
                    work: 0.0,
                },
                None => Load::default(),
            },
            "line" => Load {
                segments: 2.0,
                work: 0.0,
            },
            _ => {
                // Circles and ellipses are four arcs, a rectangle four lines and, when
                // rounded, four quarter arcs: as many cubics as a whole turn.
                let radii: Vec<(&str, f64)> = ["r", "rx", "ry"]
                    .into_iter()
                    .filter_map(|a| Some((a, length_px(node.attribute(a)?)?)))
                    .collect();
                // A rectangle's corners cut by a line instead are within 1e-5 of the arcs.
                if let Some(&(attribute, radius)) = radii
                    .iter()
                    .find(|(_, r)| name != "rect" && *r > 0.0 && *r <= KURBO_LINE_RADIUS)
                {
                    return Err(Error::SvgAttribute {
                        source_name: which,
                        attribute: attribute.into(),
                        value: cut(node.attribute(attribute).unwrap_or(""), 60),
                        message: format!("a radius of {radius:e} px: {TINY_ARC}"),
                    });
                }
                let (attribute, radius) = radii
                    .into_iter()
                    .fold(("r", 0.0f64), |m, (a, r)| if r > m.1 { (a, r) } else { m });
                let cubics = if radius > 0.0 {
                    turn_cubics(radius)
                } else {
                    0.0
                };
                if cubics.is_nan() || cubics > MAX_ARC_CUBICS {
                    return Err(Error::SvgAttribute {
                        source_name: which,
                        attribute: attribute.into(),
                        value: cut(node.attribute(attribute).unwrap_or(""), 60),
                        message: too_many_cubics(cubics),
                    });
                }
                Load {
                    segments: 5.0 + cubics,
                    work: 0.0,
                }
            }
        };
        loads.insert(node.id(), load);
    }
    let ids: std::collections::HashMap<&str, roxmltree::Node> = xml
        .descendants()
        .filter_map(|n| Some((n.attribute("id")?, n)))
        .collect();
    let mut memo = std::collections::HashMap::new();
    let mut active = std::collections::HashSet::new();
    let load = drawn_load(xml.root_element(), &loads, &ids, &mut memo, &mut active, 0);
    let too_much = if load.segments > MAX_SEGMENTS as f64 {
        Some(format!(
            "usvg would draw about {:.3e} segments (arcs as cubic curves, and every copy <use> makes), over the limit of {MAX_SEGMENTS}",
            load.segments
        ))
    } else if load.work > MAX_ARC_WORK {
        Some(format!(
            "usvg would take about {:.3e} steps to turn the arcs of its path data into cubic curves, over the limit of {MAX_ARC_WORK:e}",
            load.work
        ))
    } else {
        None
    };
    if let Some(message) = too_much {
        return Err(Error::SvgDocument {
            source_name: source_name.to_string(),
            message: format!("{message}; simplify the drawing"),
        });
    }
    check_transforms(xml, options, source_name)
}

/// What drawing a shape costs usvg: the segments it stores, and the work of turning the
/// arcs of path data into cubic curves (svgtypes queues an arc's cubics and takes each from
/// the front, in time that grows with the square of their number).
#[derive(Clone, Copy, Debug, Default)]
struct Load {
    segments: f64,
    work: f64,
}

impl std::ops::AddAssign for Load {
    fn add_assign(&mut self, other: Load) {
        self.segments += other.segments;
        self.work += other.work;
    }
}

/// Most cubic curves usvg may make of one arc, circle or ellipse: radii up to about 4e20.
const MAX_ARC_CUBICS: f64 = 4096.0;

/// Most work in a document's path data arcs: the sum of their cubic counts squared
/// (2^28: a quarter of a second; a 64 MiB file of ordinary arcs needs under 1e8).
const MAX_ARC_WORK: f64 = (1u64 << 28) as f64;

/// The cubic curves kurbo (in usvg) makes of a whole turn of an ellipse whose larger
/// radius is `radius`, at usvg's tolerance of 0.1 (`Arc::append_iter`); NaN when the
/// radius is.
fn turn_cubics(radius: f64) -> f64 {
    (1.1163 * radius / 0.1).powf(1.0 / 6.0).max(4.0).ceil()
}

fn too_many_cubics(cubics: f64) -> String {
    format!(
        "usvg would draw it as {cubics:.3e} cubic curves (at most {MAX_ARC_CUBICS} are read, for radii up to about 4e20), which takes it time and memory without end; scale the drawing down"
    )
}

/// kurbo (in usvg) draws an arc with a radius up to this as a straight line: browsers, as
/// the specification says, scale the radius up to reach the end point, or draw the circle.
const KURBO_LINE_RADIUS: f64 = 1e-5;

const TINY_ARC: &str = "usvg draws arcs, circles and ellipses with a radius up to 1e-5 as straight lines (browsers draw the curve); scale the drawing up";

/// A length attribute's magnitude in px (96 per inch; an em as 16 px, an ex as 8); `None`
/// for a percentage, or what does not parse.
fn length_px(value: &str) -> Option<f64> {
    use svgtypes::LengthUnit;
    let length: svgtypes::Length = value.parse().ok()?;
    let px_per_unit = match length.unit {
        LengthUnit::None | LengthUnit::Px => 1.0,
        LengthUnit::Mm => 96.0 / 25.4,
        LengthUnit::Cm => 96.0 / 2.54,
        LengthUnit::In => 96.0,
        LengthUnit::Pt => 96.0 / 72.0,
        LengthUnit::Pc => 16.0,
        LengthUnit::Em => 16.0,
        LengthUnit::Ex => 8.0,
        LengthUnit::Percent => return None,
    };
    Some(length.number.abs() * px_per_unit)
}

/// The load of drawing `node` and everything in it, a `<use>`'s target included (once per
/// `<use>`). A `<use>` cycle counts nothing (usvg skips it), nor does nesting past usvg's
/// depth limit (an error there).
fn drawn_load<'a, 'input>(
    node: roxmltree::Node<'a, 'input>,
    own: &std::collections::HashMap<roxmltree::NodeId, Load>,
    ids: &std::collections::HashMap<&'a str, roxmltree::Node<'a, 'input>>,
    memo: &mut std::collections::HashMap<roxmltree::NodeId, Load>,
    active: &mut std::collections::HashSet<roxmltree::NodeId>,
    depth: usize,
) -> Load {
    if depth > usvg::DEFAULT_MAX_DEPTH as usize + 16 {
        return Load::default();
    }
    if let Some(load) = memo.get(&node.id()) {
        return *load;
    }
    if !active.insert(node.id()) {
        return Load::default();
    }
    let mut load = own.get(&node.id()).copied().unwrap_or_default();
    if node.tag_name().name() == "use" {
        let href = node
            .attribute(("http://www.w3.org/1999/xlink", "href"))
            .or_else(|| node.attribute("href"));
        if let Some(target) = href
            .and_then(|h| h.strip_prefix('#'))
            .and_then(|id| ids.get(id))
        {
            load += drawn_load(*target, own, ids, memo, active, depth + 1);
        }
    }
    // What these hold is drawn where it is referenced (a `<use>`'s target is counted
    // there), not where it is.
    let referenced_only = |n: &roxmltree::Node| {
        matches!(
            n.tag_name().name(),
            "defs" | "symbol" | "clipPath" | "mask" | "pattern" | "marker"
        )
    };
    for child in node
        .children()
        .filter(|n| n.is_element() && !referenced_only(n))
    {
        load += drawn_load(child, own, ids, memo, active, depth + 1);
    }
    active.remove(&node.id());
    memo.insert(node.id(), load);
    load
}

/// A `points` list: numbers, an even count of them, within [`DOCUMENT_BOUND`]. Returns
/// the number of points.
fn check_points(points: &str, source_name: &str) -> Result<usize> {
    let invalid = |message: String| Error::SvgAttribute {
        source_name: source_name.to_string(),
        attribute: "points".into(),
        value: cut(points, 60),
        message,
    };
    let mut lexer = Lexer::new(points, source_name, "points attribute", DOCUMENT_BOUND);
    let mut count = 0usize;
    while !lexer.at_end() {
        lexer.number().map_err(|error| match error {
            Error::SvgSyntax {
                position, message, ..
            } => invalid(format!(
                "at character {position}: {message} (usvg would draw the points before it only)"
            )),
            other => other,
        })?;
        count += 1;
    }
    if count % 2 == 1 {
        return Err(invalid(format!(
            "it has an odd number of coordinates ({count}): the last point has no y"
        )));
    }
    // usvg's own parser (svgtypes) takes one comma between numbers, not two.
    let read = svgtypes::PointsParser::from(points).count();
    if read < count / 2 {
        return Err(invalid(format!(
            "usvg reads only the first {read} of its {} points (its parser stops at a separator it does not take, such as two commas in a row)",
            count / 2
        )));
    }
    Ok(count / 2)
}

/// usvg's own path parser (svgtypes) on the same data: where it stops before the end, usvg
/// draws the path cut short, so that is an error too. Its grammar is a little stricter
/// than the specification's (and than [`walk_path_data`]'s): whitespace between an arc
/// flag and the comma after it stops it, for one.
fn check_usvg_reads_path(d: &str, source_name: &str) -> Result<()> {
    for segment in svgtypes::PathParser::from(d) {
        let Err(error) = segment else {
            continue;
        };
        let position = match error {
            svgtypes::Error::UnexpectedData(p)
            | svgtypes::Error::InvalidNumber(p)
            | svgtypes::Error::InvalidChar(_, p)
            | svgtypes::Error::InvalidString(_, p) => p,
            _ => d.chars().count() + 1,
        };
        return Err(Error::SvgSyntax {
            source_name: source_name.to_string(),
            position,
            message: format!(
                "usvg's path parser stops here ({error}) and would draw the path cut short; write the separators the usual way (for example, no space between an arc flag and the comma after it)"
            ),
        });
    }
    Ok(())
}

/// Every `transform` above the shapes that could be read (with [`SvgOptions::path_id`],
/// those of the element with the id and inside it; otherwise those of the `<path>`
/// elements, or of every shape in a document without one) is one usvg draws under: finite
/// in f32 and not scaling to nothing. usvg passes the shapes under any other over without
/// a word. A transform that does not parse is ignored, by usvg as by browsers.
fn check_transforms(
    xml: &roxmltree::Document,
    options: &SvgOptions,
    source_name: &str,
) -> Result<()> {
    let is_shape = |n: &roxmltree::Node| {
        n.is_element()
            && matches!(
                n.tag_name().name(),
                "path" | "rect" | "circle" | "ellipse" | "line" | "polyline" | "polygon"
            )
    };
    let targets: Vec<roxmltree::Node> = match options.path_id.as_deref() {
        None => {
            let paths: Vec<_> = xml.descendants().filter(is_path_element).collect();
            if paths.is_empty() {
                xml.descendants().filter(is_shape).collect()
            } else {
                paths
            }
        }
        Some(id) => xml
            .descendants()
            .find(|n| !id.is_empty() && n.is_element() && n.attribute("id") == Some(id))
            .map(|element| element.descendants().filter(|n| n.is_element()).collect())
            .unwrap_or_default(),
    };
    let root = xml.root_element();
    let mut checked = std::collections::HashSet::new();
    for target in targets {
        for node in target.ancestors() {
            if node == root || !node.is_element() || !checked.insert(node.id()) {
                break;
            }
            let Some(value) = node.attribute("transform") else {
                continue;
            };
            let Ok(t) = value.parse::<svgtypes::Transform>() else {
                continue;
            };
            let t = Transform::from_row(
                t.a as f32, t.b as f32, t.c as f32, t.d as f32, t.e as f32, t.f as f32,
            );
            if t.is_valid() {
                continue;
            }
            let message = if t.is_finite() {
                "it scales to nothing (a scale factor of about 0), and usvg draws no shape under it (another shape would be read)"
            } else {
                "it holds a number beyond +-3.4e38, the largest f32 (usvg reads transforms in single precision), and usvg draws no shape under it (another shape would be read); scale the drawing down"
            };
            return Err(Error::SvgAttribute {
                source_name: element_label(xml, node, source_name),
                attribute: "transform".into(),
                value: cut(value, 60),
                message: message.into(),
            });
        }
    }
    Ok(())
}

/// `<name id="...">`, or `<name> number k` (the k-th element of that name), after the
/// source name.
fn element_label(xml: &roxmltree::Document, node: roxmltree::Node, source_name: &str) -> String {
    let name = node.tag_name().name();
    match node.attribute("id") {
        Some(id) => format!("{source_name} <{name} id=\"{id}\">"),
        None => {
            let number = xml
                .descendants()
                .filter(|n| n.is_element() && n.tag_name().name() == name)
                .position(|n| n == node)
                .map_or(0, |k| k + 1);
            format!("{source_name} <{name}> number {number}")
        }
    }
}

/// Parses SVG path data (the `d` attribute) into points (see the module docs).
pub fn parse_svg_path_data(d: &str) -> Result<Vec<[f64; 2]>> {
    path_data_to_points(d, "SVG path data")
}

/// usvg's defaults, except that images are never resolved: they cannot become curves, and
/// the default resolver reads any file an `href` names (`/dev/zero` never ends).
fn usvg_options() -> usvg::Options<'static> {
    usvg::Options {
        image_href_resolver: usvg::ImageHrefResolver {
            resolve_data: Box::new(|_, _, _| None),
            resolve_string: Box::new(|_, _| None),
        },
        ..Default::default()
    }
}

/// The shapes to read: the first one, or those of the element with the requested id.
fn select_paths<'a>(
    xml: &roxmltree::Document,
    tree: &'a usvg::Tree,
    options: &SvgOptions,
    source_name: &str,
) -> Result<Vec<&'a usvg::Path>> {
    let Some(id) = options.path_id.as_deref() else {
        // The first `<path>` element drawn, as before usvg; failing that, any shape.
        let path_ids: std::collections::HashSet<&str> = xml
            .descendants()
            .filter(is_path_element)
            .filter_map(|n| n.attribute("id"))
            .filter(|id| !id.is_empty())
            .collect();
        return first_path_where(tree.root(), &|path| path_ids.contains(path.id()))
            .or_else(|| first_path(tree.root()))
            .map(|path| vec![path])
            .ok_or_else(|| Error::SvgNoPath {
                source_name: source_name.to_string(),
            });
    };
    let mut paths = Vec::new();
    match find_node(tree.root(), id) {
        Some(usvg::Node::Path(path)) => paths.push(path.as_ref()),
        Some(usvg::Node::Group(group)) => collect_paths(group, &mut paths),
        _ => {}
    }
    if !paths.is_empty() {
        return Ok(paths);
    }
    let mut ids = Vec::new();
    collect_ids(tree.root(), &mut ids, &mut std::collections::HashSet::new());
    let element = xml
        .descendants()
        .find(|n| !id.is_empty() && n.is_element() && n.attribute("id") == Some(id))
        .map(|n| n.tag_name().name().to_string());
    Err(match element {
        Some(element) => Error::SvgIdNotDrawn {
            source_name: source_name.to_string(),
            id: id.to_string(),
            element,
            ids,
        },
        None => Error::SvgIdNotFound {
            source_name: source_name.to_string(),
            id: id.to_string(),
            ids,
        },
    })
}

/// The first path under `group`, depth first: document order.
fn first_path(group: &usvg::Group) -> Option<&usvg::Path> {
    first_path_where(group, &|_| true)
}

/// The first path under `group` that `wanted` accepts, in document order.
fn first_path_where<'a>(
    group: &'a usvg::Group,
    wanted: &dyn Fn(&usvg::Path) -> bool,
) -> Option<&'a usvg::Path> {
    group.children().iter().find_map(|node| match node {
        usvg::Node::Path(path) if wanted(path) => Some(path.as_ref()),
        usvg::Node::Group(group) => first_path_where(group, wanted),
        _ => None,
    })
}

fn is_svg_namespace(node: roxmltree::Node) -> bool {
    matches!(node.tag_name().namespace(), None | Some(SVG_NS))
}

fn is_path_element(node: &roxmltree::Node) -> bool {
    node.is_element() && node.tag_name().name() == "path" && is_svg_namespace(*node)
}

/// The text with an id (under a prefix no id uses) added to every `<path>` element that has
/// none; `None` when none lacks one. usvg's tree keeps only ids, not which element a path
/// came from, and the default pick needs to know which paths were `<path>` elements (a page
/// background `<rect>` usually comes first, LinkSmith's own pictures included).
fn tag_path_elements(text: &str, xml: &roxmltree::Document) -> Option<String> {
    // One more leading '_' than any id of the form "_*linksmith-path-...".
    const BASE: &str = "linksmith-path-";
    let underscores = xml
        .descendants()
        .filter_map(|n| n.attribute("id"))
        .filter_map(|id| {
            let rest = id.trim_start_matches('_');
            rest.starts_with(BASE).then_some(id.len() - rest.len() + 1)
        })
        .max()
        .unwrap_or(0);
    let prefix = format!("{}{BASE}", "_".repeat(underscores));
    let body = xml.root_element().range();
    let mut inserts: Vec<usize> = xml
        .descendants()
        .filter(|n| is_path_element(n) && n.attribute("id").is_none())
        .filter_map(|n| {
            // Right after the tag name. Elements that came from an entity have their
            // positions in the DTD: left alone.
            let start = n.range().start;
            if !body.contains(&start) {
                return None;
            }
            let rest = text.get(start..)?.strip_prefix('<')?;
            let name_len = rest.find(|c: char| c.is_whitespace() || c == '/' || c == '>')?;
            let name = &rest[..name_len];
            (name == "path" || name.ends_with(":path")).then_some(start + 1 + name_len)
        })
        .collect();
    inserts.sort_unstable();
    inserts.dedup();
    if inserts.is_empty() {
        return None;
    }
    let mut out = String::with_capacity(text.len() + inserts.len() * (prefix.len() + 12));
    let mut done = 0;
    for (n, &at) in inserts.iter().enumerate() {
        out.push_str(&text[done..at]);
        out.push_str(&format!(" id=\"{prefix}{n}\""));
        done = at;
    }
    out.push_str(&text[done..]);
    Some(out)
}

/// Every path under `group`, in document order.
fn collect_paths<'a>(group: &'a usvg::Group, out: &mut Vec<&'a usvg::Path>) {
    for node in group.children() {
        match node {
            usvg::Node::Path(path) => out.push(path),
            usvg::Node::Group(group) => collect_paths(group, out),
            _ => {}
        }
    }
}

/// The first rendered node with this id (clip paths, masks and patterns are not searched:
/// they are not drawn as shapes).
fn find_node<'a>(group: &'a usvg::Group, id: &str) -> Option<&'a usvg::Node> {
    if id.is_empty() {
        return None; // usvg gives every node without an id the id ""
    }
    group.children().iter().find_map(|node| {
        if node.id() == id {
            return Some(node);
        }
        match node {
            usvg::Node::Group(group) => find_node(group, id),
            _ => None,
        }
    })
}

/// Ids of the paths and groups that draw something, in document order, without repeats.
fn collect_ids<'a>(
    group: &'a usvg::Group,
    out: &mut Vec<String>,
    seen: &mut std::collections::HashSet<&'a str>,
) {
    for node in group.children() {
        let draws = match node {
            usvg::Node::Path(_) => true,
            usvg::Node::Group(group) => first_path(group).is_some(),
            _ => false,
        };
        if draws && !node.id().is_empty() && seen.insert(node.id()) {
            out.push(node.id().to_string());
        }
        if let usvg::Node::Group(group) = node {
            collect_ids(group, out, seen);
        }
    }
}

/// An affine map `[a, b, c, d, e, f]`: `x' = a x + c y + e`, `y' = b x + d y + f` (SVG's
/// matrix order), in f64 so that composing usvg's f32 transforms loses nothing more.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Affine([f64; 6]);

impl Affine {
    const IDENTITY: Affine = Affine([1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);

    fn scale(k: f64) -> Affine {
        Affine([k, 0.0, 0.0, k, 0.0, 0.0])
    }

    fn from_usvg(t: Transform) -> Affine {
        Affine([t.sx, t.ky, t.kx, t.sy, t.tx, t.ty].map(f64::from))
    }

    fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let [a, b, c, d, e, f] = self.0;
        [a * p[0] + c * p[1] + e, b * p[0] + d * p[1] + f]
    }

    /// `self` after `inner`: `p -> self(inner(p))`.
    fn after(&self, inner: &Affine) -> Affine {
        let [a, b, c, d, e, f] = self.0;
        let [a2, b2, c2, d2, e2, f2] = inner.0;
        Affine([
            a * a2 + c * b2,
            b * a2 + d * b2,
            a * c2 + c * d2,
            b * c2 + d * d2,
            a * e2 + c * f2 + e,
            b * e2 + d * f2 + f,
        ])
    }

    fn inverse(&self) -> Option<Affine> {
        let [a, b, c, d, e, f] = self.0;
        let det = a * d - b * c;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let (ia, ib, ic, id) = (d / det, -b / det, -c / det, a / det);
        Some(Affine([
            ia,
            ib,
            ic,
            id,
            -(ia * e + ic * f),
            -(ib * e + id * f),
        ]))
    }
}

/// How usvg's page coordinates (px of the viewport) become the returned coordinates.
struct PageMapping {
    units: Option<SvgUnits>,
    to_output: Affine,
}

/// Physical documents: px to their unit (page coordinates). Others: back through the
/// `viewBox` mapping usvg applied, to user units.
fn page_mapping(xml: &roxmltree::Document, tree: &usvg::Tree) -> PageMapping {
    let root = xml.root_element();
    let size = tree.size();
    let view = root
        .attribute("viewBox")
        .and_then(|v| v.parse::<svgtypes::ViewBox>().ok())
        .map_or(Affine::IDENTITY, |view_box| {
            let aspect = root
                .attribute("preserveAspectRatio")
                .and_then(|v| v.parse::<svgtypes::AspectRatio>().ok())
                .unwrap_or_default();
            view_box_transform(
                view_box,
                aspect,
                f64::from(size.width()),
                f64::from(size.height()),
            )
        });
    match physical_unit(root) {
        Some((unit, px_per_unit)) => {
            let k = 1.0 / px_per_unit;
            PageMapping {
                units: Some(SvgUnits {
                    unit: unit.to_string(),
                    per_user_unit: view.0[0] * k,
                }),
                to_output: Affine::scale(k),
            }
        }
        None => PageMapping {
            units: None,
            to_output: view.inverse().unwrap_or(Affine::IDENTITY),
        },
    }
}

/// The `viewBox` to viewport map, as usvg computes it (`ViewBox::to_transform`, private).
fn view_box_transform(
    view_box: svgtypes::ViewBox,
    aspect: svgtypes::AspectRatio,
    width: f64,
    height: f64,
) -> Affine {
    use svgtypes::Align;
    let (sx, sy) = (width / view_box.w, height / view_box.h);
    let (sx, sy) = if aspect.align == Align::None {
        (sx, sy)
    } else {
        let s = if aspect.slice { sx.max(sy) } else { sx.min(sy) };
        (s, s)
    };
    let (x, y) = (-view_box.x * sx, -view_box.y * sy);
    let (w, h) = (width - view_box.w * sx, height - view_box.h * sy);
    let (tx, ty) = match aspect.align {
        Align::None | Align::XMinYMin => (x, y),
        Align::XMidYMin => (x + w / 2.0, y),
        Align::XMaxYMin => (x + w, y),
        Align::XMinYMid => (x, y + h / 2.0),
        Align::XMidYMid => (x + w / 2.0, y + h / 2.0),
        Align::XMaxYMid => (x + w, y + h / 2.0),
        Align::XMinYMax => (x, y + h),
        Align::XMidYMax => (x + w / 2.0, y + h),
        Align::XMaxYMax => (x + w, y + h),
    };
    Affine([sx, 0.0, 0.0, sy, tx, ty])
}

/// The physical unit of the root `<svg>` and its length in px (usvg's 96 per inch): when
/// every size given is in mm, cm, in, pt or pc (the width's unit wins). Sizes usvg cannot
/// parse count as absent, as they do for usvg.
fn physical_unit(root: roxmltree::Node) -> Option<(&'static str, f64)> {
    use svgtypes::LengthUnit;
    if root.tag_name().name() != "svg" {
        return None;
    }
    let mut found = None;
    for name in ["width", "height"] {
        let Some(length) = root
            .attribute(name)
            .and_then(|v| v.parse::<svgtypes::Length>().ok())
        else {
            continue;
        };
        let unit = match length.unit {
            LengthUnit::Mm => ("mm", 96.0 / 25.4),
            LengthUnit::Cm => ("cm", 96.0 / 2.54),
            LengthUnit::In => ("in", 96.0),
            LengthUnit::Pt => ("pt", 96.0 / 72.0),
            LengthUnit::Pc => ("pc", 16.0),
            _ => return None,
        };
        found = found.or(Some(unit));
    }
    found
}

/// How large a coordinate may be, and why.
#[derive(Clone, Copy, Debug)]
struct Bound {
    max: f64,
    reason: &'static str,
}

/// Bare path data, and every curve read: [`crate::points::MAX_COORDINATE`].
const COORDINATE_BOUND: Bound = Bound {
    max: crate::points::MAX_COORDINATE,
    reason: "coordinates must lie within +-1e100, or distances overflow; scale the drawing down",
};

/// Path data and points in a document: usvg reads them in f32 and drops a shape whose
/// width or height is not a finite f32 (half the largest f32 keeps both finite), without a
/// word: another shape would be read.
const DOCUMENT_BOUND: Bound = Bound {
    max: f32::MAX as f64 / 2.0,
    reason: "coordinates in an SVG document must lie within +-1.7e38, half the largest f32 (usvg reads them in single precision, and a shape's width must be one too); scale the drawing down",
};

/// The bound `value` breaks, if any: the general one first, so that its message wins.
fn broken_bound(value: f64, bound: Bound) -> Option<Bound> {
    if !value.is_finite() || value.abs() > COORDINATE_BOUND.max {
        Some(COORDINATE_BOUND)
    } else if value.abs() > bound.max {
        Some(bound)
    } else {
        None
    }
}

/// Most points of the dense polyline that is resampled: up to
/// `MAX_DENSE_POINTS / SEGMENT_SAMPLES` curved segments each get [`SEGMENT_SAMPLES`]
/// samples; with more, each gets fewer (at least its end point), so that a large file of
/// tiny curves does not need gigabytes.
pub const MAX_DENSE_POINTS: usize = 1 << 22;

/// Most segments read (all the chosen shapes together): 2^24, more than a
/// [`crate::points::MAX_FILE_BYTES`] file of path data can hold, but not more than `<use>`
/// copies of one path can make.
pub const MAX_SEGMENTS: usize = 1 << 24;

/// Samples per curved segment when `curved` segments are sampled.
fn samples_per_segment(curved: usize) -> usize {
    MAX_DENSE_POINTS
        .checked_div(curved)
        .map_or(SEGMENT_SAMPLES, |k| k.clamp(1, SEGMENT_SAMPLES))
}

/// Samples the chosen paths (each under its absolute transform, then `to_output`) into the
/// dense polyline, then resamples it.
fn sample_paths(
    paths: &[&usvg::Path],
    to_output: Affine,
    source_name: &str,
) -> Result<Vec<[f64; 2]>> {
    let (mut segments, mut curved) = (0usize, 0usize);
    for path in paths {
        for segment in path.data().segments() {
            segments += 1;
            curved += usize::from(matches!(
                segment,
                PathSegment::QuadTo(..) | PathSegment::CubicTo(..)
            ));
        }
        if segments > MAX_SEGMENTS {
            return Err(Error::TooManySegments {
                source_name: source_name.to_string(),
                segments,
                max: MAX_SEGMENTS,
            });
        }
    }
    let samples = samples_per_segment(curved);
    let mut out: Vec<[f64; 2]> = Vec::new();
    let mut subpaths = 0usize;
    let mut ends_closed = false;
    for path in paths {
        let transform = to_output.after(&Affine::from_usvg(path.abs_transform()));
        let map = |p: Point| transform.apply([f64::from(p.x), f64::from(p.y)]);
        let mut current = [0.0; 2];
        let mut subpath_start = [0.0; 2];
        for segment in path.data().segments() {
            match segment {
                PathSegment::MoveTo(p) => {
                    let p = map(p);
                    if out.last() != Some(&p) {
                        out.push(p);
                    }
                    current = p;
                    subpath_start = p;
                    subpaths += 1;
                }
                PathSegment::LineTo(p) => {
                    current = map(p);
                    out.push(current);
                }
                PathSegment::QuadTo(c, p) => {
                    let p = map(p);
                    sample_quadratic(&mut out, current, map(c), p, samples);
                    current = p;
                }
                PathSegment::CubicTo(c1, c2, p) => {
                    let p = map(p);
                    sample_cubic(&mut out, current, map(c1), map(c2), p, samples);
                    current = p;
                }
                PathSegment::Close => {
                    // usvg's arcs end within an f32 rounding of the start: snap, so that the
                    // loop does not end in a sliver segment.
                    match out.last_mut() {
                        Some(last) if nearly_equal(*last, subpath_start) => *last = subpath_start,
                        _ => out.push(subpath_start),
                    }
                    current = subpath_start;
                }
            }
            ends_closed = matches!(segment, PathSegment::Close);
        }
    }
    check_outline(&out, source_name)?;
    finish(out, subpaths == 1 && ends_closed, source_name)
}

/// The drawn outline of a document's shapes within [`COORDINATE_BOUND`]: path data and
/// points are checked as written, so a coordinate out of it comes from the transforms or
/// the page mapping (`viewBox`, units). Said so, rather than as the "line" and "column" of
/// a point of the polyline that [`crate::points::validate`] would name.
fn check_outline(points: &[[f64; 2]], source_name: &str) -> Result<()> {
    let Some((index, value)) = points.iter().enumerate().find_map(|(i, p)| {
        p.iter()
            .find(|v| broken_bound(**v, COORDINATE_BOUND).is_some())
            .map(|v| (i, *v))
    }) else {
        return Ok(());
    };
    let what = if value.is_finite() {
        format!("reaches {value:e}")
    } else {
        format!("becomes {value}")
    };
    Err(Error::SvgDocument {
        source_name: source_name.to_string(),
        message: format!(
            "the shape's outline {what} (point {} of its polyline) once its transforms and the page mapping (viewBox, width and height) are applied: {}",
            index + 1,
            COORDINATE_BOUND.reason
        ),
    })
}

/// Equal up to a few f32 roundings of the larger coordinate.
fn nearly_equal(a: [f64; 2], b: [f64; 2]) -> bool {
    let scale = a
        .iter()
        .chain(&b)
        .fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
    let tolerance = 8.0 * f64::from(f32::EPSILON) * scale;
    (a[0] - b[0]).abs() <= tolerance && (a[1] - b[1]).abs() <= tolerance
}

/// Flips y, checks the dense polyline and resamples it to [`SVG_SAMPLES`] points. A closed
/// polyline ends on its first point, which the closed resampling adds back itself.
fn finish(dense: Vec<[f64; 2]>, closed: bool, source_name: &str) -> Result<Vec<[f64; 2]>> {
    let flipped: Vec<[f64; 2]> = dense.iter().map(|p| [p[0], -p[1]]).collect();
    crate::points::validate(&flipped, source_name)?;
    Ok(if closed {
        resample(&flipped[..flipped.len() - 1], SVG_SAMPLES, true)
    } else {
        resample(&flipped, SVG_SAMPLES, false)
    })
}

/// 1-based character position of byte `byte` of `text`.
fn char_position(text: &str, byte: usize) -> usize {
    let mut byte = byte.min(text.len());
    while !text.is_char_boundary(byte) {
        byte -= 1;
    }
    text[..byte].chars().count() + 1
}

struct Lexer<'a> {
    text: &'a str,
    bytes: &'a [u8],
    pos: usize,
    source_name: &'a str,
    /// What is read, for messages: `"path data"` or `"points attribute"`.
    attribute: &'static str,
    /// The largest number accepted.
    bound: Bound,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str, source_name: &'a str, attribute: &'static str, bound: Bound) -> Self {
        Lexer {
            text,
            bytes: text.as_bytes(),
            pos: 0,
            source_name,
            attribute,
            bound,
        }
    }

    fn position(&self, byte: usize) -> usize {
        char_position(self.text, byte)
    }

    fn syntax(&self, byte: usize, message: String) -> Error {
        Error::SvgSyntax {
            source_name: self.source_name.to_string(),
            position: self.position(byte),
            message,
        }
    }

    fn skip(&mut self) {
        while self.pos < self.bytes.len()
            && (self.bytes[self.pos].is_ascii_whitespace() || self.bytes[self.pos] == b',')
        {
            self.pos += 1;
        }
    }

    fn at_end(&mut self) -> bool {
        self.skip();
        self.pos >= self.bytes.len()
    }

    fn at_number(&mut self) -> bool {
        self.skip();
        self.bytes
            .get(self.pos)
            .is_some_and(|&b| b.is_ascii_digit() || matches!(b, b'-' | b'+' | b'.'))
    }

    fn number(&mut self) -> Result<f64> {
        self.skip();
        let start = self.pos;
        let b = self.bytes;
        let mut k = start;
        if k < b.len() && matches!(b[k], b'+' | b'-') {
            k += 1;
        }
        let int_start = k;
        while k < b.len() && b[k].is_ascii_digit() {
            k += 1;
        }
        let mut digits = k > int_start;
        if k < b.len() && b[k] == b'.' {
            k += 1;
            let frac_start = k;
            while k < b.len() && b[k].is_ascii_digit() {
                k += 1;
            }
            digits |= k > frac_start;
        }
        if !digits {
            let found = self.text[start..].chars().next();
            return Err(self.syntax(
                start,
                match found {
                    Some(c) => format!("expected a number, found {c:?}"),
                    None => format!("expected a number, found the end of the {}", self.attribute),
                },
            ));
        }
        if k < b.len() && matches!(b[k], b'e' | b'E') {
            let mut e = k + 1;
            if e < b.len() && matches!(b[e], b'+' | b'-') {
                e += 1;
            }
            let exp_start = e;
            while e < b.len() && b[e].is_ascii_digit() {
                e += 1;
            }
            if e > exp_start {
                k = e;
            }
        }
        let text = &self.text[start..k];
        let value: f64 = text
            .parse()
            .map_err(|_| self.syntax(start, format!("cannot read {text:?} as a number")))?;
        // Digits only (no "inf" or "NaN" here): a non-finite value is an overflow.
        if let Some(bound) = broken_bound(value, self.bound) {
            return Err(Error::SvgNumberTooLarge {
                source_name: self.source_name.to_string(),
                attribute: self.attribute,
                position: self.position(start),
                text: cut(text, 60),
                value,
                max: bound.max,
                reason: bound.reason,
            });
        }
        self.pos = k;
        Ok(value)
    }

    fn flag(&mut self) -> Result<bool> {
        self.skip();
        match self.bytes.get(self.pos) {
            Some(b'0') => {
                self.pos += 1;
                Ok(false)
            }
            Some(b'1') => {
                self.pos += 1;
                Ok(true)
            }
            _ => {
                let found = self.text[self.pos.min(self.text.len())..].chars().next();
                Err(self.syntax(
                    self.pos,
                    format!("expected an arc flag (0 or 1), found {found:?}"),
                ))
            }
        }
    }

    fn pair(&mut self) -> Result<[f64; 2]> {
        Ok([self.number()?, self.number()?])
    }
}

/// `text` cut to at most `max` characters, `...` marking a cut.
fn cut(text: &str, max: usize) -> String {
    match text.char_indices().nth(max) {
        Some((end, _)) => format!("{}...", &text[..end]),
        None => text.to_string(),
    }
}

fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

fn reflect(point: [f64; 2], about: [f64; 2]) -> [f64; 2] {
    [2.0 * about[0] - point[0], 2.0 * about[1] - point[1]]
}

fn sample_cubic(
    out: &mut Vec<[f64; 2]>,
    p0: [f64; 2],
    c1: [f64; 2],
    c2: [f64; 2],
    p3: [f64; 2],
    samples: usize,
) {
    for k in 1..=samples {
        let t = k as f64 / samples as f64;
        let u = 1.0 - t;
        let (a, b, c, d) = (u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t);
        out.push([
            a * p0[0] + b * c1[0] + c * c2[0] + d * p3[0],
            a * p0[1] + b * c1[1] + c * c2[1] + d * p3[1],
        ]);
    }
}

fn sample_quadratic(
    out: &mut Vec<[f64; 2]>,
    p0: [f64; 2],
    c: [f64; 2],
    p2: [f64; 2],
    samples: usize,
) {
    for k in 1..=samples {
        let t = k as f64 / samples as f64;
        let u = 1.0 - t;
        let (a, b, d) = (u * u, 2.0 * u * t, t * t);
        out.push([
            a * p0[0] + b * c[0] + d * p2[0],
            a * p0[1] + b * c[1] + d * p2[1],
        ]);
    }
}

/// An elliptical arc's parameters as written (the end point made absolute).
#[derive(Clone, Copy, Debug)]
struct Arc {
    radii: [f64; 2],
    rotation_degrees: f64,
    large_arc: bool,
    sweep: bool,
    end: [f64; 2],
}

/// An arc in the frame of its ellipse's axes (SVG implementation notes, F.6.5 and F.6.6).
struct ArcFrame {
    /// The radii, scaled up when too small for the ellipse to reach the end point.
    rx: f64,
    ry: f64,
    sin_phi: f64,
    cos_phi: f64,
    /// Half the start minus the end, rotated into the axes' frame.
    x1p: f64,
    y1p: f64,
}

/// `arc` from `p0` in the frame of its axes; `None` when it draws no ellipse: it ends
/// where it starts (nothing), or a radius is zero (a straight line).
fn arc_frame(p0: [f64; 2], arc: &Arc) -> Option<ArcFrame> {
    let p1 = arc.end;
    let (mut rx, mut ry) = (arc.radii[0].abs(), arc.radii[1].abs());
    if p0 == p1 || rx == 0.0 || ry == 0.0 {
        return None;
    }
    let phi = arc.rotation_degrees.to_radians();
    let (sin_phi, cos_phi) = phi.sin_cos();
    let dx2 = (p0[0] - p1[0]) / 2.0;
    let dy2 = (p0[1] - p1[1]) / 2.0;
    let x1p = cos_phi * dx2 + sin_phi * dy2;
    let y1p = -sin_phi * dx2 + cos_phi * dy2;
    let lambda = x1p * x1p / (rx * rx) + y1p * y1p / (ry * ry);
    if lambda > 1.0 {
        rx *= lambda.sqrt();
        ry *= lambda.sqrt();
    }
    Some(ArcFrame {
        rx,
        ry,
        sin_phi,
        cos_phi,
        x1p,
        y1p,
    })
}

/// Elliptical arc from `p0` (SVG implementation notes, endpoint to centre form).
fn sample_arc(out: &mut Vec<[f64; 2]>, p0: [f64; 2], arc: &Arc, samples: usize) {
    let Arc {
        large_arc,
        sweep,
        end: p1,
        ..
    } = *arc;
    if p0 == p1 {
        return;
    }
    let Some(ArcFrame {
        rx,
        ry,
        sin_phi,
        cos_phi,
        x1p,
        y1p,
    }) = arc_frame(p0, arc)
    else {
        out.push(p1);
        return;
    };
    let num = rx * rx * ry * ry - rx * rx * y1p * y1p - ry * ry * x1p * x1p;
    let den = rx * rx * y1p * y1p + ry * ry * x1p * x1p;
    let mut coef = if den > 0.0 {
        (num / den).max(0.0).sqrt()
    } else {
        0.0
    };
    if large_arc == sweep {
        coef = -coef;
    }
    let cxp = coef * rx * y1p / ry;
    let cyp = -coef * ry * x1p / rx;
    let cx = cos_phi * cxp - sin_phi * cyp + (p0[0] + p1[0]) / 2.0;
    let cy = sin_phi * cxp + cos_phi * cyp + (p0[1] + p1[1]) / 2.0;
    let angle = |ux: f64, uy: f64, vx: f64, vy: f64| (ux * vy - uy * vx).atan2(ux * vx + uy * vy);
    let (ux, uy) = ((x1p - cxp) / rx, (y1p - cyp) / ry);
    let (vx, vy) = ((-x1p - cxp) / rx, (-y1p - cyp) / ry);
    let theta1 = angle(1.0, 0.0, ux, uy);
    let mut dtheta = angle(ux, uy, vx, vy);
    if !sweep && dtheta > 0.0 {
        dtheta -= 2.0 * PI;
    } else if sweep && dtheta < 0.0 {
        dtheta += 2.0 * PI;
    }
    for k in 1..=samples {
        let theta = theta1 + dtheta * k as f64 / samples as f64;
        let (s, c) = theta.sin_cos();
        out.push([
            cx + rx * cos_phi * c - ry * sin_phi * s,
            cy + rx * sin_phi * c + ry * cos_phi * s,
        ]);
    }
    // End exactly on the end point.
    if let Some(last) = out.last_mut() {
        *last = p1;
    }
}

/// One command of path data, in absolute coordinates.
#[derive(Clone, Copy, Debug)]
enum Segment {
    Move([f64; 2]),
    Line([f64; 2]),
    Quadratic([f64; 2], [f64; 2]),
    Cubic([f64; 2], [f64; 2], [f64; 2]),
    Arc(Arc),
    /// Back to the subpath's start, given.
    Close([f64; 2]),
}

impl Segment {
    /// The end and control points: the first `n` of the array.
    fn points(&self) -> ([[f64; 2]; 3], usize) {
        match *self {
            Segment::Move(p) | Segment::Line(p) | Segment::Close(p) => ([p; 3], 1),
            Segment::Quadratic(c, p) => ([c, p, p], 2),
            Segment::Cubic(c1, c2, p) => ([c1, c2, p], 3),
            Segment::Arc(arc) => ([arc.end; 3], 1),
        }
    }

    /// Where the segment ends.
    fn end(&self) -> [f64; 2] {
        match *self {
            Segment::Move(p)
            | Segment::Line(p)
            | Segment::Close(p)
            | Segment::Quadratic(_, p)
            | Segment::Cubic(_, _, p) => p,
            Segment::Arc(arc) => arc.end,
        }
    }
}

/// Largest arc rotation read, in degrees: beyond, f64 keeps too few digits of the angle
/// modulo a turn (kurbo, in usvg, and this reader draw different ellipses from 1e15 on).
const MAX_ROTATION_DEGREES: f64 = 1e9;

/// Largest ratio of an arc's radius (scaled up to reach its end point where too small) to
/// the distance between its ends: past about 1e15 its sweep is lost to rounding (kurbo, in
/// usvg, draws nothing; far past, its centre is NaN).
const MAX_RADIUS_PER_CHORD: f64 = 1e12;

/// One command as [`walk_path_data`] hands it over.
struct Step {
    /// Byte offset of the command letter (or of its repeated coordinates).
    byte: usize,
    /// The command letter.
    command: u8,
    /// The current point before the command.
    from: [f64; 2],
    segment: Segment,
}

/// The error for a command whose points go beyond `bound`.
fn point_too_large(d: &str, source_name: &str, step: &Step, value: f64, bound: Bound) -> Error {
    Error::SvgPointTooLarge {
        source_name: source_name.to_string(),
        command: step.command as char,
        position: char_position(d, step.byte),
        value,
        max: bound.max,
        reason: bound.reason,
    }
}

/// The first coordinate of `points` beyond `bound`, with the bound it breaks.
fn first_beyond(points: &[[f64; 2]], bound: Bound) -> Option<(f64, Bound)> {
    points
        .iter()
        .flatten()
        .find_map(|&v| broken_bound(v, bound).map(|b| (v, b)))
}

/// Parses path data and hands each command to `visit`, in absolute coordinates. Checks
/// every number written and every end and control point against `bound`, and the segment
/// count against [`MAX_SEGMENTS`].
fn walk_path_data(
    d: &str,
    source_name: &str,
    bound: Bound,
    visit: &mut dyn FnMut(&Step) -> Result<()>,
) -> Result<()> {
    let mut lexer = Lexer::new(d, source_name, "path data", bound);
    if lexer.at_end() {
        return Err(Error::Empty {
            source_name: source_name.to_string(),
        });
    }
    let mut current = [0.0; 2];
    let mut subpath_start = [0.0; 2];
    let mut command: Option<u8> = None;
    // The previous segment's second control point, for S/s (cubic) and T/t (quadratic).
    let mut last_cubic: Option<[f64; 2]> = None;
    let mut last_quadratic: Option<[f64; 2]> = None;
    let mut segments = 0usize;
    while !lexer.at_end() {
        let start = lexer.pos;
        let byte = lexer.bytes[start];
        let cmd = if byte.is_ascii_alphabetic() {
            if !b"MmLlHhVvCcSsQqTtAaZz".contains(&byte) {
                let command = d[start..].chars().next().unwrap_or('?');
                return Err(Error::UnsupportedSvgCommand {
                    source_name: source_name.to_string(),
                    command,
                    position: lexer.position(start),
                });
            }
            lexer.pos += 1;
            if command.is_none() && !matches!(byte, b'M' | b'm') {
                return Err(lexer.syntax(
                    start,
                    format!("path data must start with M or m, found {:?}", byte as char),
                ));
            }
            byte
        } else if lexer.at_number() {
            match command {
                None => {
                    return Err(lexer.syntax(start, "path data must start with M or m".into()));
                }
                Some(b'Z' | b'z') => {
                    return Err(
                        lexer.syntax(start, "a number after Z needs a command first".into())
                    );
                }
                Some(b'M') => b'L',
                Some(b'm') => b'l',
                Some(c) => c,
            }
        } else {
            let found = d[start..].chars().next().unwrap_or('?');
            return Err(lexer.syntax(start, format!("unexpected character {found:?}")));
        };
        let relative = cmd.is_ascii_lowercase();
        let base = if relative { current } else { [0.0; 2] };
        let mut cubic_control = None;
        let mut quadratic_control = None;
        let segment = match cmd.to_ascii_uppercase() {
            b'M' => {
                let p = add(base, lexer.pair()?);
                subpath_start = p;
                Segment::Move(p)
            }
            b'L' => Segment::Line(add(base, lexer.pair()?)),
            b'H' => Segment::Line([lexer.number()? + base[0], current[1]]),
            b'V' => Segment::Line([current[0], lexer.number()? + base[1]]),
            b'C' => {
                let c1 = add(base, lexer.pair()?);
                let c2 = add(base, lexer.pair()?);
                let p = add(base, lexer.pair()?);
                cubic_control = Some(c2);
                Segment::Cubic(c1, c2, p)
            }
            b'S' => {
                let c1 = last_cubic.map_or(current, |c| reflect(c, current));
                let c2 = add(base, lexer.pair()?);
                let p = add(base, lexer.pair()?);
                cubic_control = Some(c2);
                Segment::Cubic(c1, c2, p)
            }
            b'Q' => {
                let c = add(base, lexer.pair()?);
                let p = add(base, lexer.pair()?);
                quadratic_control = Some(c);
                Segment::Quadratic(c, p)
            }
            b'T' => {
                let c = last_quadratic.map_or(current, |q| reflect(q, current));
                let p = add(base, lexer.pair()?);
                quadratic_control = Some(c);
                Segment::Quadratic(c, p)
            }
            b'A' => {
                let radii = [lexer.number()?, lexer.number()?];
                lexer.skip();
                let rotation_at = lexer.pos;
                let rotation_degrees = lexer.number()?;
                if rotation_degrees.abs() > MAX_ROTATION_DEGREES {
                    return Err(lexer.syntax(
                        rotation_at,
                        format!(
                            "the arc rotation {rotation_degrees:e} (degrees) is beyond +-1e9, too large for f64 to keep the angle (usvg and this reader would draw different ellipses); write it within -360..360"
                        ),
                    ));
                }
                let large_arc = lexer.flag()?;
                let sweep = lexer.flag()?;
                let end = add(base, lexer.pair()?);
                let arc = Arc {
                    radii,
                    rotation_degrees,
                    large_arc,
                    sweep,
                    end,
                };
                if let Some(frame) = arc_frame(current, &arc) {
                    let radius = frame.rx.max(frame.ry);
                    let chord = (end[0] - current[0]).hypot(end[1] - current[1]);
                    if radius.is_nan() || radius > MAX_RADIUS_PER_CHORD * chord {
                        return Err(lexer.syntax(
                            start,
                            format!(
                                "the arc's radius {radius:e} is over 1e12 times the distance between its ends ({chord:e}): f64 cannot tell its ends apart on so large an ellipse (usvg draws nothing for it); write a line, or a smaller radius"
                            ),
                        ));
                    }
                }
                Segment::Arc(arc)
            }
            _ => Segment::Close(subpath_start),
        };
        let step = Step {
            byte: start,
            command: cmd,
            from: current,
            segment,
        };
        let (points, count) = segment.points();
        if let Some((value, bound)) = first_beyond(&points[..count], bound) {
            return Err(point_too_large(d, source_name, &step, value, bound));
        }
        segments += 1;
        if segments > MAX_SEGMENTS {
            return Err(Error::TooManySegments {
                source_name: source_name.to_string(),
                segments,
                max: MAX_SEGMENTS,
            });
        }
        visit(&step)?;
        current = segment.end();
        last_cubic = cubic_control;
        last_quadratic = quadratic_control;
        command = Some(cmd);
    }
    Ok(())
}

/// Checks path data in a document: the grammar, every number and point within
/// [`DOCUMENT_BOUND`] (an arc's samples included: usvg turns arcs into cubics in f32), and
/// no arc usvg would turn into more than [`MAX_ARC_CUBICS`] cubics. Returns what drawing
/// it costs usvg.
fn check_path_data(d: &str, source_name: &str) -> Result<Load> {
    let mut scratch = Vec::new();
    let mut load = Load::default();
    let result = walk_path_data(d, source_name, DOCUMENT_BOUND, &mut |step| {
        load.segments += 1.0;
        let Segment::Arc(arc) = &step.segment else {
            return Ok(());
        };
        scratch.clear();
        sample_arc(&mut scratch, step.from, arc, SEGMENT_SAMPLES);
        if let Some((value, bound)) = first_beyond(&scratch, DOCUMENT_BOUND) {
            return Err(point_too_large(d, source_name, step, value, bound));
        }
        let smaller = arc.radii[0].abs().min(arc.radii[1].abs());
        if step.from != arc.end && smaller > 0.0 && smaller <= KURBO_LINE_RADIUS {
            return Err(Error::SvgAttribute {
                source_name: source_name.to_string(),
                attribute: "d".into(),
                value: cut(d, 60),
                message: format!(
                    "the arc at character {} has radius {smaller:e}: {}",
                    char_position(d, step.byte),
                    TINY_ARC
                ),
            });
        }
        if let Some(frame) = arc_frame(step.from, arc) {
            let radius = frame.rx.max(frame.ry);
            let cubics = turn_cubics(radius);
            if cubics.is_nan() || cubics > MAX_ARC_CUBICS {
                return Err(Error::SvgAttribute {
                    source_name: source_name.to_string(),
                    attribute: "d".into(),
                    value: cut(d, 60),
                    message: format!(
                        "the arc at character {} has radius {radius:e} (scaled up to reach its end point where too small): {}",
                        char_position(d, step.byte),
                        too_many_cubics(cubics)
                    ),
                });
            }
            load.segments += cubics - 1.0;
            load.work += cubics * cubics;
        }
        Ok(())
    });
    match result {
        Ok(()) => Ok(load),
        // Empty path data draws nothing, and is not an error.
        Err(Error::Empty { .. }) => Ok(Load::default()),
        Err(error) => Err(error),
    }
}

fn path_data_to_points(d: &str, source_name: &str) -> Result<Vec<[f64; 2]>> {
    // A first pass counts the curved segments (and finds any error) so that a path of very
    // many of them is sampled within MAX_DENSE_POINTS.
    let mut curved = 0usize;
    walk_path_data(d, source_name, COORDINATE_BOUND, &mut |step| {
        curved += usize::from(matches!(
            step.segment,
            Segment::Quadratic(..) | Segment::Cubic(..) | Segment::Arc(_)
        ));
        Ok(())
    })?;
    let samples = samples_per_segment(curved);
    let mut out: Vec<[f64; 2]> = Vec::new();
    let mut subpaths = 0usize;
    let mut ends_closed = false;
    walk_path_data(d, source_name, COORDINATE_BOUND, &mut |step| {
        let before = out.len();
        match &step.segment {
            Segment::Move(p) => {
                if out.last() != Some(p) {
                    out.push(*p);
                }
                subpaths += 1;
            }
            Segment::Line(p) => out.push(*p),
            Segment::Quadratic(c, p) => sample_quadratic(&mut out, step.from, *c, *p, samples),
            Segment::Cubic(c1, c2, p) => sample_cubic(&mut out, step.from, *c1, *c2, *p, samples),
            Segment::Arc(arc) => sample_arc(&mut out, step.from, arc, samples),
            Segment::Close(start) => {
                if out.last() != Some(start) {
                    out.push(*start);
                }
            }
        }
        ends_closed = matches!(step.segment, Segment::Close(_));
        // End and control points are checked; samples can still go beyond: an arc bulging
        // past the bound, or rounding on it.
        if let Some((value, bound)) = first_beyond(&out[before..], COORDINATE_BOUND) {
            return Err(point_too_large(d, source_name, step, value, bound));
        }
        Ok(())
    })?;
    finish(out, subpaths == 1 && ends_closed, source_name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::{arc_length, detect_closed};

    fn length(d: &str) -> f64 {
        let p = parse_svg_path_data(d).unwrap();
        let closed = detect_closed(&p).closed;
        arc_length(&p, closed)
    }

    #[test]
    fn lines_absolute_relative_and_implicit() {
        // Equidistant resampling cuts each corner by at most (2 - sqrt 2) * spacing.
        let corner = (2.0 - 2f64.sqrt()) * 20.0 / (SVG_SAMPLES - 1) as f64;
        assert!((length("M0 0 L10 0 10 10") - 20.0).abs() < corner);
        assert!((length("m0,0 l10,0 0,10") - 20.0).abs() < corner);
        assert!((length("M0 0 10 0 10 10") - 20.0).abs() < corner);
        assert!((length("M0 0 H10 V10 h-10 z") - 40.0).abs() < 4.0 * corner);
        // No corner: exact.
        assert!((length("M0-0L1e1-0l1e1.0") - 20.0).abs() < 1e-9);
        let p = parse_svg_path_data("M0 0 L10 0 L10 10").unwrap();
        assert_eq!(p.len(), SVG_SAMPLES);
        // y flipped: the last point (10, 10) in SVG is (10, -10) here.
        let last = p[p.len() - 1];
        assert!((last[0] - 10.0).abs() < 1e-12 && (last[1] + 10.0).abs() < 1e-12);
    }

    #[test]
    fn closed_square_has_no_repeated_point() {
        let p = parse_svg_path_data("M0 0 H10 V10 H0 Z").unwrap();
        assert_eq!(p.len(), SVG_SAMPLES);
        assert!(detect_closed(&p).closed);
        assert_ne!(p[0], p[p.len() - 1]);
    }

    #[test]
    fn arcs_and_curves() {
        // A circle of radius 5 from two arcs.
        let l = length("M0 0 A5 5 0 0 1 10 0 A5 5 0 0 1 0 0 Z");
        assert!((l - 10.0 * PI).abs() < 0.02, "{l}");
        // Compact flags.
        let l2 = length("M0 0a5 5 0 0110 0a5 5 0 0 1-10 0z");
        assert!((l2 - l).abs() < 1e-9, "{l2} vs {l}");
        // A cubic whose control points lie on the chord is a straight line.
        assert!((length("M0 0 C 3 0 7 0 10 0") - 10.0).abs() < 1e-9);
        // S reflects the previous control point, T the previous quadratic control.
        let s = parse_svg_path_data("M0 0 C0 10 10 10 10 0 S20 -10 20 0").unwrap();
        assert!(s.iter().any(|p| p[1] > 7.0) && s.iter().any(|p| p[1] < -7.0));
        let t = parse_svg_path_data("M0 0 Q5 10 10 0 T20 0").unwrap();
        assert!(t.iter().any(|p| p[1] < -4.0) && t.iter().any(|p| p[1] > 4.0));
        // An oversized radius is scaled up to reach the end point: a half circle.
        assert!((length("M0 0 A1 1 0 0 1 10 0") - 5.0 * PI).abs() < 0.02);
    }

    #[test]
    fn errors() {
        let e = parse_svg_path_data("M0 0 L10 0 R 5 5").unwrap_err();
        assert!(
            matches!(
                e,
                Error::UnsupportedSvgCommand {
                    command: 'R',
                    position: 12,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("'R'"));
        assert!(matches!(
            parse_svg_path_data("L0 0 1 1").unwrap_err(),
            Error::SvgSyntax { position: 1, .. }
        ));
        assert!(matches!(
            parse_svg_path_data("M0 0 L1").unwrap_err(),
            Error::SvgSyntax { .. }
        ));
        assert!(matches!(
            parse_svg_path_data("M0 0 A1 1 0 2 0 1 1").unwrap_err(),
            Error::SvgSyntax { .. }
        ));
        assert!(matches!(
            parse_svg_path_data("  ").unwrap_err(),
            Error::Empty { .. }
        ));
        assert!(matches!(
            parse_svg_path_data("M1 1 L1 1 1 1").unwrap_err(),
            Error::ZeroLength { .. }
        ));
        assert!(matches!(
            parse_svg("<svg><rect/></svg>", "x.svg").unwrap_err(),
            Error::SvgNoPath { .. }
        ));
    }

    /// A document around `body`, read with `id` (or the first shape).
    fn read(body: &str, id: Option<&str>) -> Result<SvgCurve> {
        let text = format!(r#"<svg xmlns="http://www.w3.org/2000/svg">{body}</svg>"#);
        read_doc(&text, id)
    }

    fn read_doc(text: &str, id: Option<&str>) -> Result<SvgCurve> {
        let options = SvgOptions {
            path_id: id.map(str::to_string),
        };
        parse_svg_with(text, "t.svg", &options)
    }

    fn near(a: [f64; 2], b: [f64; 2], tolerance: f64) -> bool {
        (a[0] - b[0]).abs() <= tolerance && (a[1] - b[1]).abs() <= tolerance
    }

    /// Distance from `p` to the polyline through `vertices`.
    fn distance_to_polyline(p: [f64; 2], vertices: &[[f64; 2]]) -> f64 {
        vertices
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy))
                    .clamp(0.0, 1.0);
                (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Every point on the polyline, the ends kept, and its length short only by the
    /// corners the equidistant resampling cuts.
    fn assert_traces_open(points: &[[f64; 2]], vertices: &[[f64; 2]], tolerance: f64) {
        assert_eq!(points.len(), SVG_SAMPLES);
        assert!(!detect_closed(points).closed);
        let (first, last) = (points[0], points[points.len() - 1]);
        assert!(near(first, vertices[0], tolerance), "{first:?}");
        assert!(
            near(last, vertices[vertices.len() - 1], tolerance),
            "{last:?}"
        );
        for &p in points {
            let d = distance_to_polyline(p, vertices);
            assert!(d <= tolerance, "{p:?} is {d} off the polyline");
        }
        let expected = arc_length(vertices, false);
        let corners = (vertices.len() - 2) as f64;
        let spacing = expected / (SVG_SAMPLES - 1) as f64;
        let found = arc_length(points, false);
        assert!(
            found <= expected + tolerance && found >= expected - corners * spacing,
            "{found} vs {expected}"
        );
    }

    #[test]
    fn group_transforms_are_applied() {
        // rotate(90) maps (x, y) to (-y, x), then the translation: (10 - y, 5 + x).
        // (0,0) -> (10,5), (10,0) -> (10,15), (10,10) -> (0,15); y is then negated.
        let curve = read(
            r#"<g transform="translate(10,5) rotate(90)">
                 <path d="M0 0 L10 0 L10 10" fill="none" stroke="black"/></g>"#,
            None,
        )
        .unwrap();
        assert_eq!(curve.units, None);
        let expected = [[10.0, -5.0], [10.0, -15.0], [0.0, -15.0]];
        // f32 in usvg: cos(90 degrees) is not exactly 0.
        assert_traces_open(&curve.points, &expected, 1e-5);
        // The corner itself is cut by at most one sample spacing.
        let spacing = 20.0 / (SVG_SAMPLES - 1) as f64;
        assert!(
            curve
                .points
                .iter()
                .any(|&p| near(p, [10.0, -15.0], spacing))
        );

        // Nested: the group's scale after the element's own translation.
        let curve = read(
            r#"<g transform="scale(2,3)"><path transform="translate(1 0)" d="M0 0 L4 0 L4 1"/></g>"#,
            None,
        )
        .unwrap();
        assert_traces_open(
            &curve.points,
            &[[2.0, 0.0], [10.0, 0.0], [10.0, -3.0]],
            1e-9,
        );
    }

    #[test]
    fn polyline_is_open_and_keeps_its_ends() {
        let curve = read(
            r#"<polyline points="0,0 10,0 10,10 20,10" fill="none" stroke="black"/>"#,
            None,
        )
        .unwrap();
        let expected = [[0.0, 0.0], [10.0, 0.0], [10.0, -10.0], [20.0, -10.0]];
        assert_traces_open(&curve.points, &expected, 1e-9);
        assert_eq!(curve.points[0], [0.0, 0.0]);
        assert_eq!(curve.points[SVG_SAMPLES - 1], [20.0, -10.0]);
    }

    #[test]
    fn ellipse_and_circle_are_closed_and_on_the_curve() {
        // usvg replaces each quarter of an ellipse by one cubic Bezier (kurbo, tolerance 0.1
        // user units): radial error up to about 2.7e-4 of the radius, so the ellipse equation
        // is off by up to about 5.4e-4. The 64 samples per cubic joined by chords, which the
        // resampling interpolates, add at most (pi/2/64)^2/4 = 1.5e-4. An equation within
        // 1e-6 cannot hold after that approximation; 1e-3 still catches any misplaced centre,
        // radius, transform or flip (those are off by order 1).
        let tolerance = 1e-3;
        let curve = read(r#"<ellipse cx="30" cy="20" rx="25" ry="10"/>"#, None).unwrap();
        let p = &curve.points;
        assert_eq!(p.len(), SVG_SAMPLES);
        assert!(detect_closed(p).closed);
        assert_ne!(p[0], p[SVG_SAMPLES - 1]);
        let mut worst: f64 = 0.0;
        for q in p {
            // Undo the flip: SVG y = -y.
            let (u, v) = ((q[0] - 30.0) / 25.0, (-q[1] - 20.0) / 10.0);
            worst = worst.max((u * u + v * v - 1.0).abs());
        }
        assert!(worst <= tolerance, "ellipse equation off by {worst}");
        // The whole ellipse, not an arc of it: every quadrant is reached.
        let (min_x, max_x) = p
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q[0]), b.max(q[0])));
        let (min_y, max_y) = p
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q[1]), b.max(q[1])));
        assert!((min_x - 5.0).abs() < 0.01 && (max_x - 55.0).abs() < 0.01);
        assert!((min_y + 30.0).abs() < 0.01 && (max_y + 10.0).abs() < 0.01);
        // Ramanujan's perimeter.
        let (a, b) = (25.0, 10.0);
        let h = ((a - b) / (a + b)) * ((a - b) / (a + b));
        let perimeter = PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
        let found = arc_length(p, true);
        assert!(
            ((found - perimeter) / perimeter).abs() < tolerance,
            "{found}"
        );

        // A circle under a transform: radius 5 scaled to 10, centre moved to (100, 0).
        let curve = read(
            r#"<g transform="translate(100 0) scale(2)"><circle cx="0" cy="0" r="5"/></g>"#,
            None,
        )
        .unwrap();
        assert!(detect_closed(&curve.points).closed);
        for q in &curve.points {
            let r = (q[0] - 100.0).hypot(q[1]);
            assert!(((r / 10.0).powi(2) - 1.0).abs() <= tolerance, "{q:?}");
        }
    }

    #[test]
    fn rect_is_a_closed_rectangle() {
        let curve = read(r#"<rect x="5" y="10" width="20" height="8"/>"#, None).unwrap();
        let p = &curve.points;
        assert_eq!(p.len(), SVG_SAMPLES);
        assert!(detect_closed(p).closed);
        assert_ne!(p[0], p[SVG_SAMPLES - 1]);
        let outline = [
            [5.0, -10.0],
            [25.0, -10.0],
            [25.0, -18.0],
            [5.0, -18.0],
            [5.0, -10.0],
        ];
        for &q in p {
            assert!(distance_to_polyline(q, &outline) < 1e-9, "{q:?}");
        }
        // Sides hit exactly, corners cut by at most a spacing.
        let spacing = 56.0 / SVG_SAMPLES as f64;
        assert!(p.iter().any(|q| q[0] == 5.0) && p.iter().any(|q| q[0] == 25.0));
        assert!(p.iter().any(|q| q[1] == -10.0) && p.iter().any(|q| q[1] == -18.0));
        let length = arc_length(p, true);
        assert!(
            length <= 56.0 + 1e-9 && length >= 56.0 - 4.0 * spacing,
            "{length}"
        );
        for corner in &outline[..4] {
            assert!(p.iter().any(|&q| near(q, *corner, spacing)), "{corner:?}");
        }

        // Rounded corners: 2 (w + h) - 8 r + 2 pi r.
        let curve = read(r#"<rect x="0" y="0" width="20" height="10" rx="3"/>"#, None).unwrap();
        let expected = 60.0 - 24.0 + 6.0 * PI;
        let found = arc_length(&curve.points, true);
        assert!(
            ((found - expected) / expected).abs() < 1e-3,
            "{found} vs {expected}"
        );
    }

    #[test]
    fn other_basic_shapes() {
        // polygon: closed, on its outline.
        let curve = read(r#"<polygon points="0,0 10,0 0,10"/>"#, None).unwrap();
        assert!(detect_closed(&curve.points).closed);
        let outline = [[0.0, 0.0], [10.0, 0.0], [0.0, -10.0], [0.0, 0.0]];
        for &q in &curve.points {
            assert!(distance_to_polyline(q, &outline) < 1e-9, "{q:?}");
        }
        // A line has two distinct points, too few for a curve (as "M0 0 L10 0" is).
        let e = read(
            r#"<line x1="0" y1="0" x2="10" y2="0" stroke="black"/>"#,
            None,
        )
        .unwrap_err();
        assert!(matches!(e, Error::TooFewPoints { distinct: 2, .. }), "{e}");
    }

    const PICK: &str = r#"<path id="first" d="M0 0 L1 0 L1 1"/>
        <g id="pair" transform="translate(100,0)">
          <path d="M0 0 L10 0"/><path id="inner" d="M0 10 L10 10 L10 20"/>
        </g>
        <path id="wanted" d="M0 0 L99 0 L99 99"/>
        <defs><linearGradient id="shade"/></defs><text id="label">A</text>"#;

    #[test]
    fn picks_the_element_with_the_id() {
        let first = read(PICK, None).unwrap();
        assert_eq!(first.points[SVG_SAMPLES - 1], [1.0, -1.0]);
        let wanted = read(PICK, Some("wanted")).unwrap();
        assert_traces_open(
            &wanted.points,
            &[[0.0, 0.0], [99.0, 0.0], [99.0, -99.0]],
            1e-9,
        );
        // A path inside a group keeps the group's transform.
        let inner = read(PICK, Some("inner")).unwrap();
        assert_traces_open(
            &inner.points,
            &[[100.0, -10.0], [110.0, -10.0], [110.0, -20.0]],
            1e-9,
        );
        // A group: its paths joined in order, the jump a straight segment.
        let pair = read(PICK, Some("pair")).unwrap();
        assert_traces_open(
            &pair.points,
            &[
                [100.0, 0.0],
                [110.0, 0.0],
                [100.0, -10.0],
                [110.0, -10.0],
                [110.0, -20.0],
            ],
            1e-9,
        );
        // <use>: the referenced shape where the <use> puts it; not drawn in <defs> itself.
        let used = r##"<defs><path id="shape" d="M0 0 L4 0 L4 4"/></defs>
            <use id="copy" href="#shape" x="5" y="1"/>"##;
        let copy = read(used, Some("copy")).unwrap();
        assert_traces_open(&copy.points, &[[5.0, -1.0], [9.0, -1.0], [9.0, -5.0]], 1e-9);
        assert_eq!(read(used, None).unwrap(), copy);
    }

    #[test]
    fn missing_id_names_it_and_lists_the_ids() {
        let e = read(PICK, Some("nope")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.svg: no SVG element with id \"nope\" (ids present: first, pair, inner, wanted)"
        );
        assert!(
            matches!(&e, Error::SvgIdNotFound { id, ids, .. } if id == "nope" && ids.len() == 4)
        );
        // Present but drawing nothing: said so, with the tag.
        for (id, tag) in [("shade", "linearGradient"), ("label", "text")] {
            let e = read(PICK, Some(id)).unwrap_err();
            assert!(
                matches!(&e, Error::SvgIdNotDrawn { element, ids, .. } if element == tag && ids.len() == 4),
                "{e}"
            );
            assert!(e.to_string().contains(&format!("<{tag}>")), "{e}");
        }
        // No ids at all.
        let e = read(r#"<path d="M0 0 L1 0 L1 1"/>"#, Some("x")).unwrap_err();
        assert!(e.to_string().ends_with("(ids present: none)"), "{e}");
    }

    #[test]
    fn physical_sizes_give_points_in_that_unit() {
        let svg = |size: &str, body: &str| {
            format!(r#"<svg xmlns="http://www.w3.org/2000/svg" {size}>{body}</svg>"#)
        };
        let text = svg(
            r#"width="50mm" height="20mm" viewBox="0 0 100 40""#,
            r#"<path d="M0 0 L100 0 L100 40"/>"#,
        );
        let curve = read_doc(&text, None).unwrap();
        let units = curve.units.clone().unwrap();
        assert_eq!(units.unit, "mm");
        assert!((units.per_user_unit - 0.5).abs() < 1e-6, "{units:?}");
        // f32 page size in usvg: 50 mm is 188.97638 px.
        assert_traces_open(
            &curve.points,
            &[[0.0, 0.0], [50.0, 0.0], [50.0, -20.0]],
            1e-4,
        );
        let width = curve.points.iter().fold(0.0f64, |m, p| m.max(p[0]));
        assert!((width - 50.0).abs() < 1e-4, "{width}");

        // Whatever the viewBox: page coordinates, from the top-left corner.
        let text = svg(
            r#"width="50mm" height="20mm" viewBox="-50 -20 100 40""#,
            r#"<path d="M-50 -20 L50 -20 L50 20"/>"#,
        );
        let curve = read_doc(&text, None).unwrap();
        assert_traces_open(
            &curve.points,
            &[[0.0, 0.0], [50.0, 0.0], [50.0, -20.0]],
            1e-4,
        );

        // Inches; points (96 px = 72 pt) without a viewBox, where a user unit is a px.
        let text = svg(
            r#"width="2in" height="1in" viewBox="0 0 200 100""#,
            r#"<path d="M0 0 L200 0 L200 100"/>"#,
        );
        let curve = read_doc(&text, None).unwrap();
        let units = curve.units.clone().unwrap();
        assert_eq!(units.unit, "in");
        assert!((units.per_user_unit - 0.01).abs() < 1e-8, "{units:?}");
        assert_traces_open(&curve.points, &[[0.0, 0.0], [2.0, 0.0], [2.0, -1.0]], 1e-6);
        let text = svg(
            r#"width="100pt" height="50pt""#,
            r#"<path d="M0 0 L96 0 L96 48"/>"#,
        );
        let curve = read_doc(&text, None).unwrap();
        let units = curve.units.clone().unwrap();
        assert_eq!(units.unit, "pt");
        assert!((units.per_user_unit - 0.75).abs() < 1e-8, "{units:?}");
        assert_traces_open(
            &curve.points,
            &[[0.0, 0.0], [72.0, 0.0], [72.0, -36.0]],
            1e-4,
        );
    }

    #[test]
    fn unitless_sizes_keep_user_units() {
        let body = r#"<path d="M10 10 L110 10 L110 50"/>"#;
        let expected = [[10.0, -10.0], [110.0, -10.0], [110.0, -50.0]];
        for size in [
            r#"width="200px" height="80px" viewBox="0 0 100 40""#,
            r#"width="200" height="80" viewBox="0 0 100 40""#,
            // Aspect ratios that differ: centred (meet), cut (slice) or stretched (none).
            r#"width="300" height="80" viewBox="0 0 100 40""#,
            r#"width="300" height="80" viewBox="0 0 100 40" preserveAspectRatio="xMaxYMin slice""#,
            r#"width="300" height="80" viewBox="0 0 100 40" preserveAspectRatio="none""#,
            r#"viewBox="10 10 100 40""#,
            r#"width="100%" height="100%" viewBox="5 5 100 40""#,
            r#"width="120" height="60""#,
            "",
        ] {
            let text = format!(r#"<svg xmlns="http://www.w3.org/2000/svg" {size}>{body}</svg>"#);
            let curve = read_doc(&text, None).unwrap();
            assert_eq!(curve.units, None, "{size}");
            assert_traces_open(&curve.points, &expected, 1e-4);
        }
        // Mixed physical and px: not physical.
        let text = r#"<svg width="50mm" height="80px" viewBox="0 0 100 40"><path d="M0 0 L1 0 L1 1"/></svg>"#;
        assert_eq!(read_doc(text, None).unwrap().units, None);
    }

    #[test]
    fn malformed_documents_are_errors() {
        for text in [
            "<svg><path d='M0 0 L10 0 L10 10'/>",
            "<svg><path d='M0 0 L10 0 L10 10'></svg>",
            "not XML at all",
            "<svg><path d=M0/></svg>",
        ] {
            let e = read_doc(text, None).unwrap_err();
            assert!(matches!(e, Error::SvgDocument { .. }), "{text}: {e}");
            let message = e.to_string();
            assert!(
                message.starts_with("t.svg: cannot read the SVG document: ") && message.len() > 40,
                "{message}"
            );
        }
        // usvg's own refusal: a zero width.
        let e = read_doc(
            r#"<svg width="0" height="10"><path d="M0 0 L1 0 L1 1"/></svg>"#,
            None,
        )
        .unwrap_err();
        assert!(e.to_string().contains("invalid size"), "{e}");
        // Well-formed XML but not SVG.
        for (text, root) in [
            ("<html/>", "<html>"),
            (
                "<a:svg xmlns:a='urn:x'><a:path d='M0 0 L1 0 L1 1'/></a:svg>",
                "<svg> in namespace urn:x",
            ),
        ] {
            let e = read_doc(text, None).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!(
                    "t.svg: cannot read the SVG document: the root element is {root}, not SVG's <svg>"
                )
            );
        }
        // SVG, but no shape.
        for text in ["<svg/>", "<svg><text>A</text></svg>"] {
            assert!(
                matches!(read_doc(text, None).unwrap_err(), Error::SvgNoPath { .. }),
                "{text}"
            );
        }
        // Bad path data in a document: an error naming the path and the character, not a
        // curve cut short where a browser would stop drawing.
        let e = read(r#"<path id="p" d="M0 0 L10 0 L10 10 R 5 5"/>"#, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.svg <path id=\"p\">: unsupported SVG path command 'R' at character 19 of the path data"
        );
        let e = read(r#"<path d="M0 0 L10 0"/><path d="M0 0 Q"/>"#, None).unwrap_err();
        assert!(e.to_string().starts_with("t.svg <path> number 2: "), "{e}");
        assert!(matches!(
            read_doc(" \n", None).unwrap_err(),
            Error::Empty { .. }
        ));
    }

    const ENTITY_PATH: &str = r#"<?xml version="1.0"?>
        <!DOCTYPE svg [<!ENTITY p "<path d='M0 0 L5 0 L5 5'/>">]>
        <svg><rect width="9" height="9"/>&p;<path d='M0 0 L1 0 L1 1'/></svg>"#;

    #[test]
    fn deep_documents_parse_on_a_small_stack() {
        // Regression: 1000 nested groups overflowed a 2 MiB test thread in a release build.
        let text = format!(
            "<svg>{}<path d='M0 0 L1 0 L1 1'/>{}</svg>",
            r#"<g transform="translate(1 0)">"#.repeat(1000),
            "</g>".repeat(1000)
        );
        let curve = std::thread::Builder::new()
            .stack_size(256 << 10)
            .spawn(move || read_doc(&text, None))
            .unwrap()
            .join()
            .unwrap()
            .unwrap();
        assert!(near(curve.points[0], [1000.0, 0.0], 1e-9));
    }

    #[test]
    fn odd_documents_do_not_panic() {
        let nested = |depth: usize| {
            format!(
                "<svg>{}<path d='M0 0 L1 0 L1 1'/>{}</svg>",
                r#"<g transform="translate(1 0)">"#.repeat(depth),
                "</g>".repeat(depth)
            )
        };
        // Deeper than usvg's limit (1024 levels): its error, not a stack overflow.
        let deep = nested(3000);
        assert!(matches!(
            read_doc(&deep, None).unwrap_err(),
            Error::SvgDocument { .. }
        ));
        // Within it: every level's transform applied.
        let curve = read_doc(&nested(1000), None).unwrap();
        assert!(
            near(curve.points[0], [1000.0, 0.0], 1e-9),
            "{:?}",
            curve.points[0]
        );
        let laughs = r#"<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa">
            <!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">
            <!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;"><!ENTITY e "&d;&d;&d;&d;&d;&d;&d;&d;&d;&d;">
            <!ENTITY f "&e;&e;&e;&e;&e;&e;&e;&e;&e;&e;"><!ENTITY g "&f;&f;&f;&f;&f;&f;&f;&f;&f;&f;">]>
            <svg><text>&g;</text></svg>"#;
        let documents = [
            deep.as_str(),
            laughs,
            r##"<svg><use id="u" href="#u"/><path d="M0 0 L1 0 L1 1"/></svg>"##,
            r#"<svg><image href="/dev/zero" width="10" height="10"/><path d="M0 0 L1 0 L1 1"/></svg>"#,
            r#"<svg><path d="M0 0 L1e39 0 L1e39 1e39"/></svg>"#,
            r#"<svg><path d="M0 0 L1e30 0 L1e30 1e30" transform="scale(1e30)"/></svg>"#,
            r#"<svg><path d="M0 0 L1 0 L1 1" transform="scale(0)"/></svg>"#,
            r#"<svg><path d="M0 0 L1 0 L1 1" transform="matrix(NaN 0 0 1 0 0)"/></svg>"#,
            r#"<svg><path d="M0 0 L nonsense"/></svg>"#,
            r#"<svg viewBox="0 0 0 0" width="-5mm"><path d="M0 0 L1 0 L1 1"/></svg>"#,
            r#"<svg width="1e-40mm" height="1e40mm" viewBox="0 0 1 1"><path d="M0 0 L1 0 L1 1"/></svg>"#,
            r#"<svg><circle r="-1"/><ellipse rx="1e-45" ry="1"/><rect width="1" height="0"/></svg>"#,
            r#"<svg><polyline points="1"/><polygon points="0,0 1,1 NaN"/></svg>"#,
            "<svg><path d='M0 0 L1 0 L1 1' style='display:none'/></svg>",
            "<a:svg xmlns:a='urn:other'><a:path d='M0 0 L1 0 L1 1'/></a:svg>",
            ENTITY_PATH,
            "<svg><path d='M0 0 L1 0 L1 1'/><path id='' d='M5 5 L6 5 L6 6'/></svg>",
        ];
        for text in documents {
            for id in [None, Some("u"), Some("")] {
                let _ = read_doc(text, id);
            }
        }
        // Beside a self-referencing <use> and an image of /dev/zero (never read), the path.
        for text in &documents[2..4] {
            assert!(read_doc(text, None).is_ok(), "{text}");
        }
        // A <path> from an entity is not tagged (its text is in the DTD); the next one is.
        let curve = read_doc(ENTITY_PATH, None).unwrap();
        assert_traces_open(&curve.points, &[[0.0, 0.0], [1.0, 0.0], [1.0, -1.0]], 1e-9);
        // An empty id names nothing (usvg gives id-less nodes the id "").
        let e = read_doc(documents[documents.len() - 1], Some("")).unwrap_err();
        assert!(matches!(e, Error::SvgIdNotFound { .. }), "{e}");
    }

    #[test]
    fn default_pick_is_the_first_path_element() {
        // A page background first, as in LinkSmith's solution pictures.
        let curve = read(
            r#"<defs><pattern id="hatch" width="1" height="1"><line x2="1" stroke="black"/></pattern></defs>
               <rect fill="white" width="100" height="50"/>
               <g class="paths" fill="none"><path stroke="black" d="M0 0 L10 0 L10 10"/></g>"#,
            None,
        )
        .unwrap();
        assert_traces_open(
            &curve.points,
            &[[0.0, 0.0], [10.0, 0.0], [10.0, -10.0]],
            1e-9,
        );
        // Not a path in <defs>, nor a hidden one; a later shape does not count either.
        let curve = read(
            r#"<defs><path d="M0 0 L99 0 L99 99"/></defs><circle r="3"/>
               <path d="M0 0 L7 0 L7 7" display="none"/><path d="M1 1 L2 1 L2 2"/><rect width="9" height="9"/>"#,
            None,
        )
        .unwrap();
        assert_traces_open(
            &curve.points,
            &[[1.0, -1.0], [2.0, -1.0], [2.0, -2.0]],
            1e-9,
        );
        // An id that looks like the tags added to find <path> elements changes nothing.
        let curve = read(
            r#"<rect id="linksmith-path-0" width="9" height="9"/><rect id="__linksmith-path-0" width="9" height="9"/>
               <path d="M1 1 L2 1 L2 2"/>"#,
            None,
        )
        .unwrap();
        assert_traces_open(
            &curve.points,
            &[[1.0, -1.0], [2.0, -1.0], [2.0, -2.0]],
            1e-9,
        );
        // No <path>: the first shape.
        let curve = read(
            r#"<circle cx="50" r="3"/><polyline points="0,0 1,0 1,1"/>"#,
            None,
        )
        .unwrap();
        assert!(
            curve
                .points
                .iter()
                .all(|p| ((p[0] - 50.0).hypot(p[1]) - 3.0).abs() < 3e-3)
        );
    }

    #[test]
    fn finds_first_path_element() {
        let doc = r#"<?xml version="1.0"?>
<!-- <path d="M0 0 L1 1"/> -->
<svg xmlns="http://www.w3.org/2000/svg"><pathology/>
  <path id='a' stroke="black" d='M0 0 L10 0 L10 10'/>
  <path d="M0 0 L99 0 L99 99"/>
</svg>"#;
        let p = parse_svg(doc, "doc.svg").unwrap();
        let last = p[p.len() - 1];
        assert!((last[0] - 10.0).abs() < 1e-12, "{last:?}");
    }
}
