//! SVG path data: `M L H V C S Q T A Z`, absolute (upper case) and relative (lower case),
//! with implicit repeated commands (extra coordinate sets repeat the command; after `M`/`m`
//! they are `L`/`l`), numbers in every SVG form (`-1-2`, `.5.5`, `1e-3`) and compact arc
//! flags (`a1 1 0 0110 10`).
//!
//! Sampling: every curved segment (Bezier or arc) is sampled at [`SEGMENT_SAMPLES`] points
//! uniform in its parameter, straight segments by their end points; the resulting dense
//! polyline is then resampled to [`SVG_SAMPLES`] points equidistant along its arc length
//! (as a closed curve, with no repeated end point, when the path is one subpath ended by
//! `Z`). Several subpaths are joined in order, the jump between them becoming a straight
//! segment. SVG's y axis points down, so y is negated: the curve appears upright.
//!
//! [`parse_svg`] reads the `d` attribute of the first `<path>` element of a document;
//! `transform` attributes and other shapes are ignored.

use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::preprocess::resample;

/// Points a parsed SVG path is resampled to.
pub const SVG_SAMPLES: usize = 1000;

/// Samples per curved segment before the arc-length resampling.
pub const SEGMENT_SAMPLES: usize = 64;

/// Parses an SVG document: the first `<path>` element's `d` attribute.
pub fn parse_svg(text: &str, source_name: &str) -> Result<Vec<[f64; 2]>> {
    if text.trim().is_empty() {
        return Err(Error::Empty {
            source_name: source_name.to_string(),
        });
    }
    let d = first_path_data(text).ok_or_else(|| Error::SvgNoPath {
        source_name: source_name.to_string(),
    })?;
    path_data_to_points(&d, source_name)
}

/// Parses SVG path data (the `d` attribute) into points (see the module docs).
pub fn parse_svg_path_data(d: &str) -> Result<Vec<[f64; 2]>> {
    path_data_to_points(d, "SVG path data")
}

/// The `d` attribute of the first `<path>` element outside comments.
fn first_path_data(text: &str) -> Option<String> {
    let mut rest = text;
    loop {
        let open = rest.find('<')?;
        rest = &rest[open..];
        if let Some(after) = rest.strip_prefix("<!--") {
            rest = &after[after.find("-->")? + 3..];
            continue;
        }
        let is_path = rest.strip_prefix("<path").is_some_and(|after| {
            after
                .chars()
                .next()
                .is_some_and(|c| c.is_whitespace() || c == '/' || c == '>')
        });
        if !is_path {
            rest = &rest[1..];
            continue;
        }
        // Walk the attributes of this tag.
        let bytes = rest.as_bytes();
        let mut k = 5;
        loop {
            while k < bytes.len() && bytes[k].is_ascii_whitespace() {
                k += 1;
            }
            if k >= bytes.len() || bytes[k] == b'>' || bytes[k] == b'/' {
                break;
            }
            let name_start = k;
            while k < bytes.len()
                && !matches!(bytes[k], b'=' | b'>' | b'/')
                && !bytes[k].is_ascii_whitespace()
            {
                k += 1;
            }
            let name = &rest[name_start..k];
            while k < bytes.len() && bytes[k].is_ascii_whitespace() {
                k += 1;
            }
            if k < bytes.len() && bytes[k] == b'=' {
                k += 1;
                while k < bytes.len() && bytes[k].is_ascii_whitespace() {
                    k += 1;
                }
                let quote = *bytes.get(k)?;
                if quote != b'"' && quote != b'\'' {
                    return None;
                }
                let value_start = k + 1;
                let value_end = value_start + rest[value_start..].find(quote as char)?;
                if name == "d" {
                    return Some(rest[value_start..value_end].to_string());
                }
                k = value_end + 1;
            } else if k == name_start {
                k += 1;
            }
        }
        rest = &rest[1..];
    }
}

struct Lexer<'a> {
    text: &'a str,
    bytes: &'a [u8],
    pos: usize,
    source_name: &'a str,
}

