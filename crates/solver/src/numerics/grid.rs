//! The grid: nx × ny nodes, columns uniform at spacing h, rows at the scene's y (uniform at h, or
//! graded: [`crate::model::grading`]), stored column-major (y fastest) so that the treadmill
//! drops a column with one move, and the Q1 cell geometry shared by every pass (2×2 Gauss
//! points, shape functions and their gradients).
//!
//! The rows live in the grid as a `&'static` [`Rows`] table, interned once per distinct geometry
//! (a process holds one table per (ny, h, rows) it ever built, a few kB each), so that [`Grid`]
//! stays `Copy` and free to pass by value through the parallel passes and the observers, as it
//! is everywhere: an `Arc` would cost a reference count on every copy and a clone at each of
//! its many by-value uses, for no gain, since a grid's rows never change.

use std::sync::{Mutex, OnceLock};

/// Spare entries after the kernel's per-row arrays, so that a lane load at the last cell row
/// stays in bounds.
pub const ROW_PAD: usize = 16;

/// The rows of a grid: their y and what the cell passes read per cell row.
#[derive(Debug, PartialEq)]
pub struct Rows {
    /// y of each node row (ξ, grid frame).
    pub y: Vec<f64>,
    /// Height of each cell row r (between node rows r and r + 1); a uniform grid's are h.
    pub dy: Vec<f64>,
    /// Whether the rows are graded (else uniform: y_j = (j − (ny−1)/2)·h).
    pub graded: bool,
    /// Per cell row, padded by [`ROW_PAD`], what the stepper's kernel loads: 1/dy, h/dy (the
    /// y-terms' scale against the x-terms'), and the quadrature weight h·dy/4.
    pub(crate) inv_dy: Vec<f64>,
    pub(crate) ratio_y: Vec<f64>,
    pub(crate) w: Vec<f64>,
    /// The smallest cell side, min(h, min dy): what the stability limits see.
    pub h_min: f64,
}

impl Rows {
    fn build(h: f64, y: Vec<f64>, graded: bool) -> Rows {
        let ny = y.len();
        let dy: Vec<f64> = if graded {
            crate::model::grading::spacings(h, &y)
        } else {
            vec![h; ny - 1]
        };
        // Uniform: the kernel's own 1/h and h²/4, not 1/(y_{j+1} − y_j).
        let pad = |v: Vec<f64>, fill: f64| {
            let mut v = v;
            v.resize(ny - 1 + ROW_PAD, fill);
            v
        };
        let (inv_dy, ratio_y, w) = if graded {
            (
                pad(dy.iter().map(|d| 1.0 / d).collect(), 1.0 / h),
                pad(dy.iter().map(|d| h / d).collect(), 1.0),
                pad(dy.iter().map(|d| 0.25 * h * d).collect(), 0.25 * h * h),
            )
        } else {
            (
                pad(vec![1.0 / h; ny - 1], 1.0 / h),
                pad(vec![1.0; ny - 1], 1.0),
                pad(vec![0.25 * h * h; ny - 1], 0.25 * h * h),
            )
        };
        let h_min = dy.iter().fold(h, |m, &d| m.min(d));
        Rows {
            y,
            dy,
            graded,
            inv_dy,
            ratio_y,
            w,
            h_min,
        }
    }

    /// The interned table of these rows.
    fn intern(h: f64, y: Vec<f64>, graded: bool) -> &'static Rows {
        static TABLES: OnceLock<Mutex<Vec<&'static Rows>>> = OnceLock::new();
        let mut tables = TABLES
            .get_or_init(|| Mutex::new(Vec::new()))
            .lock()
            .expect("the row tables' lock");
        let same = |r: &Rows| {
            r.graded == graded
                && r.y.len() == y.len()
                && r.y.iter().zip(&y).all(|(a, b)| a.to_bits() == b.to_bits())
                && (graded || r.dy[0].to_bits() == h.to_bits())
        };
        if let Some(r) = tables.iter().find(|r| same(r)) {
            return r;
        }
        let r: &'static Rows = Box::leak(Box::new(Rows::build(h, y, graded)));
        tables.push(r);
        r
    }
}

