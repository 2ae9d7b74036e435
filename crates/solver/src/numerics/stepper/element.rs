//! The cell's element on lanes: corner buffers, the kernel's constants, interpolation to the
//! points, gradients, scatter back to the corners, and the column loads they read.

use super::params::StepParams;
use super::quiet::Quiet;
use super::{NQ, PAD};
use crate::lanes::{Mask, LANES, M2, V};
use crate::numerics::grid::Rows;
use crate::numerics::state::Fields;

/// What one column of cells gives its corners: one array per quantity and corner, offset by one
/// row (index r + 1 holds cell r), so that node j reads its cells j − 1 and j at j and j + 1, and
/// the cells that do not exist (below row 0, above the top) read as the zeros kept at 0 and ny.
pub(super) struct Corners {
    pub(super) data: Vec<f64>,
    pub(super) stride: usize,
}

impl Corners {
    pub(super) fn new(ny: usize) -> Self {
        let stride = ny + PAD;
        Corners {
            data: vec![0.0; NQ * 4 * stride],
            stride,
        }
    }
    #[inline(always)]
    pub(super) fn at(&self, q: usize, corner: usize) -> &[f64] {
        let o = (q * 4 + corner) * self.stride;
        &self.data[o..o + self.stride]
    }
    #[inline(always)]
    pub(super) fn put(&mut self, q: usize, corner: usize, r: usize, v: V) {
        let o = (q * 4 + corner) * self.stride + r + 1;
        v.store(&mut self.data, o);
    }
    /// Quantity q at the four corners of cell rows r..r+LANES.
    #[inline(always)]
    pub(super) fn put4(&mut self, q: usize, r: usize, v: [V; 4]) {
        self.put(q, 0, r, v[0]);
        self.put(q, 1, r, v[1]);
        self.put(q, 2, r, v[2]);
        self.put(q, 3, r, v[3]);
    }
    pub(super) fn clear(&mut self) {
        self.data.fill(0.0);
    }
}

/// The constants of the cell kernel: the 1D Gauss weights n0 = (1 − 1/√3)/2 (far) and n1 = 1 − n0
/// (near), 1/h, the quadrature weight w = h²/4 of a square cell, the rows' geometry and the
/// step's parameters.
#[derive(Clone, Copy)]
pub(super) struct Consts {
    /// The grid's rows: per cell row 1/dy, h/dy and h·dy/4 ([`Consts::row`]).
    pub(super) rows: &'static Rows,
    /// Whether the rows are graded (else every row is a square cell's, and [`Consts::row`]
    /// gives 1/h, 1 and w in every lane).
    pub(super) graded: bool,
    pub(super) n0: f64,
    pub(super) n1: f64,
    pub(super) ih: f64,
    pub(super) w: f64,
    pub(super) p: StepParams,
    /// P1: values at the points are the triangles' centroid values ([`Element`]).
    pub(super) p1: bool,
    /// The points' weights, by the parity of the block's first cell row (Q1: w everywhere; P1:
    /// 2w at the cell's two triangles, 0 at the other two points).
    pub(super) wq: [[V; 4]; 2],
    /// The points that exist (P1: the cell's two triangles), by the same parity.
    pub(super) on: [[Mask; 4]; 2],
    /// The mass an intact cell gives each corner, Σ_q w_q N_a(x_q), as the general path computes
    /// it, by the same parity.
    pub(super) m_intact: [[V; 4]; 2],
}

/// The geometry of cell rows r..r+LANES: 1/dy, h/dy (the y-terms' scale against the x-terms',
/// which carry 1/h), and the quadrature weight h·dy/4. On a uniform grid 1/h, exactly 1, and w,
/// so the kernel's uniform bits are those of the scalar constants.
#[derive(Clone, Copy)]
pub(super) struct RowGeom {
    pub(super) iy: V,
    pub(super) ry: V,
    pub(super) w: V,
}

impl Consts {
    /// The geometry of cell rows r..r+LANES, `G`: of graded rows (read from the table); else
    /// the uniform grid's constants, which the compiler folds (the product with an exact 1 is
    /// dropped), so the uniform kernel carries no cost of the graded rows.
    #[inline(always)]
    pub(super) fn row_of<const G: bool>(&self, r: usize) -> RowGeom {
        if G {
            let rows = self.rows;
            RowGeom {
                iy: V::load(&rows.inv_dy, r),
                ry: V::load(&rows.ratio_y, r),
                w: V::load(&rows.w, r),
            }
        } else {
            RowGeom {
                iy: V::splat(self.ih),
                ry: V::splat(1.0),
                w: V::splat(self.w),
            }
        }
    }
    /// [`Consts::row_of`] decided at run time, for the passes outside the main kernel.
    #[inline(always)]
    pub(super) fn row(&self, r: usize) -> RowGeom {
        if self.graded {
            self.row_of::<true>(r)
        } else {
            self.row_of::<false>(r)
        }
    }
}

