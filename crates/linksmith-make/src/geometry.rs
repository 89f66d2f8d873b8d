//! Planar primitives the collision analysis is built on: one free function per pair of
//! primitives (point-segment, segment-segment), in the style of parry's queries.

/// A point in the plane.
pub type Point = [f64; 2];

fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn cross(a: Point, b: Point) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Euclidean distance between two points.
pub fn distance(a: Point, b: Point) -> f64 {
    let d = sub(a, b);
    d[0].hypot(d[1])
}

/// Distance from `p` to the closed segment `ab` (to `a` when the segment is degenerate).
pub fn distance_point_segment(p: Point, a: Point, b: Point) -> f64 {
    let ab = sub(b, a);
    let ap = sub(p, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(ap, ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    distance(p, [a[0] + t * ab[0], a[1] + t * ab[1]])
}

/// True when the open segments `p1p2` and `q1q2` cross at a single interior point of both
/// (each segment's end points lie strictly on opposite sides of the other's line).
pub fn segments_cross(p1: Point, p2: Point, q1: Point, q2: Point) -> bool {
    let d = sub(p2, p1);
    let e = sub(q2, q1);
    let s1 = cross(d, sub(q1, p1));
    let s2 = cross(d, sub(q2, p1));
    let s3 = cross(e, sub(p1, q1));
    let s4 = cross(e, sub(p2, q1));
    ((s1 > 0.0 && s2 < 0.0) || (s1 < 0.0 && s2 > 0.0))
        && ((s3 > 0.0 && s4 < 0.0) || (s3 < 0.0 && s4 > 0.0))
}

/// Distance between the closed segments `p1p2` and `q1q2`: zero when they cross, else the
/// smallest end-point-to-segment distance. Touching and collinear overlap give zero (up to
/// rounding), so `distance_segment_segment(..) <= tolerance` is an intersection test that
/// includes those cases.
pub fn distance_segment_segment(p1: Point, p2: Point, q1: Point, q2: Point) -> f64 {
    if segments_cross(p1, p2, q1, q2) {
        return 0.0;
    }
    distance_point_segment(p1, q1, q2)
        .min(distance_point_segment(p2, q1, q2))
        .min(distance_point_segment(q1, p1, p2))
        .min(distance_point_segment(q2, p1, p2))
}

/// True when a point moving in a straight line from `p0` to `p1` crosses the segment that
/// moves from `a0b0` to `a1b1` over the same interval, judged by a change of side of the
/// segment's line while the point projects inside the segment at both ends. It catches a
/// pin that jumps across a link between two sampled crank angles.
pub fn point_crosses_moving_segment(
    p0: Point,
    p1: Point,
    a0: Point,
    b0: Point,
    a1: Point,
    b1: Point,
) -> bool {
    let side0 = cross(sub(b0, a0), sub(p0, a0));
    let side1 = cross(sub(b1, a1), sub(p1, a1));
    if !((side0 > 0.0 && side1 < 0.0) || (side0 < 0.0 && side1 > 0.0)) {
        return false;
    }
    let inside = |p: Point, a: Point, b: Point| {
        let ab = sub(b, a);
        let t = dot(sub(p, a), ab);
        t >= 0.0 && t <= dot(ab, ab)
    };
    inside(p0, a0, b0) && inside(p1, a1, b1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_segments_have_zero_distance() {
        assert!(segments_cross(
            [0.0, 0.0],
            [2.0, 2.0],
            [0.0, 2.0],
            [2.0, 0.0]
        ));
        assert_eq!(
            distance_segment_segment([0.0, 0.0], [2.0, 2.0], [0.0, 2.0], [2.0, 0.0]),
            0.0
        );
    }

    #[test]
    fn touching_and_collinear_overlap_count_as_contact() {
        // T contact: an end point on the other segment.
        assert!(!segments_cross(
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0]
        ));
        assert!(distance_segment_segment([0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 1.0]) < 1e-15);
        // Collinear overlap.
        assert!(distance_segment_segment([0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [3.0, 0.0]) < 1e-15);
        // Collinear, disjoint.
        let gap = distance_segment_segment([0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]);
        assert!((gap - 1.0).abs() < 1e-15);
    }

    #[test]
    fn parallel_segments_are_apart() {
        let d = distance_segment_segment([0.0, 0.0], [2.0, 0.0], [0.0, 0.5], [2.0, 0.5]);
        assert!((d - 0.5).abs() < 1e-15);
    }

    #[test]
    fn point_segment_distance_clamps_to_the_ends() {
        assert!((distance_point_segment([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]) - 5.0).abs() < 1e-15);
        assert!(
            (distance_point_segment([-1.0, 1.0], [0.0, 0.0], [2.0, 0.0]) - 2f64.sqrt()).abs()
                < 1e-15
        );
        assert!((distance_point_segment([1.0, 1.0], [0.0, 0.0], [2.0, 0.0]) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_point_jumping_across_a_link_is_caught() {
        let (a, b) = ([0.0, 0.0], [2.0, 0.0]);
        assert!(point_crosses_moving_segment(
            [1.0, 0.3],
            [1.0, -0.3],
            a,
            b,
            a,
            b
        ));
        assert!(!point_crosses_moving_segment(
            [3.0, 0.3],
            [3.0, -0.3],
            a,
            b,
            a,
            b
        ));
        assert!(!point_crosses_moving_segment(
            [1.0, 0.3],
            [1.0, 0.1],
            a,
            b,
            a,
            b
        ));
    }
}