/// Node lattice of the strip x ∈ [0, L_x], y ∈ [−L_y/2, L_y/2] (grid frame; add `shift·h` for the lab).
#[derive(Clone, Copy, Debug)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub h: f64,
    rows: &'static Rows,
}

impl PartialEq for Grid {
    fn eq(&self, o: &Grid) -> bool {
        self.nx == o.nx
            && self.ny == o.ny
            && self.h == o.h
            && (std::ptr::eq(self.rows, o.rows) || self.rows == o.rows)
    }
}

impl Grid {
    /// A uniform grid: rows at spacing h, y = 0 on row (ny − 1)/2 when ny is odd.
    pub fn new(nx: usize, ny: usize, h: f64) -> Self {
        assert!(nx >= 3 && ny >= 3, "grid too small");
        let y = (0..ny)
            .map(|j| (j as f64 - 0.5 * (ny - 1) as f64) * h)
            .collect();
        Grid {
            nx,
            ny,
            h,
            rows: Rows::intern(h, y, false),
        }
    }
    /// A grid with columns at spacing h and node rows at `y` (increasing; graded rows from
    /// [`crate::model::grading::graded_rows`]).
    pub fn with_rows(nx: usize, h: f64, y: Vec<f64>) -> Self {
        assert!(nx >= 3 && y.len() >= 3, "grid too small");
        assert!(y.windows(2).all(|w| w[1] > w[0]), "rows must increase");
        Grid {
            nx,
            ny: y.len(),
            h,
            rows: Rows::intern(h, y, true),
        }
    }
    /// The rows' table.
    #[inline(always)]
    pub fn rows(&self) -> &'static Rows {
        self.rows
    }
    /// Whether the rows are graded.
    pub fn graded(&self) -> bool {
        self.rows.graded
    }
    /// Node index of column i, row j.
    #[inline(always)]
    pub fn idx(&self, i: usize, j: usize) -> usize {
        i * self.ny + j
    }
    pub fn nodes(&self) -> usize {
        self.nx * self.ny
    }
    pub fn cells(&self) -> usize {
        (self.nx - 1) * (self.ny - 1)
    }
    /// Reference x of column i in the grid frame.
    #[inline]
    pub fn x(&self, i: usize) -> f64 {
        i as f64 * self.h
    }
    /// Reference y of row j (the mid-line y = 0 is row (ny−1)/2 when ny is odd).
    #[inline]
    pub fn y(&self, j: usize) -> f64 {
        self.rows.y[j]
    }
    /// Height of cell row r.
    #[inline]
    pub fn dy(&self, r: usize) -> f64 {
        self.rows.dy[r]
    }
    /// The smallest cell side: h, or the smallest row spacing if that is smaller.
    pub fn h_min(&self) -> f64 {
        self.rows.h_min
    }
    /// The cell row whose [y_r, y_{r+1}) holds y, clamped to the grid.
    pub fn cell_row(&self, y: f64) -> usize {
        let ys = &self.rows.y;
        ys.partition_point(|&v| v <= y)
            .saturating_sub(1)
            .min(self.ny - 2)
    }
    /// The Q1 geometry of every cell row (one entry for a uniform grid, whose rows are all
    /// alike): index it with [`Grid::quad_row`].
    pub fn row_quadratures(&self) -> Vec<Quadrature> {
        if self.rows.graded {
            self.rows
                .dy
                .iter()
                .map(|&d| Quadrature::cell(self.h, d))
                .collect()
        } else {
            vec![Quadrature::new(self.h)]
        }
    }
    /// The entry of [`Grid::row_quadratures`] for cell row r.
    #[inline]
    pub fn quad_row(qs: &[Quadrature], r: usize) -> &Quadrature {
        if qs.len() == 1 {
            &qs[0]
        } else {
            &qs[r]
        }
    }
    pub fn lx(&self) -> f64 {
        (self.nx - 1) as f64 * self.h
    }
    pub fn ly(&self) -> f64 {
        if self.rows.graded {
            self.rows.y[self.ny - 1] - self.rows.y[0]
        } else {
            (self.ny - 1) as f64 * self.h
        }
    }
    /// Lumped area A_a = Σ_q w_q N_a(x_q): h·(dy below + dy above)/2 inside (h² on a uniform
    /// grid), half of that on the left and right edges, one side's only on the top and bottom.
    #[inline(always)]
    pub fn area(&self, i: usize, j: usize) -> f64 {
        let fx = if i == 0 || i == self.nx - 1 { 0.5 } else { 1.0 };
        if self.rows.graded {
            let below = if j > 0 { self.rows.dy[j - 1] } else { 0.0 };
            let above = if j + 1 < self.ny {
                self.rows.dy[j]
            } else {
                0.0
            };
            self.h * 0.5 * (below + above) * fx
        } else {
            let fy = if j == 0 || j == self.ny - 1 { 0.5 } else { 1.0 };
            self.h * self.h * fx * fy
        }
    }
}

