//! The bundled curves the page offers as presets: the heart of the README and the shapes
//! of the shipped benchmark suite, compiled in so the server needs no files.

use serde::Serialize;

/// One bundled curve.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Example {
    pub name: String,
    pub points: Vec<[f64; 2]>,
    /// Detected from the gap between the ends, as a job would.
    pub closed: bool,
}

const SOURCES: [(&str, &str); 11] = [
    ("heart", include_str!("../../../examples/heart.csv")),
    ("arc", include_str!("../../../benchmarks/shapes/arc.csv")),
    ("bean", include_str!("../../../benchmarks/shapes/bean.csv")),
    (
        "d-shape",
        include_str!("../../../benchmarks/shapes/d-shape.csv"),
    ),
    ("egg", include_str!("../../../benchmarks/shapes/egg.csv")),
    (
        "figure-eight",
        include_str!("../../../benchmarks/shapes/figure-eight.csv"),
    ),
    (
        "limacon",
        include_str!("../../../benchmarks/shapes/limacon.csv"),
    ),
    (
        "s-stroke",
        include_str!("../../../benchmarks/shapes/s-stroke.csv"),
    ),
    (
        "teardrop",
        include_str!("../../../benchmarks/shapes/teardrop.csv"),
    ),
    (
        "three-lobes",
        include_str!("../../../benchmarks/shapes/three-lobes.csv"),
    ),
    (
        "heart-benchmark",
        include_str!("../../../benchmarks/shapes/heart.csv"),
    ),
];

/// Every bundled curve, parsed by the CSV reader the CLI uses.
pub(crate) fn examples() -> Vec<Example> {
    SOURCES
        .iter()
        .filter_map(|(name, text)| {
            let points = linksmith_curve::parse_csv(text, name).ok()?;
            Some(Example {
                name: name.to_string(),
                closed: linksmith_curve::detect_closed(&points).closed,
                points,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_bundled_curve_parses() {
        let examples = super::examples();
        assert_eq!(examples.len(), super::SOURCES.len());
        let heart = &examples[0];
        assert!(heart.closed && heart.points.len() > 100);
        let arc = examples.iter().find(|e| e.name == "arc").unwrap();
        assert!(!arc.closed);
    }
}