impl<'a> Lexer<'a> {
    fn position(&self, byte: usize) -> usize {
        self.text[..byte.min(self.text.len())].chars().count() + 1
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
                    None => "expected a number, found the end of the path data".into(),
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
        if !value.is_finite() {
            return Err(self.syntax(start, format!("{text:?} is not a finite number")));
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

fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

fn reflect(point: [f64; 2], about: [f64; 2]) -> [f64; 2] {
    [2.0 * about[0] - point[0], 2.0 * about[1] - point[1]]
}

fn sample_cubic(out: &mut Vec<[f64; 2]>, p0: [f64; 2], c1: [f64; 2], c2: [f64; 2], p3: [f64; 2]) {
    for k in 1..=SEGMENT_SAMPLES {
        let t = k as f64 / SEGMENT_SAMPLES as f64;
        let u = 1.0 - t;
        let (a, b, c, d) = (u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t);
        out.push([
            a * p0[0] + b * c1[0] + c * c2[0] + d * p3[0],
            a * p0[1] + b * c1[1] + c * c2[1] + d * p3[1],
        ]);
    }
}

fn sample_quadratic(out: &mut Vec<[f64; 2]>, p0: [f64; 2], c: [f64; 2], p2: [f64; 2]) {
    for k in 1..=SEGMENT_SAMPLES {
        let t = k as f64 / SEGMENT_SAMPLES as f64;
        let u = 1.0 - t;
        let (a, b, d) = (u * u, 2.0 * u * t, t * t);
        out.push([
            a * p0[0] + b * c[0] + d * p2[0],
            a * p0[1] + b * c[1] + d * p2[1],
        ]);
    }
}

/// Elliptical arc from `p0` to `p1` (SVG implementation notes, endpoint to centre form).
#[allow(clippy::too_many_arguments)]
fn sample_arc(
    out: &mut Vec<[f64; 2]>,
    p0: [f64; 2],
    radii: [f64; 2],
    rotation_degrees: f64,
    large_arc: bool,
    sweep: bool,
    p1: [f64; 2],
) {
    if p0 == p1 {
        return;
    }
    let (mut rx, mut ry) = (radii[0].abs(), radii[1].abs());
    if rx == 0.0 || ry == 0.0 {
        out.push(p1);
        return;
    }
    let phi = rotation_degrees.to_radians();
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
    for k in 1..=SEGMENT_SAMPLES {
        let theta = theta1 + dtheta * k as f64 / SEGMENT_SAMPLES as f64;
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

fn path_data_to_points(d: &str, source_name: &str) -> Result<Vec<[f64; 2]>> {
    let mut lexer = Lexer {
        text: d,
        bytes: d.as_bytes(),
        pos: 0,
        source_name,
    };
    if lexer.at_end() {
        return Err(Error::Empty {
            source_name: source_name.to_string(),
        });
    }
    let mut out: Vec<[f64; 2]> = Vec::new();
    let mut current = [0.0; 2];
    let mut subpath_start = [0.0; 2];
    let mut command: Option<u8> = None;
    // The previous segment's second control point, for S/s (cubic) and T/t (quadratic).
    let mut last_cubic: Option<[f64; 2]> = None;
    let mut last_quadratic: Option<[f64; 2]> = None;
    let mut subpaths = 0usize;
    let mut ends_closed = false;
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
        match cmd.to_ascii_uppercase() {
            b'M' => {
                let p = add(base, lexer.pair()?);
                if out.last() != Some(&p) {
                    out.push(p);
                }
                current = p;
                subpath_start = p;
                subpaths += 1;
                ends_closed = false;
            }
            b'L' => {
                let p = add(base, lexer.pair()?);
                out.push(p);
                current = p;
            }
            b'H' => {
                let x = lexer.number()? + base[0];
                current = [x, current[1]];
                out.push(current);
            }
            b'V' => {
                let y = lexer.number()? + base[1];
                current = [current[0], y];
                out.push(current);
            }
            b'C' => {
                let c1 = add(base, lexer.pair()?);
                let c2 = add(base, lexer.pair()?);
                let p = add(base, lexer.pair()?);
                sample_cubic(&mut out, current, c1, c2, p);
                cubic_control = Some(c2);
                current = p;
            }
            b'S' => {
                let c1 = last_cubic.map_or(current, |c| reflect(c, current));
                let c2 = add(base, lexer.pair()?);
                let p = add(base, lexer.pair()?);
                sample_cubic(&mut out, current, c1, c2, p);
                cubic_control = Some(c2);
                current = p;
            }
            b'Q' => {
                let c = add(base, lexer.pair()?);
                let p = add(base, lexer.pair()?);
                sample_quadratic(&mut out, current, c, p);
                quadratic_control = Some(c);
                current = p;
            }
            b'T' => {
                let c = last_quadratic.map_or(current, |q| reflect(q, current));
                let p = add(base, lexer.pair()?);
                sample_quadratic(&mut out, current, c, p);
                quadratic_control = Some(c);
                current = p;
            }
            b'A' => {
                let radii = [lexer.number()?, lexer.number()?];
                let rotation = lexer.number()?;
                let large_arc = lexer.flag()?;
                let sweep = lexer.flag()?;
                let p = add(base, lexer.pair()?);
                sample_arc(&mut out, current, radii, rotation, large_arc, sweep, p);
                current = p;
            }
            _ => {
                // Z / z
                if out.last() != Some(&subpath_start) {
                    out.push(subpath_start);
                }
                current = subpath_start;
                ends_closed = true;
            }
        }
        if !cmd.eq_ignore_ascii_case(&b'Z') {
            ends_closed = false;
        }
        last_cubic = cubic_control;
        last_quadratic = quadratic_control;
        command = Some(cmd);
    }
    let flipped: Vec<[f64; 2]> = out.iter().map(|p| [p[0], -p[1]]).collect();
    crate::io::validate(&flipped, source_name)?;
    let closed = subpaths == 1 && ends_closed;
    Ok(if closed {
        // The loop's last point repeats the first: resample it as a closed curve.
        resample(&flipped[..flipped.len() - 1], SVG_SAMPLES, true)
    } else {
        resample(&flipped, SVG_SAMPLES, false)
    })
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
