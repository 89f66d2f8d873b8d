//! The validated [`Mechanism`] and its JSON form.

use std::f64::consts::TAU;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::solve::SolveOrder;

/// The largest mechanism LinkSmith handles (the LINKS/LInK layout pads to this many joints).
pub const MAX_JOINTS: usize = 20;

/// The mechanism JSON as written by people and by every LinkSmith command.
///
/// Required: `positions`, `ground`, `edges`, `crank` (`[pivot, tip]`), `target`. Optional:
/// `name`, `units`, `crank_angle_range` (`[start, end]` in radians, absolute crank angle;
/// default a full turn `[0, 2*pi]`). Any other field (for example `layers`) is kept as it is
/// and written back out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MechanismJson {
    /// A display name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Length unit of the positions, e.g. "mm" (informational).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<String>,
    /// Joint positions in the stored (assembled) configuration.
    pub positions: Vec<[f64; 2]>,
    /// Per joint: fixed to the frame?
    pub ground: Vec<bool>,
    /// Binary links as pairs of joint indices.
    pub edges: Vec<[usize; 2]>,
    /// `[pivot, tip]`: the crank turns the tip about the ground pivot.
    pub crank: [usize; 2],
    /// The joint whose path is traced.
    pub target: usize,
    /// Crank angles `[start, end]` (radians, absolute) over which the mechanism is used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crank_angle_range: Option<[f64; 2]>,
    /// Fields LinkSmith does not interpret, kept for round trips.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// The crank: a ground pivot and the joint it turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crank {
    /// The ground joint the crank turns about.
    pub pivot: usize,
    /// The joint on the crank's end, at `pivot + r (cos t, sin t)` for crank angle `t`.
    pub tip: usize,
}

/// A validated one-degree-of-freedom planar linkage.
///
/// Construction checks everything the simulator relies on; see [`Error`] for the list.
#[derive(Debug, Clone, PartialEq)]
pub struct Mechanism {
    spec: MechanismJson,
    solve_order: SolveOrder,
}

impl Mechanism {
    /// Validates `spec` and computes its solve order.
    pub fn new(spec: MechanismJson) -> Result<Self> {
        let solve_order = validate(&spec)?;
        Ok(Self { spec, solve_order })
    }

    /// Parses and validates mechanism JSON; `source_name` (usually the file name) prefixes
    /// parse errors.
    pub fn from_json_str(text: &str, source_name: &str) -> Result<Self> {
        let spec: MechanismJson = serde_json::from_str(text).map_err(|source| Error::Json {
            source_name: source_name.to_string(),
            source,
        })?;
        Self::new(spec).map_err(|error| Error::Invalid {
            source_name: source_name.to_string(),
            error: Box::new(error),
        })
    }

