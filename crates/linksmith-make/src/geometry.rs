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

/// Indices of the convex hull of `points`, counter-clockwise (y up), collinear points left
/// out (Andrew's monotone chain). Two indices when every point lies on one line, one when
/// all coincide.
pub fn convex_hull(points: &[Point]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        points[a][0]
            .total_cmp(&points[b][0])
            .then(points[a][1].total_cmp(&points[b][1]))
    });
    order.dedup_by(|a, b| points[*a] == points[*b]);
    if order.len() < 3 {
        return order;
    }
    let turn =
        |o: usize, a: usize, b: usize| cross(sub(points[a], points[o]), sub(points[b], points[o]));
    let mut hull: Vec<usize> = Vec::with_capacity(2 * order.len());
    for pass in 0..2 {
        let start = hull.len();
        let chain: Box<dyn Iterator<Item = &usize>> = if pass == 0 {
            Box::new(order.iter())
        } else {
            Box::new(order.iter().rev())
        };
        for &p in chain {
            while hull.len() >= start + 2
                && turn(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        // The last point of each chain is the first of the other.
        hull.pop();
    }
    if hull.len() < 2 {
        // Every point on one line: keep its two ends.
        return vec![order[0], order[order.len() - 1]];
    }
    hull
}

/// True when `p` lies inside or on the convex polygon `polygon` (counter-clockwise, at
/// least three vertices).
fn inside_convex(p: Point, polygon: &[Point]) -> bool {
    let n = polygon.len();
    n >= 3
        && (0..n).all(|k| cross(sub(polygon[(k + 1) % n], polygon[k]), sub(p, polygon[k])) >= 0.0)
}

/// The edges of an outline: a polygon's sides, a segment's one side, a point's degenerate one.
fn edges(polygon: &[Point]) -> impl Iterator<Item = (Point, Point)> + '_ {
    let n = polygon.len();
    let count = if n >= 3 { n } else { 1 };
    (0..count).map(move |k| (polygon[k], polygon[(k + 1) % n]))
}

/// Distance from `p` to the convex outline `polygon` (counter-clockwise vertices; two for a
/// segment): zero inside.
pub fn distance_point_polygon(p: Point, polygon: &[Point]) -> f64 {
    if inside_convex(p, polygon) {
        return 0.0;
    }
    edges(polygon)
        .map(|(a, b)| distance_point_segment(p, a, b))
        .fold(f64::INFINITY, f64::min)
}

/// Distance between two convex outlines (counter-clockwise vertices; two for a segment):
/// zero when they overlap, one inside the other included.
pub fn distance_polygon_polygon(a: &[Point], b: &[Point]) -> f64 {
    if a.iter().any(|&p| inside_convex(p, b)) || b.iter().any(|&p| inside_convex(p, a)) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for (p1, p2) in edges(a) {
        for (q1, q2) in edges(b) {
            best = best.min(distance_segment_segment(p1, p2, q1, q2));
        }
    }
    best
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

    #[test]
    fn hull_drops_inner_and_collinear_points() {
        let points = [
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [1.0, 0.5],
            [2.0, 2.0],
            [0.0, 2.0],
        ];
        assert_eq!(convex_hull(&points), vec![0, 1, 4, 5]);
        assert_eq!(
            convex_hull(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]),
            vec![0, 2]
        );
        assert_eq!(convex_hull(&[[1.0, 1.0], [0.0, 0.0]]), vec![1, 0]);
    }

    #[test]
    fn polygon_distances_see_containment() {
        let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert_eq!(distance_point_polygon([1.0, 1.0], &square), 0.0);
        assert!((distance_point_polygon([3.0, 1.0], &square) - 1.0).abs() < 1e-15);
        // A segment wholly inside, one crossing, one apart.
        assert_eq!(
            distance_polygon_polygon(&square, &[[0.5, 0.5], [1.5, 1.5]]),
            0.0
        );
        assert_eq!(
            distance_polygon_polygon(&square, &[[-1.0, 1.0], [3.0, 1.0]]),
            0.0
        );
        let apart = distance_polygon_polygon(&square, &[[3.0, 0.0], [3.0, 2.0]]);
        assert!((apart - 1.0).abs() < 1e-15);
        // Two segments: the same as the segment-segment distance.
        let (p, q) = ([[0.0, 0.0], [2.0, 0.0]], [[0.0, 0.5], [2.0, 0.5]]);
        assert_eq!(
            distance_polygon_polygon(&p, &q),
            distance_segment_segment(p[0], p[1], q[0], q[1])
        );
    }
}