/// P1's values at the four points, the centroid of the triangle at corner q: ⅓ of f at its three
/// corners, all but the opposite corner q ^ 3.
#[inline(always)]
pub(super) fn centroids(f: &[V; 4]) -> [V; 4] {
    let s = (f[0] + f[1]) + (f[2] + f[3]);
    let t = 1.0 / 3.0;
    [
        (s - f[3]) * t,
        (s - f[2]) * t,
        (s - f[1]) * t,
        (s - f[0]) * t,
    ]
}

/// A bilinear field at the four Gauss points (index a + 2b, a along x, b along y) from its
/// corners (0 bottom-left, 1 bottom-right, 2 top-left, 3 top-right), with ∂/∂x at the two
/// Gauss rows b and ∂/∂y at the two Gauss columns a (Q1: ∂ₓ depends on y only, ∂ᵧ on x only).
#[inline(always)]
pub(super) fn interp<const P1: bool>(k: &Consts, iy: V, f: &[V; 4]) -> ([V; 4], [V; 2], [V; 2]) {
    let (n0, n1) = (k.n0, k.n1);
    let l = [n1 * f[0] + n0 * f[2], n0 * f[0] + n1 * f[2]];
    let r = [n1 * f[1] + n0 * f[3], n0 * f[1] + n1 * f[3]];
    let q = if P1 {
        centroids(f)
    } else {
        [
            n1 * l[0] + n0 * r[0],
            n0 * l[0] + n1 * r[0],
            n1 * l[1] + n0 * r[1],
            n0 * l[1] + n1 * r[1],
        ]
    };
    let dx = [(r[0] - l[0]) * k.ih, (r[1] - l[1]) * k.ih];
    let (dl, dr) = (f[2] - f[0], f[3] - f[1]);
    let dy = [(n1 * dl + n0 * dr) * iy, (n0 * dl + n1 * dr) * iy];
    (q, dx, dy)
}

/// φ at the four Gauss points clamped to [0, 1], g(φ) there, and ∂φ/∂x, ∂φ/∂y as [`interp`]
/// gives them: what the forces and the measurements both need of a cell that is not intact.
pub(super) type PhasePoints = ([V; 4], [V; 4], [V; 2], [V; 2]);

/// [`PhasePoints`] from the corner values of φ, `iy` = 1/dy of the block's rows.
#[inline(always)]
pub(super) fn phase_points<const P1: bool>(k: &Consts, iy: V, ph: &[V; 4]) -> PhasePoints {
    let (pv, dx, dy) = interp::<P1>(k, iy, ph);
    let pc = [
        pv[0].clamp01(),
        pv[1].clamp01(),
        pv[2].clamp01(),
        pv[3].clamp01(),
    ];
    let gq = [g_l(pc[0]), g_l(pc[1]), g_l(pc[2]), g_l(pc[3])];
    (pc, gq, dx, dy)
}

/// The values at the four Gauss points only.
#[inline(always)]
pub(super) fn interp_values<const P1: bool>(k: &Consts, f: &[V; 4]) -> [V; 4] {
    if P1 {
        return centroids(f);
    }
    let (n0, n1) = (k.n0, k.n1);
    let l = [n1 * f[0] + n0 * f[2], n0 * f[0] + n1 * f[2]];
    let r = [n1 * f[1] + n0 * f[3], n0 * f[1] + n1 * f[3]];
    [
        n1 * l[0] + n0 * r[0],
        n0 * l[0] + n1 * r[0],
        n1 * l[1] + n0 * r[1],
        n0 * l[1] + n1 * r[1],
    ]
}

/// The transpose of [`interp_values`]: corner a gets Σ_q Q_q N_a(x_q).
#[inline(always)]
pub(super) fn scatter<const P1: bool>(k: &Consts, q: &[V; 4]) -> [V; 4] {
    if P1 {
        // Corner a lies in every triangle but the opposite one's, a ^ 3: the transpose of
        // [`centroids`].
        return centroids(q);
    }
    let (n0, n1) = (k.n0, k.n1);
    // t[ax][b] = Σ_a Q(a, b) N¹_ax(a)
    let t0 = [n1 * q[0] + n0 * q[1], n1 * q[2] + n0 * q[3]];
    let t1 = [n0 * q[0] + n1 * q[1], n0 * q[2] + n1 * q[3]];
    [
        n1 * t0[0] + n0 * t0[1],
        n1 * t1[0] + n0 * t1[1],
        n0 * t0[0] + n1 * t0[1],
        n0 * t1[0] + n1 * t1[1],
    ]
}

