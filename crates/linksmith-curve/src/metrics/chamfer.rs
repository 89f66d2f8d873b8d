//! Nearest neighbours on a uniform grid and the bi-directional Chamfer distance, with its
//! subgradient.

use super::squared_distance;
use crate::error::{Error, Result};

/// A uniform grid over a point set for exact nearest-neighbour queries (about two points
/// per cell). [`NearestGrid::rebuild`] reuses its buffers.
#[derive(Clone, Debug, Default)]
pub struct NearestGrid {
    points: Vec<[f64; 2]>,
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// `cell_start[c]..cell_start[c + 1]` indexes `items` for cell `c = j * nx + i`.
    cell_start: Vec<u32>,
    items: Vec<u32>,
}

impl NearestGrid {
    /// Builds the grid over `points`.
    pub fn new(points: &[[f64; 2]]) -> Self {
        let mut grid = Self::default();
        grid.rebuild(points);
        grid
    }

    /// Rebuilds over new points, reusing the allocations.
    pub fn rebuild(&mut self, points: &[[f64; 2]]) {
        self.points.clear();
        self.points.extend_from_slice(points);
        let n = points.len().max(1);
        let (lo, hi) = crate::preprocess::bounding_box(points).unwrap_or(([0.0; 2], [0.0; 2]));
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        // About two points per cell over the bounding box. (Cells sized to the spacing of
        // points along a curve were tried: queries far from the other curve then search
        // many rings, which made the 2000-point benchmark 4x slower.)
        let target_cells = (n as f64 / 2.0).max(1.0);
        let mut cell = if w > 0.0 && h > 0.0 {
            (w * h / target_cells).sqrt()
        } else {
            w.max(h) / target_cells
        };
        if !(cell.is_finite() && cell > 0.0) {
            cell = 1.0;
        }
        // Keep the cell count bounded for very elongated sets.
        let max_cells = 4 * n + 16;
        loop {
            let nx = (w / cell).floor() as usize + 1;
            let ny = (h / cell).floor() as usize + 1;
            if nx.saturating_mul(ny) <= max_cells {
                self.nx = nx;
                self.ny = ny;
                break;
            }
            cell *= 1.5;
        }
        self.origin = lo;
        self.cell = cell;
        let cells = self.nx * self.ny;
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for &p in points {
            let c = self.cell_of(p);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.items.clear();
        self.items.resize(points.len(), 0);
        let mut fill: Vec<u32> = self.cell_start[..cells].to_vec();
        for (k, &p) in points.iter().enumerate() {
            let c = self.cell_of(p);
            self.items[fill[c] as usize] = k as u32;
            fill[c] += 1;
        }
    }

    fn axis_cell(&self, value: f64, origin: f64, count: usize) -> usize {
        let f = ((value - origin) / self.cell).floor();
        if f.is_nan() || f < 0.0 {
            0
        } else {
            (f as usize).min(count - 1)
        }
    }

    fn cell_of(&self, p: [f64; 2]) -> usize {
        let i = self.axis_cell(p[0], self.origin[0], self.nx);
        let j = self.axis_cell(p[1], self.origin[1], self.ny);
        j * self.nx + i
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the grid holds no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest indexed point to `q`: `(index, squared distance)`; `None` when empty.
    pub fn nearest(&self, q: [f64; 2]) -> Option<(usize, f64)> {
        if self.points.is_empty() {
            return None;
        }
        let cx = self.axis_cell(q[0], self.origin[0], self.nx) as i64;
        let cy = self.axis_cell(q[1], self.origin[1], self.ny) as i64;
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let margin = 1e-9 * self.cell;
        let mut best = (usize::MAX, f64::INFINITY);
        let mut r = 0i64;
        loop {
            let (x0, x1, y0, y1) = (cx - r, cx + r, cy - r, cy + r);
            // Once the ring's sides lie left and right of the grid, only its top and bottom
            // rows hold cells: skip the rows between (else a thin vertical set, one column
            // wide, costs every far query the square of its ring count).
            let sides_outside = x0 < 0 && x1 > nx - 1;
            let (row_lo, row_hi) = (y0.max(0), y1.min(ny - 1));
            let rows: [Option<std::ops::RangeInclusive<i64>>; 2] = if sides_outside {
                [
                    (y0 >= 0).then_some(y0..=y0),
                    (y1 < ny && y1 != y0).then_some(y1..=y1),
                ]
            } else {
                [Some(row_lo..=row_hi), None]
            };
            for j in rows.into_iter().flatten().flatten() {
                let full_row = j == y0 || j == y1;
                let mut visit = |i: i64| {
                    let c = (j * nx + i) as usize;
                    let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                    for &k in &self.items[s..e] {
                        let d = squared_distance(q, self.points[k as usize]);
                        if d < best.1 || (d == best.1 && (k as usize) < best.0) {
                            best = (k as usize, d);
                        }
                    }
                };
                if full_row {
                    for i in x0.max(0)..=x1.min(nx - 1) {
                        visit(i);
                    }
                } else {
                    if x0 >= 0 {
                        visit(x0);
                    }
                    if x1 < nx && x1 != x0 {
                        visit(x1);
                    }
                }
            }
            // Lower bound on the distance to any point outside the searched block.
            let mut bound = f64::INFINITY;
            if x0 > 0 {
                bound = bound.min(q[0] - (self.origin[0] + x0 as f64 * self.cell));
            }
            if x1 < nx - 1 {
                bound = bound.min(self.origin[0] + (x1 + 1) as f64 * self.cell - q[0]);
            }
            if y0 > 0 {
                bound = bound.min(q[1] - (self.origin[1] + y0 as f64 * self.cell));
            }
            if y1 < ny - 1 {
                bound = bound.min(self.origin[1] + (y1 + 1) as f64 * self.cell - q[1]);
            }
            if bound == f64::INFINITY {
                break;
            }
            let bound = bound - margin;
            if bound > 0.0 && best.1 < bound * bound {
                break;
            }
            r += 1;
        }
        Some(best)
    }
}

/// Reusable grids for repeated Chamfer distances (no allocation once warmed up).
#[derive(Clone, Debug, Default)]
pub struct ChamferWorkspace {
    grid_a: NearestGrid,
    grid_b: NearestGrid,
}

impl ChamferWorkspace {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::default()
    }

    /// [`chamfer_distance`] reusing this workspace.
    pub fn chamfer_distance(&mut self, a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
        if a.is_empty() || b.is_empty() {
            return f64::NAN;
        }
        self.grid_a.rebuild(a);
        self.grid_b.rebuild(b);
        one_way(a, &self.grid_b) + one_way(b, &self.grid_a)
    }

    /// [`chamfer_distance_grad`] reusing this workspace.
    pub fn chamfer_distance_grad(
        &mut self,
        target: &[[f64; 2]],
        path: &[[f64; 2]],
        grad_path: &mut [[f64; 2]],
    ) -> Result<f64> {
        if grad_path.len() != path.len() {
            return Err(Error::LengthMismatch {
                operation: "the Chamfer gradient buffer",
                left: path.len(),
                right: grad_path.len(),
            });
        }
        grad_path.fill([0.0; 2]);
        if target.is_empty() || path.is_empty() {
            return Ok(f64::NAN);
        }
        self.grid_a.rebuild(target);
        self.grid_b.rebuild(path);
        let mut total = 0.0;
        let wt = 1.0 / target.len() as f64;
        let mut sum = 0.0;
        for &t in target {
            if let Some((j, d2)) = self.grid_b.nearest(t) {
                let d = d2.sqrt();
                sum += d;
                if d > 0.0 {
                    let p = path[j];
                    grad_path[j][0] += wt * (p[0] - t[0]) / d;
                    grad_path[j][1] += wt * (p[1] - t[1]) / d;
                }
            }
        }
        total += sum * wt;
        let wp = 1.0 / path.len() as f64;
        let mut sum = 0.0;
        for (j, &p) in path.iter().enumerate() {
            if let Some((k, d2)) = self.grid_a.nearest(p) {
                let d = d2.sqrt();
                sum += d;
                if d > 0.0 {
                    let t = target[k];
                    grad_path[j][0] += wp * (p[0] - t[0]) / d;
                    grad_path[j][1] += wp * (p[1] - t[1]) / d;
                }
            }
        }
        total += sum * wp;
        Ok(total)
    }
}

fn one_way(from: &[[f64; 2]], to: &NearestGrid) -> f64 {
    let sum: f64 = from
        .iter()
        .map(|&p| to.nearest(p).map_or(f64::NAN, |(_, d2)| d2.sqrt()))
        .sum();
    sum / from.len() as f64
}

/// Bi-directional Chamfer distance (see the module docs), with grid nearest neighbours:
/// about `O(N)` for well-spread curves. `NaN` when either set is empty.
pub fn chamfer_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    ChamferWorkspace::new().chamfer_distance(a, b)
}

