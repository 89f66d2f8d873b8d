//! What a front end says about target curves before any synthesis: a curve's description
//! (`curve info`: closed or open and why, size, units) and the comparison of two curves
//! (`compare`: Chamfer and ordered distance, the best registration).

use anyhow::Context;
use linksmith_curve::preprocess::CLOSED_GAP_RATIO;
use linksmith_curve::{
    OrderedDistancePlan, RawCurve, RegistrationOptions, arc_length, bounding_box, centroid,
    chamfer_distance, detect_closed, normalize, ordered_distance_open, register, resample,
    rms_radius, smooth,
};
use serde::Serialize;

/// The most points a curve may be resampled to.
pub const MAX_RESAMPLED_POINTS: usize = 10_000_000;

/// Axis-aligned bounds.
#[derive(Debug, Clone, Serialize)]
pub struct BoundingBox {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

/// A curve file described (`curve info --json`).
#[derive(Debug, Clone, Serialize)]
pub struct CurveInfo {
    pub file: String,
    pub points: usize,
    pub closed: bool,
    /// "given", or the end-gap test that decided.
    pub closed_reason: String,
    pub end_gap: f64,
    pub median_spacing: f64,
    pub gap_ratio: f64,
    pub gap_ratio_threshold: f64,
    pub arc_length: f64,
    pub bounding_box: BoundingBox,
    pub centroid: [f64; 2],
    pub rms_radius: f64,
    /// The coordinates' unit when the file says (an SVG document sized in mm, in, ...).
    pub units: Option<String>,
}

/// Describes `curve`; `closed` given overrides the end-gap test.
pub fn curve_info(curve: &RawCurve, closed: Option<bool>) -> anyhow::Result<CurveInfo> {
    let points = &curve.points;
    let closure = detect_closed(points);
    let test = |verdict: &str| {
        format!(
            "end gap {:.4e} is {:.3} median spacings, {verdict} {CLOSED_GAP_RATIO}",
            closure.gap, closure.ratio
        )
    };
    let (closed, closed_reason) = match closed {
        Some(closed) => (closed, "given".to_string()),
        None if closure.closed => (true, test("<=")),
        None => (false, test(">")),
    };
    let (min, max) = bounding_box(points).context("the curve has no points")?;
    Ok(CurveInfo {
        file: curve.source_name.clone(),
        points: points.len(),
        closed,
        closed_reason,
        end_gap: closure.gap,
        median_spacing: closure.median_spacing,
        gap_ratio: closure.ratio,
        gap_ratio_threshold: CLOSED_GAP_RATIO,
        arc_length: arc_length(points, closed),
        bounding_box: BoundingBox { min, max },
        centroid: centroid(points),
        rms_radius: rms_radius(points),
        units: curve.units.clone(),
    })
}

impl CurveInfo {
    /// The description as aligned lines of text.
    pub fn to_text(&self) -> String {
        let (min, max) = (self.bounding_box.min, self.bounding_box.max);
        let mut text = format!(
            "file          {}\npoints        {}\nclosed        {} ({})\narc length    {:.6}\n\
             bounding box  [{:.6}, {:.6}] x [{:.6}, {:.6}]\ncentroid      ({:.6}, {:.6})\n\
             RMS radius    {:.6}\n",
            self.file,
            self.points,
            if self.closed { "yes" } else { "no" },
            self.closed_reason,
            self.arc_length,
            min[0],
            max[0],
            min[1],
            max[1],
            self.centroid[0],
            self.centroid[1],
            self.rms_radius
        );
        if let Some(units) = &self.units {
            text.push_str(&format!(
                "units         {units} (from the document's size)\n"
            ));
        }
        text
    }
}

/// The raw, resampled (`points`) and smoothed (`harmonics`) curve drawn over each other.
pub fn preprocessing_svg(
    curve: &RawCurve,
    closed: bool,
    points: usize,
    harmonics: usize,
) -> anyhow::Result<String> {
    anyhow::ensure!(
        (3..=MAX_RESAMPLED_POINTS).contains(&points),
        "the resampled point count must be between 3 and {MAX_RESAMPLED_POINTS}, got {points}"
    );
    let resampled = resample(&curve.points, points, closed);
    let smoothed = smooth(&resampled, harmonics, closed);
    Ok(linksmith_viz::preprocessing_svg(
        &curve.points,
        &resampled,
        &smoothed,
        closed,
        harmonics,
    ))
}

/// How two curves are compared.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareOptions {
    /// Normalise both first (centre, unit RMS radius, farthest point on +x).
    pub normalize: bool,
    /// Resample both to this many points equidistant along their arc length; `None`
    /// compares the points as given (the ordered distance then needs equal counts).
    pub resample: Option<usize>,
    /// Open or closed; `None` detects it (closed when both are).
    pub closed: Option<bool>,
}