    /// Reads and validates a mechanism JSON file (at most 64 MiB: a device or a pipe, such
    /// as a link to `/dev/zero`, is not read without end).
    pub fn from_path(path: &Path) -> Result<Self> {
        use std::io::Read;
        const MAX_FILE_BYTES: u64 = 64 << 20;
        let io_error = |source| Error::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .map_err(io_error)?
            .take(MAX_FILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(io_error)?;
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(io_error(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "over 64 MiB, too large for a mechanism file",
            )));
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            io_error(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("not UTF-8 text ({e})"),
            ))
        })?;
        Self::from_json_str(&text, &path.display().to_string())
    }

    /// The JSON form (as given, with any extra fields).
    pub fn spec(&self) -> &MechanismJson {
        &self.spec
    }

    /// The JSON form as a `serde_json::Value`.
    pub fn to_json_value(&self) -> serde_json::Value {
        serde_json::to_value(&self.spec).expect("mechanism JSON always serialises")
    }

    /// Pretty-printed JSON text.
    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(&self.spec).expect("mechanism JSON always serialises")
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.spec.positions.len()
    }

    /// Joint positions in the stored configuration.
    pub fn positions(&self) -> &[[f64; 2]] {
        &self.spec.positions
    }

    /// Ground flags by joint.
    pub fn ground(&self) -> &[bool] {
        &self.spec.ground
    }

    /// Links as joint pairs, in input order.
    pub fn edges(&self) -> &[[usize; 2]] {
        &self.spec.edges
    }

    /// The crank.
    pub fn crank(&self) -> Crank {
        Crank {
            pivot: self.spec.crank[0],
            tip: self.spec.crank[1],
        }
    }

    /// Length of the crank link.
    pub fn crank_radius(&self) -> f64 {
        let [pivot, tip] = self.spec.crank;
        distance(self.spec.positions[pivot], self.spec.positions[tip])
    }

    /// The traced joint.
    pub fn target(&self) -> usize {
        self.spec.target
    }

    /// Display name, if any.
    pub fn name(&self) -> Option<&str> {
        self.spec.name.as_deref()
    }

    /// Length unit, if given.
    pub fn units(&self) -> Option<&str> {
        self.spec.units.as_deref()
    }

    /// The crank-angle range `[start, end]`; a full turn `[0, 2*pi]` when not given.
    pub fn crank_angle_range(&self) -> [f64; 2] {
        self.spec.crank_angle_range.unwrap_or([0.0, TAU])
    }

    /// The solve order (computed once, on construction).
    pub fn solve_order(&self) -> &SolveOrder {
        &self.solve_order
    }

    /// Joints the target's path does not depend on.
    pub fn redundant_joints(&self) -> Vec<usize> {
        let crank = self.crank();
        let needed = self
            .solve_order
            .ancestors(self.spec.target, crank.pivot, crank.tip);
        (0..self.joint_count()).filter(|&j| !needed[j]).collect()
    }

    /// The same topology at new joint positions (validated again: zero-length links and
    /// coinciding parents are rejected).
    pub fn with_positions(&self, positions: Vec<[f64; 2]>) -> Result<Self> {
        let mut spec = self.spec.clone();
        spec.positions = positions;
        Self::new(spec)
    }

    /// The same mechanism with another crank-angle range.
    pub fn with_crank_angle_range(&self, range: Option<[f64; 2]>) -> Result<Self> {
        let mut spec = self.spec.clone();
        spec.crank_angle_range = range;
        Self::new(spec)
    }

    /// The same mechanism with other units (`mm`, `cm`, `in`, ...; `None`: unitless).
    pub fn with_units(mut self, units: Option<String>) -> Self {
        self.spec.units = units;
        self
    }

    /// The same mechanism with another name.
    pub fn with_name(mut self, name: Option<String>) -> Self {
        self.spec.name = name;
        self
    }

    /// Mirror image across the x axis (y -> -y). Crank angles map t -> -t, so the range is
    /// negated and reversed; the mirrored mechanism traces the mirrored path.
    pub fn mirrored(&self) -> Self {
        let mut spec = self.spec.clone();
        for p in &mut spec.positions {
            p[1] = -p[1];
        }
        spec.crank_angle_range = spec.crank_angle_range.map(|[a, b]| [-a, -b]);
        // Mirroring keeps every validity property (lengths, solvability), so no re-check.
        Self {
            spec,
            solve_order: self.solve_order.clone(),
        }
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Largest coordinate accepted: squared distances of such points stay far from overflow.
pub const MAX_COORDINATE: f64 = 1e100;

fn validate(spec: &MechanismJson) -> Result<SolveOrder> {
    let n = spec.positions.len();
    if n == 0 {
        return Err(Error::Empty);
    }
    if n > MAX_JOINTS {
        return Err(Error::TooManyJoints {
            count: n,
            max: MAX_JOINTS,
        });
    }
    if spec.ground.len() != n {
        return Err(Error::LengthMismatch {
            positions: n,
            ground: spec.ground.len(),
        });
    }
    for (joint, p) in spec.positions.iter().enumerate() {
        for &value in p {
            if !value.is_finite() {
                return Err(Error::NonFinite { joint, value });
            }
            if value.abs() > MAX_COORDINATE {
                return Err(Error::TooLarge {
                    joint,
                    value,
                    max: MAX_COORDINATE,
                });
            }
        }
    }
    let unknown = |role: String, joint: usize| -> Result<()> {
        if joint >= n {
            Err(Error::UnknownJoint {
                role,
                joint,
                last: n - 1,
            })
        } else {
            Ok(())
        }
    };
    let [pivot, tip] = spec.crank;
    unknown("crank pivot".into(), pivot)?;
    unknown("crank tip".into(), tip)?;
    unknown("target".into(), spec.target)?;
    if pivot == tip {
        return Err(Error::CrankSameJoint { joint: pivot });
    }
    if !spec.ground[pivot] {
        return Err(Error::CrankPivotNotGround { pivot });
    }
    if spec.ground[tip] {
        return Err(Error::CrankTipGround { tip });
    }
    let extent = spec
        .positions
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(1.0);
    let mut degree = vec![0usize; n];
    for (link, &[i, j]) in spec.edges.iter().enumerate() {
        unknown(format!("link {link}"), i)?;
        unknown(format!("link {link}"), j)?;
        if i == j {
            return Err(Error::SelfLink { link, joint: i });
        }
        if let Some(first) = spec.edges[..link]
            .iter()
            .position(|&[a, b]| (a == i && b == j) || (a == j && b == i))
        {
            return Err(Error::DuplicateLink {
                first,
                second: link,
                i,
                j,
            });
        }
        if spec.ground[i] && spec.ground[j] {
            return Err(Error::GroundLink { link, i, j });
        }
        let [x, y] = spec.positions[i];
        let length = distance(spec.positions[i], spec.positions[j]);
        if length <= 1e-12 * extent {
            // A link that is not zero but lost to rounding far from the origin is another
            // problem with another fix.
            if length > 0.0 && length > 1e-12 * extent.min(1e3) {
                return Err(Error::PrecisionLost {
                    link,
                    i,
                    j,
                    length,
                    extent,
                });
            }
            return Err(Error::ZeroLength { link, i, j, x, y });
        }
        degree[i] += 1;
        degree[j] += 1;
    }
    if !spec
        .edges
        .iter()
        .any(|&[i, j]| (i == pivot && j == tip) || (i == tip && j == pivot))
    {
        return Err(Error::CrankNotLinked { pivot, tip });
    }
    if let Some(joint) = degree.iter().position(|&d| d == 0) {
        return Err(Error::IsolatedJoint { joint });
    }
    if spec.ground[spec.target] {
        return Err(Error::TargetGround {
            target: spec.target,
        });
    }
    if let Some([start, end]) = spec.crank_angle_range {
        let reason = if !start.is_finite() || !end.is_finite() {
            Some("angles must be finite numbers")
        } else if start == end {
            Some("start and end are equal")
        } else if (end - start).abs() > TAU * (1.0 + 1e-9) {
            Some("it covers more than one full turn")
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(Error::CrankRange {
                start,
                end,
                reason: reason.to_string(),
            });
        }
    }
    let order = SolveOrder::compute(n, &spec.ground, &spec.edges, spec.crank)?;
    for step in order.steps() {
        let [i, j] = step.parents;
        if distance(spec.positions[i], spec.positions[j]) <= 1e-12 * extent {
            let [x, y] = spec.positions[i];
            return Err(Error::ParentsCoincide {
                joint: step.joint,
                i,
                j,
                x,
                y,
            });
        }
    }
    if !order.moves(spec.target) {
        return Err(Error::TargetStatic {
            target: spec.target,
        });
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn four_bar() -> MechanismJson {
        serde_json::from_str(
            r#"{"positions": [[0,0],[0,1],[3,0],[3,2]], "ground": [true,false,true,false],
                "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#,
        )
        .unwrap()
    }

    fn error_of(spec: MechanismJson) -> String {
        Mechanism::new(spec).unwrap_err().to_string()
    }

    /// Regression: serde_json's default float parser can be one unit in the last place off
    /// (a synthesised joint at y = 0.9958103738661167 read back as ...168), so a mechanism
    /// written as JSON and read again was not the same mechanism; the workspace enables
    /// serde_json's `float_roundtrip`.
    #[test]
    fn positions_survive_a_json_round_trip_bit_for_bit() {
        use proptest::prelude::*;
        let check = |x: f64, y: f64| {
            let mut spec = four_bar();
            spec.positions[3] = [x, y];
            let Ok(m) = Mechanism::new(spec) else {
                return;
            };
            let text = m.to_json_pretty();
            let back = Mechanism::from_json_str(&text, "round trip").unwrap();
            assert_eq!(
                back.positions()[3][0].to_bits(),
                x.to_bits(),
                "{x} in {text}"
            );
            assert_eq!(
                back.positions()[3][1].to_bits(),
                y.to_bits(),
                "{y} in {text}"
            );
        };
        check(3.0, 0.9958103738661167);
        proptest!(ProptestConfig::with_cases(2000), |(x in 2.0..4.0f64, y in 0.5..3.0f64)| {
            check(x, y);
        });
    }

    #[test]
    fn four_bar_is_valid() {
        let m = Mechanism::new(four_bar()).unwrap();
        assert_eq!(m.solve_order().steps().len(), 1);
        assert_eq!(m.solve_order().steps()[0].parents, [1, 2]);
        assert!(m.redundant_joints().is_empty());
        assert_eq!(m.crank_radius(), 1.0);
        assert_eq!(m.crank_angle_range(), [0.0, TAU]);
    }

    #[test]
    fn solve_order_does_not_need_sorted_input() {
        // The four-bar numbered backwards: the free joint comes first.
        let spec: MechanismJson = serde_json::from_str(
            r#"{"positions": [[3,2],[3,0],[0,1],[0,0]], "ground": [false,true,false,true],
                "edges": [[3,2],[2,0],[1,0]], "crank": [3,2], "target": 0}"#,
        )
        .unwrap();
        let m = Mechanism::new(spec).unwrap();
        assert_eq!(m.solve_order().steps()[0].joint, 0);
        assert_eq!(m.solve_order().steps()[0].parents, [1, 2]);
    }

    #[test]
    fn extra_fields_round_trip() {
        let text = r#"{"positions": [[0,0],[0,1],[3,0],[3,2]], "ground": [true,false,true,false],
            "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3, "name": "fb",
            "units": "mm", "crank_angle_range": [0.5, 2.0], "layers": [0, 1, 0]}"#;
        let m = Mechanism::from_json_str(text, "t").unwrap();
        assert_eq!(m.name(), Some("fb"));
        assert_eq!(m.units(), Some("mm"));
        assert_eq!(m.crank_angle_range(), [0.5, 2.0]);
        let back = m.to_json_value();
        assert_eq!(back["layers"], serde_json::json!([0, 1, 0]));
        let again = Mechanism::from_json_str(&back.to_string(), "t").unwrap();
        assert_eq!(again, m);
    }

    #[test]
    fn unknown_joint() {
        let mut s = four_bar();
        s.edges.push([3, 7]);
        let e = error_of(s);
        assert!(e.contains("link 3 refers to joint 7"), "{e}");
    }

    #[test]
    fn unknown_target() {
        let mut s = four_bar();
        s.target = 9;
        assert!(error_of(s).contains("target refers to joint 9"));
    }

    #[test]
    fn duplicate_link() {
        let mut s = four_bar();
        s.edges.push([3, 1]);
        let e = error_of(s);
        assert!(
            e.contains("links 1 and 3 both connect joints 3 and 1"),
            "{e}"
        );
    }

    #[test]
    fn self_link() {
        let mut s = four_bar();
        s.edges.push([2, 2]);
        assert!(error_of(s).contains("link 3 connects joint 2 to itself"));
    }

    #[test]
    fn crank_pivot_not_ground() {
        let mut s = four_bar();
        s.ground[0] = false;
        assert!(error_of(s).contains("crank pivot 0 is not a ground joint"));
    }

    #[test]
    fn crank_tip_ground() {
        let mut s = four_bar();
        s.ground[1] = true;
        let e = error_of(s);
        assert!(e.contains("crank tip 1 is a ground joint"), "{e}");
    }

    #[test]
    fn crank_not_linked() {
        let mut s = four_bar();
        s.crank = [2, 1];
        assert!(error_of(s).contains("no link between crank pivot 2 and crank tip 1"));
    }

    #[test]
    fn too_many_joints() {
        let mut s = four_bar();
        for k in 0..18 {
            s.positions.push([k as f64, 5.0]);
            s.ground.push(true);
        }
        assert!(error_of(s).contains("22 joints; at most 20"));
    }

    #[test]
    fn non_finite_coordinate() {
        let mut s = four_bar();
        s.positions[3][1] = f64::NAN;
        assert!(error_of(s).contains("joint 3 has a non-finite coordinate"));
        let mut s = four_bar();
        s.positions[2][0] = f64::INFINITY;
        assert!(error_of(s).contains("joint 2 has a non-finite coordinate (inf)"));
    }

    /// Regressions: 1e200 coordinates were simulated into overflow ("LOCKS at angle 0"),
    /// and a four-bar moved 1e15 from the origin was said to have a zero-length link.
    #[test]
    fn huge_or_far_coordinates_are_named() {
        let mut s = four_bar();
        s.positions[2][0] = 1e200;
        let e = error_of(s);
        assert!(
            e.contains("joint 2 has coordinate 1e200, beyond +-1e100"),
            "{e}"
        );
        let mut s = four_bar();
        for p in &mut s.positions {
            p[0] += 1e15;
        }
        let e = error_of(s);
        assert!(
            e.contains("long but joints lie up to 1.000e15 from the origin"),
            "{e}"
        );
        assert!(!e.contains("zero length"), "{e}");
    }

    #[test]
    fn zero_length_link() {
        let mut s = four_bar();
        s.positions[3] = s.positions[1];
        let e = error_of(s);
        assert!(e.contains("link 1 (1-3) has zero length"), "{e}");
    }

    #[test]
    fn isolated_joint() {
        let mut s = four_bar();
        s.positions.push([9.0, 9.0]);
        s.ground.push(false);
        assert!(error_of(s).contains("joint 4 has no links"));
    }

    #[test]
    fn disconnected_target_is_unsolvable() {
        // Joints 4 and 5 form a separate pair linked only to each other.
        let mut s = four_bar();
        s.positions.extend([[5.0, 5.0], [6.0, 5.0]]);
        s.ground.extend([false, false]);
        s.edges.push([4, 5]);
        s.target = 5;
        let e = error_of(s);
        assert!(e.contains("joint 4 cannot be solved"), "{e}");
        assert!(e.contains("unsolved joints: 4, 5"), "{e}");
    }

    #[test]
    fn two_degrees_of_freedom_is_reported() {
        // A five-bar: joints 3 and 4 each have only one known neighbour.
        let spec: MechanismJson = serde_json::from_str(
            r#"{"positions": [[0,0],[0,1],[4,0],[1,2],[3,2]], "ground": [true,false,true,false,false],
                "edges": [[0,1],[1,3],[3,4],[4,2]], "crank": [0,1], "target": 3}"#,
        )
        .unwrap();
        let e = error_of(spec);
        assert!(e.contains("joint 3 cannot be solved"), "{e}");
        assert!(e.contains("more than one degree of freedom"), "{e}");
    }

    #[test]
    fn over_constrained_is_reported() {
        // A rigid triangle on top of the four-bar: joint 3 gets a third known neighbour.
        let mut s = four_bar();
        s.positions.push([5.0, 1.0]);
        s.ground.push(true);
        s.edges.push([3, 4]);
        let e = error_of(s);
        assert!(e.contains("link 3 (3-4) over-constrains"), "{e}");
    }

    #[test]
    fn target_on_ground_or_static() {
        let mut s = four_bar();
        s.target = 2;
        assert!(error_of(s).contains("target joint 2 is a ground joint"));
        // Joint 4 hangs from two ground joints: it never moves.
        let mut s = four_bar();
        s.positions.extend([[6.0, 0.0], [5.0, 2.0]]);
        s.ground.extend([true, false]);
        s.edges.extend([[2, 5], [4, 5]]);
        s.target = 5;
        assert!(error_of(s).contains("target joint 5 does not move"));
    }

    #[test]
    fn ground_to_ground_link() {
        let mut s = four_bar();
        s.edges.push([0, 2]);
        assert!(error_of(s).contains("joins two ground joints"));
    }

    #[test]
    fn bad_json_names_the_source() {
        let e = Mechanism::from_json_str("{\"positions\": [[0, 0]]", "broken.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("broken.json: invalid mechanism JSON"), "{e}");
    }

    #[test]
    fn crank_range_checked() {
        let mut s = four_bar();
        s.crank_angle_range = Some([1.0, 1.0]);
        assert!(error_of(s).contains("start and end are equal"));
        let mut s = four_bar();
        s.crank_angle_range = Some([0.0, 10.0]);
        assert!(error_of(s).contains("more than one full turn"));
    }

    #[test]
    fn mirrored_keeps_topology() {
        let m = Mechanism::new(four_bar()).unwrap();
        let mirror = m.mirrored();
        assert_eq!(mirror.positions()[3], [3.0, -2.0]);
        assert_eq!(Mechanism::new(mirror.spec().clone()).unwrap(), mirror);
    }
}
