//! The grid: a uniform lattice of nx × ny nodes with spacing h, stored column-major (y fastest) so
//! that the treadmill drops a column with one move, and the Q1 cell geometry shared by every pass
//! (2×2 Gauss points, shape functions and their gradients).

/// Node lattice of the strip x ∈ [0, L_x], y ∈ [−L_y/2, L_y/2] (grid frame; add `shift·h` for the lab).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub h: f64,
}

impl Grid {
    pub fn new(nx: usize, ny: usize, h: f64) -> Self {
        assert!(nx >= 3 && ny >= 3, "grid too small");
        Grid { nx, ny, h }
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
        (j as f64 - 0.5 * (self.ny - 1) as f64) * self.h
    }
    pub fn lx(&self) -> f64 {
        (self.nx - 1) as f64 * self.h
    }
    pub fn ly(&self) -> f64 {
        (self.ny - 1) as f64 * self.h
    }
    /// Lumped area A_a = Σ_q w_q N_a(x_q): h² inside, h²/2 on edges, h²/4 at corners.
    #[inline(always)]
    pub fn area(&self, i: usize, j: usize) -> f64 {
        let fx = if i == 0 || i == self.nx - 1 { 0.5 } else { 1.0 };
        let fy = if j == 0 || j == self.ny - 1 { 0.5 } else { 1.0 };
        self.h * self.h * fx * fy
    }
}

/// Corner order inside a cell: 0 = bottom-left (i, j), 1 = bottom-right (i+1, j),
/// 2 = top-left (i, j+1), 3 = top-right (i+1, j+1).
#[derive(Clone, Copy, Debug)]
pub struct Quadrature {
    /// Shape functions N_a at each Gauss point q: `n[q][a]`.
    pub n: [[f64; 4]; 4],
    /// ∂N_a/∂x and ∂N_a/∂y at q (already divided by h).
    pub gx: [[f64; 4]; 4],
    pub gy: [[f64; 4]; 4],
    /// Quadrature weight h²/4.
    pub w: f64,
}

impl Quadrature {
    pub fn new(h: f64) -> Self {
        let s = 1.0 / 3.0f64.sqrt();
        let pts = [0.5 * (1.0 - s), 0.5 * (1.0 + s)];
        let mut q = Quadrature {
            n: [[0.0; 4]; 4],
            gx: [[0.0; 4]; 4],
            gy: [[0.0; 4]; 4],
            w: 0.25 * h * h,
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
            q.gy[k] = [-(1.0 - xi) / h, -xi / h, (1.0 - xi) / h, xi / h];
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
    }
}