impl Default for CompareOptions {
    fn default() -> Self {
        Self {
            normalize: false,
            resample: Some(2000),
            closed: None,
        }
    }
}

/// The similarity transform of a registration.
#[derive(Debug, Clone, Serialize)]
pub struct Transform {
    pub translation: [f64; 2],
    pub scale: f64,
    pub angle: f64,
    pub mirrored: bool,
}

/// Two curves compared (`compare --json` prints the serialised fields).
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub cd: f64,
    pub od: f64,
    pub od_raw: f64,
    /// The ordered distance's correspondence: `A[i] <-> B'[(i + shift) mod N]`.
    pub shift: usize,
    pub reversed: bool,
    /// The best registration of A onto B.
    pub transform: Transform,
    #[serde(skip)]
    pub closed: bool,
    /// Why they were compared as closed or open.
    #[serde(skip)]
    pub closed_reason: String,
    /// Points per curve compared.
    #[serde(skip)]
    pub points: usize,
    #[serde(skip)]
    pub registration: linksmith_curve::Registration,
}

/// Compares `a` with `b`.
pub fn compare_curves(
    a: &RawCurve,
    b: &RawCurve,
    options: &CompareOptions,
) -> anyhow::Result<Comparison> {
    let (closed, closed_reason) = match options.closed {
        Some(closed) => (closed, "given".to_string()),
        None => {
            let (ca, cb) = (detect_closed(&a.points), detect_closed(&b.points));
            let why = format!(
                "detected: end gap / median spacing {:.3} (A), {:.3} (B), closed when both <= {}",
                ca.ratio, cb.ratio, CLOSED_GAP_RATIO
            );
            (ca.closed && cb.closed, why)
        }
    };
    let (mut pa, mut pb) = match options.resample {
        None => {
            anyhow::ensure!(
                a.points.len() == b.points.len(),
                "comparing the points as given needs equal point counts for the ordered \
                 distance: {} has {}, {} has {} (resample both instead)",
                a.source_name,
                a.points.len(),
                b.source_name,
                b.points.len()
            );
            (a.points.clone(), b.points.clone())
        }
        Some(points) => {
            anyhow::ensure!(
                (3..=MAX_RESAMPLED_POINTS).contains(&points),
                "the resampled point count must be between 3 and {MAX_RESAMPLED_POINTS}, got {points}"
            );
            (
                resample(&a.points, points, closed),
                resample(&b.points, points, closed),
            )
        }
    };
    if options.normalize {
        pa = normalize(&pa)
            .with_context(|| format!("cannot normalise {}", a.source_name))?
            .points;
        pb = normalize(&pb)
            .with_context(|| format!("cannot normalise {}", b.source_name))?
            .points;
    }
    let cd = chamfer_distance(&pa, &pb);
    let od = if closed {
        OrderedDistancePlan::new(pa.len())?.ordered_distance(&pa, &pb)?
    } else {
        ordered_distance_open(&pa, &pb)?
    };
    let registration = register(
        &pa,
        &pb,
        RegistrationOptions {
            closed,
            allow_mirror: false,
        },
    )
    .context("cannot register the curves")?;
    Ok(Comparison {
        cd,
        od: od.value,
        od_raw: od.raw,
        shift: od.shift,
        reversed: od.reversed,
        transform: Transform {
            translation: registration.translation,
            scale: registration.scale,
            angle: registration.angle,
            mirrored: registration.mirrored,
        },
        closed,
        closed_reason,
        points: pa.len(),
        registration,
    })
}

