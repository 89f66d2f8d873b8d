//! A mechanism run through its crank rotation: every joint's path up to where it locks, in
//! the forms `simulate` hands out (JSON, CSV, a drawing, a summary), and the crank-angle
//! expressions (`0:2pi`, `-pi/2:pi`) the front ends accept.

use std::fmt::Write as _;

use linksmith_kin::{Assembly, CrankAngles, Linkage, Lock, Trajectories, simulate};
use linksmith_mech::Mechanism;
use serde::Serialize;

/// A simulated motion. Only the angles where the mechanism assembled are reported.
#[derive(Debug, Clone)]
pub struct Motion {
    angles: CrankAngles,
    paths: Trajectories,
    assembly: Assembly,
    /// Angles before the lock (all of them when it turns through the range).
    pub assembled: usize,
}

/// What `simulate --json` prints.
#[derive(Debug, Serialize)]
pub struct MotionJson {
    pub locked: bool,
    pub locked_at: Option<f64>,
    pub locked_joint: Option<usize>,
    pub angles: Vec<f64>,
    /// Per joint in input order: its positions at each assembled angle.
    pub paths: Vec<Vec<[f64; 2]>>,
}

/// Simulates `mechanism` at `steps` crank angles from `range[0]` to `range[1]`, both included.
pub fn simulate_motion(mechanism: &Mechanism, range: [f64; 2], steps: usize) -> Motion {
    let angles = CrankAngles::linspace(range[0], range[1], steps);
    let mut paths = Trajectories::default();
    let assembly = simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &angles,
        &mut paths,
    );
    let assembled = assembly.lock().map_or(steps, |lock| lock.index);
    Motion {
        angles,
        paths,
        assembly,
        assembled,
    }
}

/// The target joint's path over the mechanism's crank-angle range at `steps` angles, up to
/// where it locks (at least the first point).
pub fn traced_path(mechanism: &Mechanism, steps: usize) -> Vec<[f64; 2]> {
    let motion = simulate_motion(mechanism, mechanism.crank_angle_range(), steps);
    let mut points = motion.paths.points(mechanism.target());
    points.truncate(motion.assembled.max(1));
    points
}

impl Motion {
    /// Where it locks, if it does.
    pub fn lock(&self) -> Option<Lock> {
        self.assembly.lock()
    }

    /// Every requested crank angle.
    pub fn angles(&self) -> &[f64] {
        self.angles.angles()
    }

    /// `joint`'s positions at the assembled angles.
    pub fn path(&self, joint: usize) -> Vec<[f64; 2]> {
        let mut points = self.paths.points(joint);
        points.truncate(self.assembled);
        points
    }

    /// The JSON form (`simulate --json`).
    pub fn to_json(&self) -> MotionJson {
        let lock = self.lock();
        MotionJson {
            locked: lock.is_some(),
            locked_at: lock.map(|l| l.angle),
            locked_joint: lock.map(|l| l.joint),
            angles: self.angles()[..self.assembled].to_vec(),
            paths: (0..self.paths.joint_count())
                .map(|joint| self.path(joint))
                .collect(),
        }
    }

    /// Every joint's path as CSV: `angle,x0,y0,x1,y1,...`, one line per assembled angle.
    pub fn to_csv(&self) -> String {
        let joints = self.paths.joint_count();
        let mut text = String::from("angle");
        for joint in 0..joints {
            let _ = write!(text, ",x{joint},y{joint}");
        }
        text.push('\n');
        for t in 0..self.assembled {
            let _ = write!(text, "{}", self.angles()[t]);
            for joint in 0..joints {
                let [x, y] = self.paths.point(joint, t);
                let _ = write!(text, ",{x},{y}");
            }
            text.push('\n');
        }
        text
    }

    /// The mechanism at the first angle with every joint's path over the assembled part of
    /// the motion.
    pub fn svg(&self, mechanism: &Mechanism) -> String {
        let shown = if self.assembled < self.angles().len() {
            let angles = CrankAngles::from_angles(self.angles()[..self.assembled.max(1)].to_vec());
            let mut shown = Trajectories::default();
            simulate(
                &Linkage::new(mechanism),
                mechanism.positions(),
                &angles,
                &mut shown,
            );
            shown
        } else {
            self.paths.clone()
        };
        let options = linksmith_viz::DrawOptions {
            title: mechanism.name().map(str::to_string),
            ..Default::default()
        };
        linksmith_viz::mechanism_svg(mechanism, &shown, &options)
    }

    /// A plain-text description: joints, crank, angles, whether it locks, the target's box.
    pub fn summary(&self, mechanism: &Mechanism) -> String {
        let mut out = String::new();
        let n = mechanism.joint_count();
        let ground = mechanism.ground().iter().filter(|g| **g).count();
        if let Some(name) = mechanism.name() {
            let _ = writeln!(out, "mechanism   {name}");
        }
        let _ = writeln!(
            out,
            "joints      {n} ({ground} ground, {} free), {} links",
            n - ground,
            mechanism.edges().len()
        );
        let crank = mechanism.crank();
        let _ = writeln!(
            out,
            "crank       joint {} about ground joint {}, radius {:.6}",
            crank.tip,
            crank.pivot,
            mechanism.crank_radius()
        );
        let steps = self.angles().len();
        let (start, end) = (self.angles()[0], self.angles()[steps - 1]);
        let _ = writeln!(out, "angles      {steps} from {start:.6} to {end:.6} rad");
        let _ = match self.lock() {
            None => writeln!(out, "motion      assembles at every angle (no locking)"),
            Some(lock) => writeln!(
                out,
                "motion      LOCKS at angle {:.6} rad (step {} of {steps}): joint {} cannot be placed",
                lock.angle, lock.index, lock.joint
            ),
        };
        let target = mechanism.target();
        if self.assembled > 0 {
            let (x, y) = self.paths.path(target);
            let bound = |v: &[f64]| {
                v[..self.assembled]
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
                        (lo.min(a), hi.max(a))
                    })
            };
            let (bx, by) = (bound(x), bound(y));
            let _ = writeln!(
                out,
                "target      joint {target}: path x [{:.6}, {:.6}], y [{:.6}, {:.6}]",
                bx.0, bx.1, by.0, by.1
            );
        }
        out
    }
}