/// The divergence part of a scatter: corner a gets Σ_q (X_q ∂ₓN_a + Y_q ∂ᵧN_a) where X varies
/// with the Gauss row only after summing over a (`xs[b]` = Σ_a X(a, b)) and Y with the Gauss column
/// (`ys[a]` = Σ_b Y(a, b)). ∂ₓN carries 1/h and ∂ᵧN 1/dy = (h/dy)/h: `ry` = h/dy of the block's
/// rows (exactly 1 on a uniform grid, where the product changes no bit).
#[inline(always)]
pub(super) fn scatter_grad(k: &Consts, ry: V, xs: [V; 2], ys: [V; 2]) -> [V; 4] {
    let (n0, n1) = (k.n0, k.n1);
    let a = [n1 * xs[0] + n0 * xs[1], n0 * xs[0] + n1 * xs[1]];
    let b = [
        (n1 * ys[0] + n0 * ys[1]) * ry,
        (n0 * ys[0] + n1 * ys[1]) * ry,
    ];
    [
        (-a[0] - b[0]) * k.ih,
        (a[0] - b[1]) * k.ih,
        (b[0] - a[1]) * k.ih,
        (a[1] + b[1]) * k.ih,
    ]
}

/// ∂ₓ at the two Gauss rows and ∂ᵧ at the two Gauss columns of a bilinear field (`iy` = 1/dy).
#[inline(always)]
pub(super) fn grad_parts(k: &Consts, iy: V, f: &[V; 4]) -> ([V; 2], [V; 2]) {
    let (n0, n1, ih) = (k.n0, k.n1, k.ih);
    let (b, t, l, r) = (f[1] - f[0], f[3] - f[2], f[2] - f[0], f[3] - f[1]);
    (
        [(n1 * b + n0 * t) * ih, (n0 * b + n1 * t) * ih],
        [(n1 * l + n0 * r) * iy, (n0 * l + n1 * r) * iy],
    )
}