impl Comparison {
    /// The figures as lines of text (after the caller's lines naming A and B).
    pub fn to_text(&self, options: &CompareOptions) -> String {
        let r = &self.registration;
        format!(
            "compared as {} curves ({}), {} points each{}{}\n\
             Chamfer distance  CD = {:.6e}\n\
             ordered distance  OD = {:.6e} (2*pi * mean squared distance {:.6e})\n  \
             best correspondence: A[i] <-> B'[(i + {}) mod N], B' = B{}\n\
             registration of A onto B: p' = s R(angle) p + t with s = {:.6}, angle = {:.6} rad ({:.3} deg), t = ({:.6}, {:.6}); shift {}, {}; residual OD {:.6e}\n",
            if self.closed { "closed" } else { "open" },
            self.closed_reason,
            self.points,
            if options.resample.is_none() {
                ", as given"
            } else {
                ", resampled equidistant along arc length"
            },
            if options.normalize {
                ", normalised"
            } else {
                ""
            },
            self.cd,
            self.od,
            self.od_raw,
            self.shift,
            if self.reversed {
                " reversed (B'[j] = B[N-1-j])"
            } else {
                ""
            },
            r.scale,
            r.angle,
            r.angle.to_degrees(),
            r.translation[0],
            r.translation[1],
            r.shift,
            if r.reversed {
                "reversed"
            } else {
                "same direction"
            },
            2.0 * std::f64::consts::PI * r.residual
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, radius: f64, centre: [f64; 2], closed_end: bool) -> RawCurve {
        let last = if closed_end { n } else { n - 1 };
        RawCurve {
            points: (0..n)
                .map(|i| {
                    let t = std::f64::consts::TAU * i as f64 / last as f64 * 0.999;
                    [centre[0] + radius * t.cos(), centre[1] + radius * t.sin()]
                })
                .collect(),
            source_name: "circle".into(),
            units: None,
        }
    }

    #[test]
    fn a_circle_is_described_by_its_radius_and_length() {
        let curve = circle(400, 2.0, [1.0, -1.0], true);
        let info = curve_info(&curve, None).unwrap();
        assert!(info.closed, "{}", info.closed_reason);
        assert!((info.rms_radius - 2.0).abs() < 1e-3);
        assert!((info.arc_length - 4.0 * std::f64::consts::PI).abs() < 0.02);
        assert!((info.centroid[0] - 1.0).abs() < 1e-2 && (info.centroid[1] + 1.0).abs() < 1e-2);
        let given = curve_info(&curve, Some(false)).unwrap();
        assert!(!given.closed && given.closed_reason == "given");
        assert!(info.to_text().contains("closed        yes"));
    }

    #[test]
    fn a_moved_scaled_copy_registers_back_with_zero_distance() {
        let a = circle(300, 1.0, [0.0, 0.0], true);
        let mut b = a.clone();
        for p in &mut b.points {
            *p = [3.0 * p[0] + 5.0, 3.0 * p[1] - 2.0];
        }
        let comparison = compare_curves(&a, &b, &CompareOptions::default()).unwrap();
        assert!((comparison.transform.scale - 3.0).abs() < 1e-6);
        assert!((comparison.transform.translation[0] - 5.0).abs() < 1e-6);
        assert!(comparison.registration.residual < 1e-12);
        // Unregistered, the distances are large.
        assert!(comparison.cd > 1.0);
        let as_given = CompareOptions {
            resample: None,
            ..CompareOptions::default()
        };
        let short = RawCurve {
            points: a.points[..10].to_vec(),
            ..a.clone()
        };
        let error = compare_curves(&a, &short, &as_given)
            .unwrap_err()
            .to_string();
        assert!(error.contains("300") && error.contains("10"), "{error}");
    }
}