/// [`chamfer_distance`] by brute force, `O(|a| |b|)`: the test oracle.
pub fn chamfer_distance_brute_force(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::NAN;
    }
    let way = |from: &[[f64; 2]], to: &[[f64; 2]]| {
        from.iter()
            .map(|&p| {
                to.iter()
                    .map(|&q| squared_distance(p, q))
                    .fold(f64::INFINITY, f64::min)
                    .sqrt()
            })
            .sum::<f64>()
            / from.len() as f64
    };
    way(a, b) + way(b, a)
}

/// Chamfer distance and its subgradient with respect to the path points, written into
/// `grad_path` (same length as `path`). Each nearest-neighbour pair contributes
/// `(p - t) / |p - t|` weighted by `1/|target|` or `1/|path|`; coincident pairs contribute 0.
pub fn chamfer_distance_grad(
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    grad_path: &mut [[f64; 2]],
) -> Result<f64> {
    ChamferWorkspace::new().chamfer_distance_grad(target, path, grad_path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::test_support::random_curve;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn grid_nearest_matches_brute_force_including_far_queries() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [1, 2, 5, 50, 500] {
            let pts = random_curve(&mut rng, n);
            let grid = NearestGrid::new(&pts);
            for _ in 0..200 {
                let q = [rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0)];
                let (_, d) = grid.nearest(q).unwrap();
                let brute = pts
                    .iter()
                    .map(|&p| squared_distance(p, q))
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(d, brute);
            }
        }
        // Degenerate sets: collinear and coincident.
        let line: Vec<[f64; 2]> = (0..100).map(|i| [i as f64, 0.0]).collect();
        assert_eq!(NearestGrid::new(&line).nearest([50.2, 3.0]).unwrap().0, 50);
        // One column wide (a vertical stroke, straight or slightly bent): far queries on
        // every side, where the search skips the rows between its ring's top and bottom.
        for bend in [0.0, 1e-7, 1e-3] {
            let column: Vec<[f64; 2]> = (0..500)
                .map(|i| {
                    let y = i as f64 * 0.01;
                    [bend * (y - 2.5).powi(2), y]
                })
                .collect();
            let grid = NearestGrid::new(&column);
            for _ in 0..200 {
                let q = [rng.random_range(-6.0..6.0), rng.random_range(-4.0..9.0)];
                let brute = column
                    .iter()
                    .map(|&p| squared_distance(p, q))
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(
                    grid.nearest(q).unwrap().1,
                    brute,
                    "query {q:?}, bend {bend}"
                );
            }
        }
        let same = vec![[1.0, 1.0]; 10];
        assert!(NearestGrid::new(&same).nearest([0.0, 0.0]).is_some());
        assert!(NearestGrid::new(&[]).nearest([0.0, 0.0]).is_none());
    }

    #[test]
    fn chamfer_known_value() {
        let a = [[0.0, 0.0], [1.0, 0.0]];
        let b = [[0.0, 1.0]];
        // a->b: (1 + sqrt 2)/2; b->a: 1.
        let expected = (1.0 + 2f64.sqrt()) / 2.0 + 1.0;
        assert!((chamfer_distance(&a, &b) - expected).abs() < 1e-15);
        assert!((chamfer_distance_brute_force(&a, &b) - expected).abs() < 1e-15);
        assert!(chamfer_distance(&[], &b).is_nan());
    }
}