/// Parses `START:END`, each an angle expression (see [`parse_angle`]).
pub fn parse_angle_range(text: &str) -> Result<[f64; 2], String> {
    let (a, b) = text
        .split_once(':')
        .ok_or_else(|| format!("expected START:END, got `{text}`"))?;
    Ok([parse_angle(a)?, parse_angle(b)?])
}

/// An angle in radians: a number, optionally times `pi`, optionally over a number:
/// `1.5`, `pi`, `2pi`, `2*pi`, `-pi/2`, `3pi/4`.
pub fn parse_angle(text: &str) -> Result<f64, String> {
    let original = text;
    let text = text.trim();
    let bad = || format!("`{original}` is not an angle (examples: 1.5, pi, 2pi, -pi/2)");
    let (numerator, denominator) = match text.split_once('/') {
        Some((n, d)) => (n.trim(), Some(d.trim().parse::<f64>().map_err(|_| bad())?)),
        None => (text, None),
    };
    let value = if let Some(coefficient) = numerator.strip_suffix("pi") {
        let coefficient = coefficient.trim().trim_end_matches('*').trim();
        let c = match coefficient {
            "" | "+" => 1.0,
            "-" => -1.0,
            other => other.parse::<f64>().map_err(|_| bad())?,
        };
        c * std::f64::consts::PI
    } else {
        numerator.parse::<f64>().map_err(|_| bad())?
    };
    let value = match denominator {
        Some(d) if d != 0.0 => value / d,
        Some(_) => return Err(bad()),
        None => value,
    };
    if value.is_finite() {
        Ok(value)
    } else {
        Err(bad())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn angle_expressions() {
        assert_eq!(parse_angle("1.5"), Ok(1.5));
        assert_eq!(parse_angle("pi"), Ok(PI));
        assert_eq!(parse_angle("2pi"), Ok(2.0 * PI));
        assert_eq!(parse_angle("2*pi"), Ok(2.0 * PI));
        assert_eq!(parse_angle("-pi/2"), Ok(-PI / 2.0));
        assert_eq!(parse_angle("3pi/4"), Ok(3.0 * PI / 4.0));
        assert!(parse_angle("x").is_err());
        assert!(parse_angle("1/0").is_err());
        assert_eq!(parse_angle_range("0:2pi"), Ok([0.0, 2.0 * PI]));
        assert!(parse_angle_range("0").is_err());
    }

    fn fourbar() -> Mechanism {
        Mechanism::from_json_str(
            r#"{"positions": [[0,0],[0,1],[3,3],[4,0]], "ground": [true,false,false,true],
                "edges": [[0,1],[1,2],[2,3]], "crank": [0,1], "target": 2}"#,
            "test",
        )
        .unwrap()
    }

    #[test]
    fn a_crank_rocker_turns_and_its_csv_matches_its_paths() {
        let mechanism = fourbar();
        let motion = simulate_motion(&mechanism, [0.0, 2.0 * PI], 50);
        assert!(motion.lock().is_none());
        assert_eq!(motion.assembled, 50);
        let csv = motion.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 51);
        assert_eq!(lines[0], "angle,x0,y0,x1,y1,x2,y2,x3,y3");
        // The crank tip (joint 1) lies on the unit circle at each angle.
        for line in &lines[1..] {
            let v: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
            assert!((v[3] - v[0].cos()).abs() < 1e-12 && (v[4] - v[0].sin()).abs() < 1e-12);
        }
        let json = motion.to_json();
        assert_eq!(json.paths.len(), 4);
        assert_eq!(json.paths[2], traced_path(&mechanism, 50));
    }

    #[test]
    fn a_locking_mechanism_reports_only_what_assembled() {
        // Coupler 1 and rocker 1 cannot span the crank at angle pi (distance 5).
        let mechanism = Mechanism::from_json_str(
            r#"{"positions": [[0,0],[1,0],[2,0.5],[3,0]], "ground": [true,false,false,true],
                "edges": [[0,1],[1,2],[2,3]], "crank": [0,1], "target": 2}"#,
            "test",
        )
        .unwrap();
        let motion = simulate_motion(&mechanism, [0.0, 2.0 * PI], 100);
        let lock = motion.lock().expect("it locks");
        assert_eq!(motion.assembled, lock.index);
        let json = motion.to_json();
        assert!(json.locked && json.angles.len() == lock.index);
        assert!(json.paths.iter().all(|p| p.len() == lock.index));
        assert!(motion.summary(&mechanism).contains("LOCKS"));
    }
}