/// The corner arrays a node column sums over its four cells: per quantity, corners 1 and 3 of the
/// cell column to its left, then 0 and 2 of the one to its right. Sliced once per column, so
/// that a block's loads check nothing beyond the column's own bound.
pub(super) struct Gather<'a> {
    pub(super) arrays: [[&'a [f64]; 4]; NQ],
}

impl<'a> Gather<'a> {
    #[inline(always)]
    pub(super) fn new(left: &'a Corners, right: &'a Corners) -> Self {
        Gather {
            arrays: std::array::from_fn(|q| {
                [left.at(q, 1), left.at(q, 3), right.at(q, 0), right.at(q, 2)]
            }),
        }
    }
    /// The sum of quantity q at node rows j..j+LANES, in that fixed order.
    #[inline(always)]
    pub(super) fn sum(&self, q: usize, j: usize) -> V {
        let [l1, l3, r0, r2] = self.arrays[q];
        (V::load(l1, j + 1) + V::load(l3, j)) + (V::load(r0, j + 1) + V::load(r2, j))
    }
}

/// H at the four Gauss points from the corner displacements.
#[inline(always)]
pub(super) fn gradients(k: &Consts, iy: V, ux: &[V; 4], uy: &[V; 4]) -> [M2; 4] {
    let (xx, xy) = grad_parts(k, iy, ux);
    let (yx, yy) = grad_parts(k, iy, uy);
    [
        M2::new(xx[0], xy[0], yx[0], yy[0]),
        M2::new(xx[0], xy[1], yx[0], yy[1]),
        M2::new(xx[1], xy[0], yx[1], yy[0]),
        M2::new(xx[1], xy[1], yx[1], yy[1]),
    ]
}

/// D_q = e_q − e_c − ½|v|²_q at the Gauss points (SPEC §2), |v|² interpolated from the nodes.
#[inline(always)]
pub(super) fn drive<const P1: bool>(k: &Consts, e: &[V; 4], v2: &[V; 4]) -> [V; 4] {
    if k.p.kinetic_term {
        let v = interp_values::<P1>(k, v2);
        [
            e[0] - k.p.e_c - 0.5 * v[0],
            e[1] - k.p.e_c - 0.5 * v[1],
            e[2] - k.p.e_c - 0.5 * v[2],
            e[3] - k.p.e_c - 0.5 * v[3],
        ]
    } else {
        [
            e[0] - k.p.e_c,
            e[1] - k.p.e_c,
            e[2] - k.p.e_c,
            e[3] - k.p.e_c,
        ]
    }
}

/// Loads a node field at the corners of cell rows r..r+LANES of cell column c; `n` cells are real.
#[inline(always)]
pub(super) fn corner_loads(f: &[f64], ny: usize, c: usize, r: usize, n: usize, pad: f64) -> [V; 4] {
    let a = c * ny + r;
    if n == LANES {
        [
            V::load(f, a),
            V::load(f, a + ny),
            V::load(f, a + 1),
            V::load(f, a + ny + 1),
        ]
    } else {
        let (nb, nt) = ((ny - r).min(LANES), (ny - r - 1).min(LANES));
        [
            V::load_partial(f, a, nb, pad),
            V::load_partial(f, a + ny, nb, pad),
            V::load_partial(f, a + 1, nt, pad),
            V::load_partial(f, a + ny + 1, nt, pad),
        ]
    }
}

/// The same from two per-column arrays (left and right node columns), padded.
#[inline(always)]
pub(super) fn corner_cols(l: &[f64], r: &[f64], at: usize) -> [V; 4] {
    [
        V::load(l, at),
        V::load(r, at),
        V::load(l, at + 1),
        V::load(r, at + 1),
    ]
}

/// |v|² of node column i into `out` (padded with zeros), at the blocks of `rows` only: the rest
/// is not read.
#[inline(always)]
pub(super) fn speed2_column(
    f: &Fields,
    ny: usize,
    i: usize,
    out: &mut [f64],
    rows: (usize, usize),
) {
    let mut j = rows.0 / LANES * LANES;
    while j < rows.1.min(ny) {
        let n = (ny - j).min(LANES);
        let a = i * ny + j;
        let (px, py, m) = if n == LANES {
            (V::load(&f.px, a), V::load(&f.py, a), V::load(&f.mass, a))
        } else {
            (
                V::load_partial(&f.px, a, n, 0.0),
                V::load_partial(&f.py, a, n, 0.0),
                V::load_partial(&f.mass, a, n, 1.0),
            )
        };
        let v2 = (px * px + py * py) / (m * m);
        v2.store_partial(out, j, n);
        j += LANES;
    }
}

/// The node rows of |v|² that cell column c reads: the corners of its blocks that compute D_q
/// (those that are not quiet, and those in `band`, whose D_q is stored). Found from the quiet
/// flags 64 blocks at a time ([`Quiet::cell_word`]).
pub(super) fn v2_rows(
    quiet: &Quiet,
    c: usize,
    ncell: usize,
    band: (usize, usize),
) -> (usize, usize) {
    let nb = ncell.div_ceil(LANES);
    let (mut lo, mut hi) = (usize::MAX, 0);
    // The blocks b that overlap the band: LANES·b < band.1 and LANES·(b + 1) > band.0.
    let (blo, bhi) = (band.0 / LANES, band.1.div_ceil(LANES).min(nb));
    if blo < bhi {
        (lo, hi) = (blo, bhi);
    }
    for w in 0..nb.div_ceil(64) {
        let valid = if (w + 1) * 64 <= nb {
            !0
        } else {
            (1u64 << (nb - w * 64)) - 1
        };
        let busy = !quiet.cell_word(c, w) & valid;
        if busy != 0 {
            lo = lo.min(w * 64 + busy.trailing_zeros() as usize);
            hi = hi.max(w * 64 + 64 - busy.leading_zeros() as usize);
        }
    }
    if lo < hi {
        (lo * LANES, (hi - 1) * LANES + LANES + 1)
    } else {
        (0, 0)
    }
}

/// The union of two row ranges (empty ones are ignored).
pub(super) fn union(a: (usize, usize), b: (usize, usize)) -> (usize, usize) {
    match (a.0 < a.1, b.0 < b.1) {
        (true, true) => (a.0.min(b.0), a.1.max(b.1)),
        (true, false) => a,
        (false, _) => b,
    }
}

/// g(φ) = φ³(4 − 3φ), g′ = 12φ²(1 − φ), g″ = φ(24 − 36φ) on lanes (as in [`crate::model::phasefield`]).
#[inline(always)]
pub(super) fn g_l(x: V) -> V {
    x * x * x * (4.0 - 3.0 * x)
}
#[inline(always)]
pub(super) fn dg_l(x: V) -> V {
    12.0 * x * x * (1.0 - x)
}
#[inline(always)]
pub(super) fn d2g_l(x: V) -> V {
    x * (24.0 - 36.0 * x)
}