/// Corner order inside a cell: 0 = bottom-left (i, j), 1 = bottom-right (i+1, j),
/// 2 = top-left (i, j+1), 3 = top-right (i+1, j+1).
#[derive(Clone, Copy, Debug)]
pub struct Quadrature {
    /// Shape functions N_a at each Gauss point q: `n[q][a]`.
    pub n: [[f64; 4]; 4],
    /// ∂N_a/∂x and ∂N_a/∂y at q (already divided by the cell's sides).
    pub gx: [[f64; 4]; 4],
    pub gy: [[f64; 4]; 4],
    /// Quadrature weight h·dy/4.
    pub w: f64,
    /// The points' offsets from the cell's lower-left corner, as fractions of its sides.
    pub pts: [f64; 2],
}

impl Quadrature {
    /// A square cell of side h.
    pub fn new(h: f64) -> Self {
        Quadrature::cell(h, h)
    }
    /// A cell h wide and dy high.
    pub fn cell(h: f64, dy: f64) -> Self {
        let s = 1.0 / 3.0f64.sqrt();
        let pts = [0.5 * (1.0 - s), 0.5 * (1.0 + s)];
        let mut q = Quadrature {
            n: [[0.0; 4]; 4],
            gx: [[0.0; 4]; 4],
            gy: [[0.0; 4]; 4],
            w: 0.25 * h * dy,
            pts,
        };
        for (k, (a, b)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
            let (xi, eta) = (pts[a], pts[b]);
            q.n[k] = [
                (1.0 - xi) * (1.0 - eta),
                xi * (1.0 - eta),
                (1.0 - xi) * eta,
                xi * eta,
            ];
            q.gx[k] = [-(1.0 - eta) / h, (1.0 - eta) / h, -eta / h, eta / h];
            q.gy[k] = [-(1.0 - xi) / dy, -xi / dy, (1.0 - xi) / dy, xi / dy];
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn shape_functions_partition_unity_and_gradients_sum_to_zero() {
        let q = Quadrature::new(0.25);
        for k in 0..4 {
            assert!((q.n[k].iter().sum::<f64>() - 1.0).abs() < 1e-15);
            assert!(q.gx[k].iter().sum::<f64>().abs() < 1e-12);
            assert!(q.gy[k].iter().sum::<f64>().abs() < 1e-12);
        }
        let g = Grid::new(5, 5, 0.25);
        let total: f64 = (0..5)
            .flat_map(|i| (0..5).map(move |j| (i, j)))
            .map(|(i, j)| g.area(i, j))
            .sum();
        assert!((total - 1.0).abs() < 1e-12);
        // Graded rows: the areas still tile the box.
        let g = Grid::with_rows(5, 0.25, vec![-1.0, -0.4, 0.0, 0.3, 1.0]);
        let total: f64 = (0..5)
            .flat_map(|i| (0..5).map(move |j| (i, j)))
            .map(|(i, j)| g.area(i, j))
            .sum();
        assert!((total - 2.0).abs() < 1e-12, "{total}");
        assert_eq!(g.h_min(), 0.25);
        assert_eq!(
            (
                g.cell_row(-1.0),
                g.cell_row(0.1),
                g.cell_row(0.99),
                g.cell_row(5.0)
            ),
            (0, 2, 3, 3)
        );
    }
}
