//! The time stepper: one step of the variational Q1 discretisation (SPEC §2, §5), generic over the
//! material so each law gets its own loop.
//!
//! The discrete energy is U = Σ_cells Σ_q w_q [½κ|∇φ_q|² + g(φ_q)(e(H_q) − e_c)] with 2×2 Gauss
//! points, T = ½ Σ_a |p_a|²/m_a with the mass lumped from the same quadrature,
//! m_a = max(Σ_q w_q g(φ_q) N_a(x_q), g_floor A_a). Forces are −∂U/∂u_a; the φ residual is
//! ∂(U − T)/∂φ_a, so D_q = e_q − e_c − ½|v|²_q carries the kinetic term. Leapfrog on (u, p):
//! p ← p + Δt f(uⁿ, φⁿ); u ← u + Δt p/m. φ takes n_sub explicit sub-steps whose stabilising
//! reaction part is implicit with its row sum (SPEC §9, item 1):
//! φ_a ← φ_a − Δt_φ χ R_a / (A_a + Δt_φ χ Σ_q w_q max(0, g″(φ_q) D_q) N_a(x_q)).
//!
//! The step adapts to the material's stiffening (the driver lowers Δt to Δt_base/√s over cells
//! that carry load, g ≥ drag_g_thr). Light cells are left out of that — a wide-open broken band
//! of a stiffening law would otherwise stall the run — and instead their nodes are mass-scaled:
//! m_a ≥ Σ_q w_q g(φ_q) N_a s_c / s_allow, with s_c the cell's stiffening and
//! s_allow = (Δt_base/Δt)², which keeps ω Δt inside the stability limit. Broken material has no
//! physical inertia to speak of, so this only slows the motion of nodes that carry no load.
//!
//! One pass does everything: node columns are split into fixed-width chunks run in parallel, and
//! each chunk rolls a pair of cell-column buffers and gathers every node's sum from its four cells
//! in a fixed order. The chunk width does not depend on the thread count, so results are
//! bit-identical for any number of threads. New values go to a second set of fields (double
//! buffering), since neighbouring chunks read the old ones.

use crate::grid::Grid;
use crate::lanes::{Mask, LANES, M2, V};
#[cfg(test)]
use crate::material::Linear;
use crate::material::{Centre, Material};
#[cfg(test)]
use crate::phasefield::d2g;
use crate::state::{Fields, State};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Node columns per parallel chunk (fixed, for determinism across thread counts). Each chunk
/// computes the cell column left of its first node column again (its halo), so the width sets that
/// overhead: 32 against 16 halves it, ≈ 4–5% of a step at 1000² (docs/performance.md, "Session
/// 23"). The width changes no field, only how the energy ledger's sums are grouped (≈ 10⁻¹⁵).
const CHUNK: usize = 32;

/// The finite element on the node grid (the scene's `element`).
///
/// P1 runs through the same cell kernel: a triangle with its right angle at corner q has the
/// gradient Q1's kernel gives at "Gauss point" q when the 1D weights are (n0, n1) = (0, 1) (∂ₓ
/// along the cell edge through q, ∂ᵧ along the other), so P1 is Q1's four points with those
/// weights, the two triangles of the cell's diagonal weighted h²/2 each and the other two 0, and
/// values at the triangle's centroid (⅓ of each of its corners) instead of Q1's tensor weights.
/// The inactive points cost as much as active ones (P1 takes about Q1's time per step, for half
/// the points): this is a check, not a fast path. Left as Q1's on P1: the lumped node areas A_a of the φ
/// update and the mass floor on the left and right edge columns (P1's alternate 4/3 and 2/3 of
/// Q1's h²/2 there), and the band-energy and ℓ observers ([`crate::grid`]'s Q1 geometry).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Element {
    #[default]
    Q1,
    /// Diagonal / (corners 0–3; the triangles at corners 1 and 2) in even cell rows, \ (1–2;
    /// triangles at 0 and 3) in odd ones: mirror-symmetric about every node row, and unchanged by
    /// the treadmill's shift of whole columns.
    P1Alternating,
}

impl Element {
    pub fn is_q1(&self) -> bool {
        *self == Element::Q1
    }
    /// The bound on ω_max² h² of linear elasticity (c_s = 1, c_d = 2) with the lumped mass: Q1's
    /// 4(c_d² + c_s²) = 20 (its exact value is 16); P1-alternating's is 21.71 (power iteration
    /// on a periodic 8 × 8 patch), bounded by 22.
    pub fn omega2_bound(&self) -> f64 {
        match self {
            Element::Q1 => 20.0,
            Element::P1Alternating => 22.0,
        }
    }
    /// The largest eigenvalue of the lumped Laplacian, times h²: Q1's 9-point one 4, P1's
    /// 5-point one 8.
    pub fn laplacian_bound(&self) -> f64 {
        match self {
            Element::Q1 => 4.0,
            Element::P1Alternating => 8.0,
        }
    }
}

/// What the top and bottom edges hold besides u_y = ±ε₀L_y/2 (SPEC §4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Grips {
    /// Zero shear traction (SPEC §4 as written): u_x is free on the grips, and the strip holds
    /// only ≈ 3/4 of W (docs/validation.md, session 17).
    Sliding,
    /// u_x = 0 on the grips too: fixed grips, under which the pre-strained state
    /// u = (0, ε₀y) is in equilibrium with the traction-free left edge, so that W = L_y·e(H₀) is
    /// the energy a crack finds per unit advance (docs/validation.md, session 17). The default
    /// since session 18.
    #[default]
    Clamped,
}

/// How a cell's energy is integrated (the scene's `quadrature`).
///
/// `Gauss`: the 2×2 Gauss points in every cell. `Expanded` **[ours]**: in the quiet cells (φ = 1
/// at all four corners) of a law that has the expansion ([`Material::EXPANDED`]: neo-Hookean),
/// the same 2×2 Gauss sum written about the cell's centre, one evaluation of the law per cell
/// instead of four ([`quiet_expanded`]). Over a Q1 cell J is affine, J_q = J₀ + X_q J_x +
/// Y_q J_y, and ½|F|² is quadratic, so the sum is h²[e(F₀) + a²|d̂|² + ¼f″(J₀)a²S] up to the
/// terms of fourth order in the variation of J across the cell, at most f⁗(J₀)a⁴S²/16 per area,
/// with a²S = a²(J_x² + J_y²) its variance over the points (a = h/2√3, f = J⁻², d̂ = ∂²u/∂x∂y).
/// A block takes it only where a²S ≤ [`EXPANSION_TAU`] in every lane and J₀ is far enough
/// above NH's `J_EXT` ((J₀ − J_EXT)² ≥ 2a²S); the other blocks, and blocks whose D_q is stored,
/// take the Gauss points. On measuring steps the expanded cells measure the expanded energy
/// and the least J of their points. The far field passes; cells near the tip, whose J varies
/// faster, mostly do not.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Quadrature {
    #[default]
    Gauss,
    Expanded,
}

impl Quadrature {
    pub fn is_gauss(&self) -> bool {
        *self == Quadrature::Gauss
    }
}

/// The largest variance of J over a cell's Gauss points, a²|∇J|², that [`Quadrature::Expanded`]
/// expands: the dropped fourth-order terms are then ≤ 7.5 J₀⁻⁶ τ² ≈ 10⁻¹¹ per area (NH,
/// J₀ ≈ 1), against e ≈ 0.1 in the loaded far field, and the corner forces, their derivatives,
/// are off by O(τ^{3/2}): 2.6·10⁻⁹ of them at a²S = 2.4·10⁻⁷ in
/// `tests::expanded_quadrature_is_the_gauss_sum_to_fourth_order`, so ≈ 2·10⁻⁸ at the bound.
/// With 10⁻⁴ instead, a 60 × 30 run's tip moved 1.3·10⁻³ ξ off the Gauss run's by t = 40; with
/// 10⁻⁶, 2·10⁻⁷ ξ (docs/performance.md, "Session 28").
pub const EXPANSION_TAU: f64 = 1e-6;

/// The per-run constants of a step.
#[derive(Clone, Copy, Debug)]
pub struct StepParams {
    pub e_c: f64,
    pub kappa: f64,
    pub chi: f64,
    /// This step's Δt, and the previous one (the kick spans their mean).
    pub dt: f64,
    pub dt_prev: f64,
    /// φ sub-steps this step; [`StepParams::set_dt`] keeps it at ⌈Δt/Δt_φ,max⌉.
    pub n_sub: usize,
    /// The explicit φ diffusion limit Δt_φ,max.
    pub dt_phi_max: f64,
    pub kinetic_term: bool,
    /// The irreversibility: φ may not increase where φ < this (0 = off; the scene's
    /// `irreversible_below` when `irreversible`).
    pub irreversible_below: f64,
    pub freeze_phi: bool,
    pub g_floor: f64,
    pub drag_gamma: f64,
    pub drag_g_thr: f64,
    /// Mass scaling of light material: m_a ≥ Σ w g N_a s_c / s_allow (see [`Stepper::step`]).
    pub mass_scaling: bool,
    /// The stiffening the current Δt tolerates, (Δt_base/Δt)².
    pub s_allow: f64,
    pub eps0: f64,
    /// Extra velocity damping rate of every node, in c_s/ξ: the scene's `damping`, raised during
    /// the relaxation phase.
    pub damping: f64,
    /// The scene's `mass_mix` (0: lumped mass only).
    pub mass_mix: f64,
    pub element: Element,
    pub grips: Grips,
    pub quadrature: Quadrature,
}

impl StepParams {
    /// Changes Δt for the next step, and the φ sub-steps with it.
    pub fn set_dt(&mut self, dt: f64) {
        self.dt_prev = self.dt;
        self.dt = dt;
        self.n_sub = if self.freeze_phi {
            1
        } else {
            (dt / self.dt_phi_max).ceil().max(1.0) as usize
        };
    }
}

/// Why a step failed. Cells are (column, row) in the grid frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Failure {
    NonFinite { cell: (usize, usize) },
    NonPositiveJacobian { cell: (usize, usize), j: f64 },
    EnergyGrowth { total: f64, initial: f64 },
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NonFinite { cell } => {
                write!(f, "non-finite energy or stress in cell {cell:?}")
            }
            Failure::NonPositiveJacobian { cell, j } => {
                write!(
                    f,
                    "det F = {j:.4} ≤ 0 in intact material (φ ≥ ½), cell {cell:?}"
                )
            }
            Failure::EnergyGrowth { total, initial } => {
                write!(f, "total energy grew from {initial:.6e} to {total:.6e}")
            }
        }
    }
}

/// What one step measured, summed in a fixed order.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StepStats {
    /// Σ w g(φ) e(H) at uⁿ, φⁿ.
    pub elastic: f64,
    /// Σ w [½κ|∇φ|² + e_c(1 − g(φ))] at φⁿ.
    pub surface: f64,
    /// ½ Σ |p|²/m, averaged over the two half steps around tⁿ.
    pub kinetic: f64,
    /// Energy released by the φ dynamics in this step, −Σ_a R_a Δφ_a over the sub-steps.
    pub dissipated: f64,
    /// Kinetic energy taken by the drag on nearly massless nodes in this step.
    pub drag: f64,
    /// Kinetic energy taken by the sponges in this step (it leaves the box).
    pub absorbed: f64,
    /// Smallest det F over quadrature points with φ ≥ ½, and over all points.
    pub min_j_intact: f64,
    pub min_j: f64,
    /// Where the smallest det F is (cell column, row).
    pub min_j_cell: (usize, usize),
    /// The fastest node: its speed |v|, mass per area m/A, φ and (column, row).
    pub vmax: f64,
    pub vmax_mass: f64,
    pub vmax_phi: f64,
    pub vmax_node: (usize, usize),
    /// Nodes whose φ < ½ tried to increase (held by the irreversibility).
    pub healed: u64,
    /// Largest [`Material::stiffening`] over cells that carry load (g ≥ drag_g_thr).
    pub stiffening: f64,
    /// Cells where the TNH regulariser or the NH J-extension acted is not tracked here.
    #[serde(skip)]
    pub failure: Option<Failure>,
}

impl StepStats {
    fn empty() -> Self {
        StepStats {
            min_j_intact: f64::INFINITY,
            min_j: f64::INFINITY,
            ..Default::default()
        }
    }
    fn merge(&mut self, o: &StepStats) {
        self.elastic += o.elastic;
        self.surface += o.surface;
        self.kinetic += o.kinetic;
        self.dissipated += o.dissipated;
        self.drag += o.drag;
        self.absorbed += o.absorbed;
        self.min_j_intact = self.min_j_intact.min(o.min_j_intact);
        if o.min_j < self.min_j {
            self.min_j = o.min_j;
            self.min_j_cell = o.min_j_cell;
        }
        if o.vmax > self.vmax {
            self.vmax = o.vmax;
            self.vmax_mass = o.vmax_mass;
            self.vmax_phi = o.vmax_phi;
            self.vmax_node = o.vmax_node;
        }
        self.healed += o.healed;
        self.stiffening = self.stiffening.max(o.stiffening);
        if self.failure.is_none() {
            self.failure = o.failure.clone();
        }
    }
}

/// Quantities a cell gives its corners.
const FX: usize = 0;
const FY: usize = 1;
const MASS: usize = 2;
const MS: usize = 3;
const RES: usize = 4;
const POS: usize = 5;
const NQ: usize = 6;
/// Padding of the per-column scratch arrays, so that every lane load stays in bounds.
const PAD: usize = 2 * LANES;
/// Nodes with φ below this take the φ sub-steps (with their neighbourhood); elsewhere φ = 1 to
/// within 10⁻⁹ and g′(φ) ≈ 0.
const PHI_ACTIVE: f64 = 1.0 - 1e-9;
/// A φ update that lands within 10⁻¹² of 1 lands on 1 (g changes by 6·10⁻²⁴ there). Without it
/// the φ profile's exponential tail, and round-off, leave φ = 1 − tiny over most of the box,
/// and no block would be [`Quiet`].
const PHI_SNAP: f64 = 1.0 - 1e-12;

/// Which blocks of [`LANES`] rows can skip the φ work of the main pass without changing a bit.
/// A node block is quiet when φ is exactly 1 within one block and one column of it: every cell
/// it touches is intact, so its φ residual is exactly zero and its φ stays 1. A cell block is
/// quiet when every node block that reads it is quiet, so nobody reads its residual or implicit
/// weight. Built per chunk from the φ the step starts from (one compare per node), as bit sets
/// of blocks per column.
struct Quiet {
    /// Per column `c0 + k` (at k·nw), bit b: φ = 1 at every node of block b (and of its two
    /// neighbour blocks, after the erosion). Columns and blocks off the grid count as 1.
    ones: Vec<u64>,
    /// Quiet node blocks of column `c0 + 1 + k`.
    node: Vec<u64>,
    c0: isize,
    nw: usize,
    on: bool,
}

impl Quiet {
    fn new() -> Self {
        Quiet {
            ones: Vec::new(),
            node: Vec::new(),
            c0: 0,
            nw: 0,
            on: false,
        }
    }

    /// Flags for the node columns i0..i1 of a chunk and the cell columns i0 − 1..i1 it computes.
    /// Inlined, so that it runs on the main pass's instruction set.
    #[inline(always)]
    fn fill(&mut self, phi: &[f64], grid: Grid, i0: usize, i1: usize, on: bool) {
        self.on = on;
        if !on {
            return;
        }
        let ny = grid.ny;
        let nw = ny.div_ceil(LANES).div_ceil(64);
        let (c0, width) = (i0 as isize - 2, i1 - i0 + 4);
        self.c0 = c0;
        self.nw = nw;
        self.ones.clear();
        self.ones.resize(width * nw, !0);
        for k in 0..width {
            let c = c0 + k as isize;
            if c < 0 || c as usize >= grid.nx {
                continue;
            }
            let col = &phi[c as usize * ny..(c as usize + 1) * ny];
            let words = &mut self.ones[k * nw..(k + 1) * nw];
            for (b, rows) in col.chunks(LANES).enumerate() {
                let ones = if rows.len() == LANES {
                    V::load(rows, 0).eq(V::splat(1.0)).all()
                } else {
                    rows.iter().all(|&x| x == 1.0)
                };
                if !ones {
                    words[b / 64] &= !(1u64 << (b % 64));
                }
            }
            // Erode along the column: block b needs blocks b − 1 and b + 1 too.
            let mut carry = 1u64;
            for w in 0..nw {
                let x = words[w];
                let next = if w + 1 < nw { words[w + 1] & 1 } else { 1 };
                words[w] = x & ((x << 1) | carry) & ((x >> 1) | (next << 63));
                carry = x >> 63;
            }
        }
        self.node.clear();
        for k in 0..width - 2 {
            for w in 0..nw {
                let o = |kk: usize| self.ones[kk * nw + w];
                self.node.push(o(k) & o(k + 1) & o(k + 2));
            }
        }
    }

    /// Node block b of node column i (i0 − 1 ≤ i ≤ i1).
    #[inline(always)]
    fn node(&self, i: usize, b: usize) -> bool {
        self.on
            && (self.node[(i as isize - self.c0 - 1) as usize * self.nw + b / 64] >> (b % 64)) & 1
                == 1
    }

    /// Cell block b of cell column c: read by node blocks b and b + 1 of node columns c and c + 1
    /// (a block past the top has no nodes and counts as quiet).
    #[inline(always)]
    fn cell(&self, c: usize, b: usize) -> bool {
        let top = |i: usize| b + 1 >= self.nw * 64 || self.node(i, b + 1);
        self.node(c, b) && self.node(c + 1, b) && top(c) && top(c + 1)
    }

    /// [`Quiet::cell`] of cell blocks 64w..64w + 64 of cell column c, one per bit: the same rule
    /// on words, for scans. (The cell kernel keeps [`Quiet::cell`]: `cell` through this word ran
    /// 1.3% slower in paired runs. The v2_rows test pins the two to each other.)
    fn cell_word(&self, c: usize, w: usize) -> u64 {
        if !self.on {
            return 0;
        }
        let at = |i: usize, w: usize| self.node[(i as isize - self.c0 - 1) as usize * self.nw + w];
        let both = |w: usize| at(c, w) & at(c + 1, w);
        let x = both(w);
        // Block b also needs node block b + 1: bit 0 of the next word, or quiet past the top.
        let next = if w + 1 < self.nw { both(w + 1) & 1 } else { 1 };
        x & ((x >> 1) | (next << 63))
    }
}

/// What one column of cells gives its corners: one array per quantity and corner, offset by one
/// row (index r + 1 holds cell r), so that node j reads its cells j − 1 and j at j and j + 1, and
/// the cells that do not exist (below row 0, above the top) read as the zeros kept at 0 and ny.
struct Corners {
    data: Vec<f64>,
    stride: usize,
}

impl Corners {
    fn new(ny: usize) -> Self {
        let stride = ny + PAD;
        Corners {
            data: vec![0.0; NQ * 4 * stride],
            stride,
        }
    }
    #[inline(always)]
    fn at(&self, q: usize, corner: usize) -> &[f64] {
        let o = (q * 4 + corner) * self.stride;
        &self.data[o..o + self.stride]
    }
    #[inline(always)]
    fn put(&mut self, q: usize, corner: usize, r: usize, v: V) {
        let o = (q * 4 + corner) * self.stride + r + 1;
        v.store(&mut self.data, o);
    }
    /// Quantity q at the four corners of cell rows r..r+LANES.
    #[inline(always)]
    fn put4(&mut self, q: usize, r: usize, v: [V; 4]) {
        self.put(q, 0, r, v[0]);
        self.put(q, 1, r, v[1]);
        self.put(q, 2, r, v[2]);
        self.put(q, 3, r, v[3]);
    }
    fn clear(&mut self) {
        self.data.fill(0.0);
    }
}

/// The constants of the cell kernel: the 1D Gauss weights n0 = (1 − 1/√3)/2 (far) and n1 = 1 − n0
/// (near), 1/h, the quadrature weight w = h²/4 and the step's parameters.
#[derive(Clone, Copy)]
struct Consts {
    n0: f64,
    n1: f64,
    ih: f64,
    w: f64,
    p: StepParams,
    /// P1: values at the points are the triangles' centroid values ([`Element`]).
    p1: bool,
    /// The points' weights, by the parity of the block's first cell row (Q1: w everywhere; P1:
    /// 2w at the cell's two triangles, 0 at the other two points).
    wq: [[V; 4]; 2],
    /// The points that exist (P1: the cell's two triangles), by the same parity.
    on: [[Mask; 4]; 2],
    /// The mass an intact cell gives each corner, Σ_q w_q N_a(x_q), as the general path computes
    /// it, by the same parity.
    m_intact: [[V; 4]; 2],
}

/// P1's values at the four points, the centroid of the triangle at corner q: ⅓ of f at its three
/// corners, all but the opposite corner q ^ 3.
#[inline(always)]
fn centroids(f: &[V; 4]) -> [V; 4] {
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
fn interp<const P1: bool>(k: &Consts, f: &[V; 4]) -> ([V; 4], [V; 2], [V; 2]) {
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
    let dy = [(n1 * dl + n0 * dr) * k.ih, (n0 * dl + n1 * dr) * k.ih];
    (q, dx, dy)
}

/// φ at the four Gauss points clamped to [0, 1], g(φ) there, and ∂φ/∂x, ∂φ/∂y as [`interp`]
/// gives them: what the forces and the measurements both need of a cell that is not intact.
type PhasePoints = ([V; 4], [V; 4], [V; 2], [V; 2]);

/// [`PhasePoints`] from the corner values of φ.
#[inline(always)]
fn phase_points<const P1: bool>(k: &Consts, ph: &[V; 4]) -> PhasePoints {
    let (pv, dx, dy) = interp::<P1>(k, ph);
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
fn interp_values<const P1: bool>(k: &Consts, f: &[V; 4]) -> [V; 4] {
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
fn scatter<const P1: bool>(k: &Consts, q: &[V; 4]) -> [V; 4] {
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
/// (`ys[a]` = Σ_b Y(a, b)).
#[inline(always)]
fn scatter_grad(k: &Consts, xs: [V; 2], ys: [V; 2]) -> [V; 4] {
    let (n0, n1) = (k.n0, k.n1);
    let a = [n1 * xs[0] + n0 * xs[1], n0 * xs[0] + n1 * xs[1]];
    let b = [n1 * ys[0] + n0 * ys[1], n0 * ys[0] + n1 * ys[1]];
    [
        (-a[0] - b[0]) * k.ih,
        (a[0] - b[1]) * k.ih,
        (b[0] - a[1]) * k.ih,
        (a[1] + b[1]) * k.ih,
    ]
}

/// ∂ₓ at the two Gauss rows and ∂ᵧ at the two Gauss columns of a bilinear field.
#[inline(always)]
fn grad_parts(k: &Consts, f: &[V; 4]) -> ([V; 2], [V; 2]) {
    let (n0, n1, ih) = (k.n0, k.n1, k.ih);
    let (b, t, l, r) = (f[1] - f[0], f[3] - f[2], f[2] - f[0], f[3] - f[1]);
    (
        [(n1 * b + n0 * t) * ih, (n0 * b + n1 * t) * ih],
        [(n1 * l + n0 * r) * ih, (n0 * l + n1 * r) * ih],
    )
}

/// The corner arrays a node column sums over its four cells: per quantity, corners 1 and 3 of the
/// cell column to its left, then 0 and 2 of the one to its right. Sliced once per column, so
/// that a block's loads check nothing beyond the column's own bound.
struct Gather<'a> {
    arrays: [[&'a [f64]; 4]; NQ],
}

impl<'a> Gather<'a> {
    #[inline(always)]
    fn new(left: &'a Corners, right: &'a Corners) -> Self {
        Gather {
            arrays: std::array::from_fn(|q| {
                [left.at(q, 1), left.at(q, 3), right.at(q, 0), right.at(q, 2)]
            }),
        }
    }
    /// The sum of quantity q at node rows j..j+LANES, in that fixed order.
    #[inline(always)]
    fn sum(&self, q: usize, j: usize) -> V {
        let [l1, l3, r0, r2] = self.arrays[q];
        (V::load(l1, j + 1) + V::load(l3, j)) + (V::load(r0, j + 1) + V::load(r2, j))
    }
}

/// H at the four Gauss points from the corner displacements.
#[inline(always)]
fn gradients(k: &Consts, ux: &[V; 4], uy: &[V; 4]) -> [M2; 4] {
    let (xx, xy) = grad_parts(k, ux);
    let (yx, yy) = grad_parts(k, uy);
    [
        M2::new(xx[0], xy[0], yx[0], yy[0]),
        M2::new(xx[0], xy[1], yx[0], yy[1]),
        M2::new(xx[1], xy[0], yx[1], yy[0]),
        M2::new(xx[1], xy[1], yx[1], yy[1]),
    ]
}

/// D_q = e_q − e_c − ½|v|²_q at the Gauss points (SPEC §2), |v|² interpolated from the nodes.
#[inline(always)]
fn drive<const P1: bool>(k: &Consts, e: &[V; 4], v2: &[V; 4]) -> [V; 4] {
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
fn corner_loads(f: &[f64], ny: usize, c: usize, r: usize, n: usize, pad: f64) -> [V; 4] {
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
fn corner_cols(l: &[f64], r: &[f64], at: usize) -> [V; 4] {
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
fn speed2_column(f: &Fields, ny: usize, i: usize, out: &mut [f64], rows: (usize, usize)) {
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
fn v2_rows(quiet: &Quiet, c: usize, ncell: usize, band: (usize, usize)) -> (usize, usize) {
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
fn union(a: (usize, usize), b: (usize, usize)) -> (usize, usize) {
    match (a.0 < a.1, b.0 < b.1) {
        (true, true) => (a.0.min(b.0), a.1.max(b.1)),
        (true, false) => a,
        (false, _) => b,
    }
}

/// Per-column lane accumulators of the cell kernel's measurements.
struct CellAcc {
    elastic: V,
    surface: V,
    min_j: V,
    min_j_row: V,
    min_j_intact: V,
}

impl CellAcc {
    fn new() -> Self {
        CellAcc {
            elastic: V::ZERO,
            surface: V::ZERO,
            min_j: V::splat(f64::INFINITY),
            min_j_row: V::ZERO,
            min_j_intact: V::splat(f64::INFINITY),
        }
    }
    /// The least J of cell rows r..r+LANES (lanes that are not cells: +∞) into the column's
    /// minimum and its row.
    #[inline(always)]
    fn note_min_j(&mut self, r: usize, cellmin: V) {
        let better = cellmin.lt(self.min_j);
        self.min_j = better.select(cellmin, self.min_j);
        self.min_j_row = better.select(V::splat(r as f64) + V::iota(), self.min_j_row);
    }
    /// Folds the column into the chunk's stats (lowest row first among equal minima, so the
    /// first cell in row order wins as a sequential scan would have it).
    fn finish(self, c: usize, st: &mut StepStats, energy: &mut [f64; 2]) {
        energy[0] += self.elastic.hsum();
        energy[1] += self.surface.hsum();
        let (mut m, mut row) = (f64::INFINITY, 0.0);
        let (mj, mr) = (self.min_j.to_array(), self.min_j_row.to_array());
        for l in 0..LANES {
            let (v, r) = (mj[l], mr[l]);
            if v < m || (v == m && r < row) {
                m = v;
                row = r;
            }
        }
        if m < st.min_j {
            st.min_j = m;
            st.min_j_cell = (c, row as usize);
        }
        st.min_j_intact = st.min_j_intact.min(self.min_j_intact.hmin());
    }
}

/// What every pass over a block of cells starts from: H, e and P at the four Gauss points and φ
/// at the corners (1 for a quiet block).
struct Points {
    hq: [M2; 4],
    e: [V; 4],
    pk: [M2; 4],
    ph: [V; 4],
    /// φ = 1 at all corners in all lanes: g = 1, g′ = 0, g″ = −12, ∇φ = 0, so the general φ path
    /// would give the same bits there and can be skipped.
    intact: bool,
}

/// [`Points`] of cell rows r..r+LANES of cell column c (`n` real); `calm`: the block is quiet.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn points<M: Material>(
    mat: &M,
    k: &Consts,
    f: &Fields,
    ny: usize,
    c: usize,
    r: usize,
    n: usize,
    calm: bool,
) -> Points {
    let ux = corner_loads(&f.ux, ny, c, r, n, 0.0);
    let uy = corner_loads(&f.uy, ny, c, r, n, 0.0);
    let ph = if calm {
        [V::splat(1.0); 4]
    } else {
        corner_loads(&f.phi, ny, c, r, n, 1.0)
    };
    let hq = gradients(k, &ux, &uy);
    // Spelled out: as a loop over q, LLVM vectorises across the four points with scatters.
    let (e0, p0) = mat.energy_stress_lanes(hq[0]);
    let (e1, p1) = mat.energy_stress_lanes(hq[1]);
    let (e2, p2) = mat.energy_stress_lanes(hq[2]);
    let (e3, p3) = mat.energy_stress_lanes(hq[3]);
    let intact = calm
        || ph[0]
            .min(ph[1])
            .min(ph[2])
            .min(ph[3])
            .eq(V::splat(1.0))
            .all();
    Points {
        hq,
        e: [e0, e1, e2, e3],
        pk: [p0, p1, p2, p3],
        ph,
        intact,
    }
}

/// Everything one cell column c (between node columns c and c+1) gives its corners, LANES cell rows
/// at a time, and its D_q where `dst` asks for them. `MEASURE` (the measuring steps' instance,
/// `meas` given): the column's measurements go into `meas` as well ([`measure_block`]), from
/// the values the forces use. A second instance, not a runtime branch in one: behind a branch,
/// LLVM kept the measurements' inputs alive on every step and the force loop ran 17% slower.
#[inline(always)]
fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>) {
    let ColumnJob {
        cols,
        out,
        mut dst,
        stiffest,
        mut meas,
    } = job;
    debug_assert_eq!(MEASURE, meas.is_some());
    // The element is decided here, once per column: Q1's blocks carry none of P1's weights.
    if cols.k.p1 {
        cell_blocks::<M, MEASURE, true>(&cols, out, &mut dst, stiffest, &mut meas);
    } else {
        cell_blocks::<M, MEASURE, false>(&cols, out, &mut dst, stiffest, &mut meas);
    }
}

/// The blocks of one cell column on one element: full blocks without masks; the last, partial
/// one with them.
#[inline(always)]
fn cell_blocks<M: Material, const MEASURE: bool, const P1: bool>(
    cols: &CellCol<'_, M>,
    out: &mut Corners,
    dst: &mut Option<(&mut [f64], (usize, usize))>,
    stiffest: &mut V,
    meas: &mut Option<(&mut CellAcc, &mut StepStats)>,
) {
    let ncell = cols.ny - 1;
    let expand =
        M::EXPANDED && !P1 && cols.k.p.quadrature == Quadrature::Expanded && !cols.k.p.freeze_phi;
    let mut r = 0;
    while r + LANES <= ncell {
        if expand
            && cols.quiet.cell(cols.c, r / LANES)
            && !wants_d(dst, r)
            && quiet_expanded::<M, MEASURE>(cols, r, out, stiffest, meas)
        {
            r += LANES;
            continue;
        }
        cell_block::<M, true, MEASURE, P1>(cols, r, out, dst, stiffest, meas);
        r += LANES;
    }
    if r < ncell {
        cell_block::<M, false, MEASURE, P1>(cols, r, out, dst, stiffest, meas);
    }
}

/// Whether the block of cell rows r..r+LANES stores its D_q (it overlaps `dst`'s band).
#[inline(always)]
fn wants_d(dst: &Option<(&mut [f64], (usize, usize))>, r: usize) -> bool {
    dst.as_ref()
        .is_some_and(|(_, (lo, hi))| r < *hi && r + LANES > *lo)
}

/// What a block gives its corners besides its forces and φ terms: its lumped mass and, with
/// mass scaling, the mass times its stiffening. `keep` zeroes the lanes that are not cells.
#[inline(always)]
fn put_mass(
    k: &Consts,
    out: &mut Corners,
    r: usize,
    mass: [V; 4],
    stiff: V,
    keep: impl Fn(V) -> V,
) {
    out.put4(MASS, r, mass.map(&keep));
    if k.p.mass_scaling {
        let [m0, m1, m2, m3] = mass;
        out.put4(
            MS,
            r,
            [m0 * stiff, m1 * stiff, m2 * stiff, m3 * stiff].map(&keep),
        );
    }
}

/// A cell's centre (F₀, its bilinear mode d̂ = (u₀ − u₁ − u₂ + u₃)/h², J over the cell) from
/// the corner displacements: what [`quiet_expanded`] expands about.
#[inline(always)]
fn centre_of(k: &Consts, ux: &[V; 4], uy: &[V; 4]) -> Centre {
    let hh = 0.5 * k.ih;
    let ih2 = k.ih * k.ih;
    let bx = ((ux[1] - ux[0]) + (ux[3] - ux[2])) * hh;
    let cx = ((ux[2] - ux[0]) + (ux[3] - ux[1])) * hh;
    let by = ((uy[1] - uy[0]) + (uy[3] - uy[2])) * hh;
    let cy = ((uy[2] - uy[0]) + (uy[3] - uy[1])) * hh;
    let dx = ((ux[0] - ux[1]) - (ux[2] - ux[3])) * ih2;
    let dy = ((uy[0] - uy[1]) - (uy[2] - uy[3])) * ih2;
    Centre::new(M2::new(bx + 1.0, cx, by, cy + 1.0), dx, dy)
}

/// The least J of a cell's four Gauss points (X, Y = ±a, a² = `a2`): J is affine over the cell,
/// so J₀ − a(|J_x| + |J_y|).
#[inline(always)]
fn least_j(c: &Centre, a2: f64) -> V {
    let (jx, jy) = (c.jx, c.jy);
    c.j0 - a2.sqrt() * (jx.max(-jx) + jy.max(-jy))
}

/// The corner forces (x, then y; corners 0–3) of [`quiet_expanded`] from P̂ and Q̂:
/// f_a = −h²(P̂ : ∂F₀/∂u_a + Q̂ ∂d̂/∂u_a), ∂F₀/∂u_a = (sx, sy)/2h, ∂d̂/∂u_a = γ_a/h², with
/// sx = (−, +, −, +), sy = (−, −, +, +), γ = (+, −, −, +).
#[inline(always)]
fn expanded_forces(k: &Consts, p: &M2, qx: V, qy: V) -> [[V; 4]; 2] {
    // h/2 = (h²/2)/h, from w = h²/4.
    let hw = (2.0 * k.w) * k.ih;
    let (ax, bx) = ((p.xx + p.xy) * hw, (p.xx - p.xy) * hw);
    let (ay, by) = ((p.yx + p.yy) * hw, (p.yx - p.yy) * hw);
    [
        [ax - qx, qx - bx, bx + qx, -ax - qx],
        [ay - qy, qy - by, by + qy, -ay - qy],
    ]
}

/// Cell rows r..r+LANES of cell column c, a quiet full block, by the expanded quadrature: the
/// 2×2 Gauss sum of the cell's energy written about its centre (exact for the quadratic part,
/// to O(a⁴) for the rest: [`Material::expanded_lanes`]), so one evaluation of the law per cell
/// instead of four. Stores what [`cell_block`] stores for a quiet block and, on measuring steps,
/// measures what [`measure_block`] does for an intact one: the expanded energy, and the least J
/// of the Gauss points, J₀ − a(|J_x| + |J_y|) (J is affine over the cell). A block the expansion
/// holds in cannot fail [`measure_block`]'s checks (every J_q ≥ `J_EXT` and finite), so none
/// are made. False (nothing stored or measured) where a lane leaves the expansion's range, for
/// [`cell_block`] to do.
#[inline(always)]
fn quiet_expanded<M: Material, const MEASURE: bool>(
    cols: &CellCol<'_, M>,
    r: usize,
    out: &mut Corners,
    stiffest: &mut V,
    meas: &mut Option<(&mut CellAcc, &mut StepStats)>,
) -> bool {
    let CellCol {
        mat, k, f, ny, c, ..
    } = *cols;
    let ux = corner_loads(&f.ux, ny, c, r, LANES, 0.0);
    let uy = corner_loads(&f.uy, ny, c, r, LANES, 0.0);
    let centre = centre_of(k, &ux, &uy);
    let a2 = k.w / 3.0;
    let x = mat.expanded_lanes(&centre, a2, EXPANSION_TAU);
    if !x.ok.all() {
        return false;
    }
    let [fx, fy] = expanded_forces(k, &x.p, x.qx, x.qy);
    out.put4(FX, r, fx);
    out.put4(FY, r, fy);
    put_mass(k, out, r, k.m_intact[0], x.stiff, |v| v);
    // cell_block's rule for Σ_q g = 4 in every lane, as a branch: its mask and select per block
    // made the expanded step 0.94–1.00× (six paired runs).
    if 4.0 >= 4.0 * k.p.drag_g_thr {
        *stiffest = x.stiff.max(*stiffest);
    }
    if let (true, Some((ca, _))) = (MEASURE, meas.as_mut()) {
        // h² = 4w.
        ca.elastic = ca.elastic + (4.0 * k.w) * x.energy;
        let cellmin = least_j(&centre, a2);
        ca.min_j_intact = cellmin.min(ca.min_j_intact);
        ca.note_min_j(r, cellmin);
    }
    true
}

/// [`cell_column`] compiled for one instruction set and kept out of line: the main pass calls it
/// once per column of ny − 1 cells instead of carrying its own copies of the kernel (with them
/// inlined, LLVM's time on the crate grew faster than the code). Each ISA's module implements
/// it under its `target_feature` list ([`isa_module`]); [`Plain`] is the baseline's.
trait Columns {
    /// # Safety
    /// The CPU has the implementation's instruction set.
    unsafe fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>);
}

/// The baseline's [`Columns`] where there are no ISA modules (not x86_64).
#[cfg(not(target_arch = "x86_64"))]
struct Plain;

#[cfg(not(target_arch = "x86_64"))]
impl Columns for Plain {
    #[inline(never)]
    unsafe fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>) {
        cell_column::<M, MEASURE>(job)
    }
}

/// One call of [`cell_column`]: what it reads, and where its corners, D_q, stiffening and
/// measurements go.
struct ColumnJob<'a, M> {
    cols: CellCol<'a, M>,
    out: &'a mut Corners,
    dst: Option<(&'a mut [f64], (usize, usize))>,
    stiffest: &'a mut V,
    meas: Option<(&'a mut CellAcc, &'a mut StepStats)>,
}

/// What [`cell_block`] reads for one cell column.
struct CellCol<'a, M> {
    mat: &'a M,
    k: &'a Consts,
    f: &'a Fields,
    ny: usize,
    c: usize,
    v2l: &'a [f64],
    v2r: &'a [f64],
    quiet: &'a Quiet,
}

/// Cell rows r..r+LANES of a cell column; `FULL`: all LANES cells exist; `MEASURE` and `meas` as
/// in [`cell_column`].
#[inline(always)]
fn cell_block<M: Material, const FULL: bool, const MEASURE: bool, const P1: bool>(
    cols: &CellCol<'_, M>,
    r: usize,
    out: &mut Corners,
    dst: &mut Option<(&mut [f64], (usize, usize))>,
    stiffest: &mut V,
    meas: &mut Option<(&mut CellAcc, &mut StepStats)>,
) {
    let CellCol {
        mat,
        k,
        f,
        ny,
        c,
        v2l,
        v2r,
        quiet,
    } = *cols;
    let p = &k.p;
    let ncell = ny - 1;
    let phi_on = !p.freeze_phi;
    let w = k.w;
    let wq = &if P1 { k.wq[r & 1] } else { [V::splat(w); 4] };
    let dstride = ny + PAD;
    let n = if FULL { LANES } else { ncell - r };
    let valid = Mask::first(n);
    // A quiet block is intact and nobody reads its φ residual: D_q only if stored.
    let calm = phi_on && quiet.cell(c, r / LANES);
    let want_d = wants_d(dst, r);
    let pts = points(mat, k, f, ny, c, r, n, calm);
    let Points {
        hq,
        e,
        pk,
        ph,
        intact,
    } = pts;
    let d = if phi_on && (!calm || want_d) {
        let v2 = if p.kinetic_term {
            corner_cols(v2l, v2r, r)
        } else {
            [V::ZERO; 4]
        };
        drive::<P1>(k, &e, &v2)
    } else {
        [V::ZERO; 4]
    };
    let (wg, gsum);
    let mut res = [V::ZERO; 4];
    let mut pos = [V::ZERO; 4];
    let mass;
    if intact {
        wg = *wq;
        gsum = V::splat(4.0);
        mass = k.m_intact[if P1 { r & 1 } else { 0 }];
        if let (true, Some((ca, st))) = (MEASURE, meas.as_mut()) {
            measure_block::<P1>(k, c, r, n, &pts, &wg, None, ca, st);
        }
        if phi_on && !calm {
            let gd = [
                wq[0] * (-12.0 * d[0]).pos_part(),
                wq[1] * (-12.0 * d[1]).pos_part(),
                wq[2] * (-12.0 * d[2]).pos_part(),
                wq[3] * (-12.0 * d[3]).pos_part(),
            ];
            pos = scatter::<P1>(k, &gd);
        }
    } else {
        let phase = phase_points::<P1>(k, &ph);
        let (pc, gq, dx, dy) = phase;
        wg = [wq[0] * gq[0], wq[1] * gq[1], wq[2] * gq[2], wq[3] * gq[3]];
        gsum = gq[0] + gq[1] + gq[2] + gq[3];
        mass = scatter::<P1>(k, &wg);
        if let (true, Some((ca, st))) = (MEASURE, meas.as_mut()) {
            measure_block::<P1>(k, c, r, n, &pts, &wg, Some(&phase), ca, st);
        }
        let kap = p.kappa;
        if phi_on {
            let g1 = [dg_l(pc[0]), dg_l(pc[1]), dg_l(pc[2]), dg_l(pc[3])];
            let g2 = [d2g_l(pc[0]), d2g_l(pc[1]), d2g_l(pc[2]), d2g_l(pc[3])];
            let react = scatter::<P1>(
                k,
                &[
                    wq[0] * (g1[0] * d[0]),
                    wq[1] * (g1[1] * d[1]),
                    wq[2] * (g1[2] * d[2]),
                    wq[3] * (g1[3] * d[3]),
                ],
            );
            // κ w Σ_q ∇φ_q·∇N_a: ∂ₓφ is the same at both points of a Gauss row (P1: the row's
            // weights sum to 2w too, as do a column's).
            let kw2 = 2.0 * kap * w;
            let diff = scatter_grad(k, [kw2 * dx[0], kw2 * dx[1]], [kw2 * dy[0], kw2 * dy[1]]);
            res = [
                diff[0] + react[0],
                diff[1] + react[1],
                diff[2] + react[2],
                diff[3] + react[3],
            ];
            let gd = [
                wq[0] * (g2[0] * d[0]).pos_part(),
                wq[1] * (g2[1] * d[1]).pos_part(),
                wq[2] * (g2[2] * d[2]).pos_part(),
                wq[3] * (g2[3] * d[3]).pos_part(),
            ];
            pos = scatter::<P1>(k, &gd);
        }
    }
    // Forces −Σ_q w g P_q ∇N_a: P_x· pairs with ∂ₓN (sums over a), P_·y with ∂ᵧN (over b).
    let (s0, s1, s2, s3) = (
        pk[0].scale(wg[0]),
        pk[1].scale(wg[1]),
        pk[2].scale(wg[2]),
        pk[3].scale(wg[3]),
    );
    let fx = scatter_grad(
        k,
        [s0.xx + s1.xx, s2.xx + s3.xx],
        [s0.xy + s2.xy, s1.xy + s3.xy],
    );
    let fy = scatter_grad(
        k,
        [s0.yx + s1.yx, s2.yx + s3.yx],
        [s0.yy + s2.yy, s1.yy + s3.yy],
    );
    let hmean = M2::new(
        0.5 * (hq[0].xx + hq[2].xx),
        0.5 * (hq[0].xy + hq[1].xy),
        0.5 * (hq[0].yx + hq[2].yx),
        0.5 * (hq[0].yy + hq[1].yy),
    );
    let stiff = mat.stiffening_lanes(hmean);
    // Spelled out over the corners (as a loop, LLVM kept an indexed stack array).
    let keep = |v: V| if FULL { v } else { valid.select(v, V::ZERO) };
    // Forces are −∂U/∂u: scatter_grad gave +Σ S·∇N.
    out.put4(FX, r, [-fx[0], -fx[1], -fx[2], -fx[3]].map(keep));
    out.put4(FY, r, [-fy[0], -fy[1], -fy[2], -fy[3]].map(keep));
    put_mass(k, out, r, mass, stiff, keep);
    if phi_on && !calm {
        out.put4(RES, r, res.map(keep));
        out.put4(POS, r, pos.map(keep));
    }
    let loaded = gsum.ge(V::splat(4.0 * p.drag_g_thr)).and(valid);
    *stiffest = loaded.select(stiff, V::ZERO).max(*stiffest);
    if let Some((ds, _)) = dst.as_mut() {
        if want_d {
            for q in 0..4 {
                d[q].store(ds, q * dstride + r);
            }
        }
    }
}

/// The measurements of one block of cells (elastic and surface energy, min J, the blow-up
/// checks) into `ca` and `st`, from the values [`cell_block`] has already computed there: `phase`
/// is (φ, g, ∂ₓφ, ∂ᵧφ) at the Gauss points, `None` for an intact block (φ = g = 1, ∇φ = 0).
/// [`cell_block`] calls it on the measuring steps only.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn measure_block<const P1: bool>(
    k: &Consts,
    c: usize,
    r: usize,
    n: usize,
    pts: &Points,
    wg: &[V; 4],
    phase: Option<&PhasePoints>,
    ca: &mut CellAcc,
    st: &mut StepStats,
) {
    let p = &k.p;
    let (wq, on) = if P1 {
        (k.wq[r & 1], k.on[r & 1])
    } else {
        ([V::splat(k.w); 4], [Mask::splat(true); 4])
    };
    let valid = Mask::first(n);
    let Points { hq, e, pk, .. } = pts;
    let phq = match phase {
        None => [V::splat(1.0); 4],
        Some((pc, gq, dx, dy)) => {
            // ½κ|∇φ|² + e_c(1 − g) at each point.
            let kap = p.kappa;
            let mut surf = V::ZERO;
            for a in 0..2 {
                for b in 0..2 {
                    let q = a + 2 * b;
                    surf = surf
                        + wq[q]
                            * (0.5 * kap * (dx[b] * dx[b] + dy[a] * dy[a]) + p.e_c * (1.0 - gq[q]));
                }
            }
            ca.surface = ca.surface + valid.select(surf, V::ZERO);
            *pc
        }
    };
    let mut el = V::ZERO;
    let mut cellmin = V::splat(f64::INFINITY);
    let mut bad = Mask::splat(false);
    let mut jq = [V::ZERO; 4];
    let mut nf = [Mask::splat(false); 4];
    for q in 0..4 {
        el = el + wg[q] * e[q];
        let h = hq[q];
        let j = 1.0 + h.xx + h.yy + h.det();
        jq[q] = j;
        // P1: the two points that are not triangles of this cell are left out.
        cellmin = on[q].select(j, V::splat(f64::INFINITY)).min(cellmin);
        let intact_q = phq[q].ge(V::splat(0.5)).and(valid).and(on[q]);
        ca.min_j_intact = intact_q
            .select(j, V::splat(f64::INFINITY))
            .min(ca.min_j_intact);
        let finite = e[q]
            .is_finite()
            .and(pk[q].xx.is_finite())
            .and(pk[q].yy.is_finite());
        nf[q] = (!finite).and(on[q]);
        bad = bad.or(nf[q].or(intact_q.and(j.le(V::ZERO))));
    }
    ca.elastic = ca.elastic + valid.select(el, V::ZERO);
    ca.note_min_j(r, valid.select(cellmin, V::splat(f64::INFINITY)));
    if bad.and(valid).any() && st.failure.is_none() {
        'lanes: for l in 0..n {
            for q in 0..4 {
                if nf[q].lane(l) {
                    st.failure = Some(Failure::NonFinite { cell: (c, r + l) });
                    break 'lanes;
                }
                if on[q].lane(l) && phq[q].lane(l) >= 0.5 && jq[q].lane(l) <= 0.0 {
                    st.failure = Some(Failure::NonPositiveJacobian {
                        cell: (c, r + l),
                        j: jq[q].lane(l),
                    });
                    break 'lanes;
                }
            }
        }
    }
}

/// g(φ) = φ³(4 − 3φ), g′ = 12φ²(1 − φ), g″ = φ(24 − 36φ) on lanes (as in [`crate::phasefield`]).
#[inline(always)]
fn g_l(x: V) -> V {
    x * x * x * (4.0 - 3.0 * x)
}
#[inline(always)]
fn dg_l(x: V) -> V {
    12.0 * x * x * (1.0 - x)
}
#[inline(always)]
fn d2g_l(x: V) -> V {
    x * (24.0 - 36.0 * x)
}

/// D_q of cell rows `rows` of cell column c, from the fields the step started from: the same
/// expressions as [`cell_column`], for cells the stored band missed.
#[inline(always)]
fn drive_rows<M: Material>(
    mat: &M,
    k: &Consts,
    f: &Fields,
    ny: usize,
    c: usize,
    rows: (usize, usize),
    ds: &mut [f64],
) {
    let ncell = ny - 1;
    let dstride = ny + PAD;
    let mut v2 = [[0.0; LANES + 1]; 2];
    let mut r = rows.0;
    while r < rows.1 {
        let n = (ncell - r).min(LANES);
        let ux = corner_loads(&f.ux, ny, c, r, n, 0.0);
        let uy = corner_loads(&f.uy, ny, c, r, n, 0.0);
        let hq = gradients(k, &ux, &uy);
        let mut e = [V::ZERO; 4];
        for q in 0..4 {
            e[q] = mat.energy_stress_lanes(hq[q]).0;
        }
        let v = if k.p.kinetic_term {
            for (side, col) in [c, c + 1].into_iter().enumerate() {
                for (l, x) in v2[side].iter_mut().enumerate() {
                    let j = r + l;
                    *x = if j < ny {
                        let a = col * ny + j;
                        let m = f.mass[a];
                        (f.px[a] * f.px[a] + f.py[a] * f.py[a]) / (m * m)
                    } else {
                        0.0
                    };
                }
            }
            corner_cols(&v2[0], &v2[1], 0)
        } else {
            [V::ZERO; 4]
        };
        let d = if k.p1 {
            drive::<true>(k, &e, &v)
        } else {
            drive::<false>(k, &e, &v)
        };
        for q in 0..4 {
            d[q].store(ds, q * dstride + r);
        }
        r += LANES;
    }
}

/// The node updates of node column i: momentum with the implicit drag, u, the mass, and the first
/// φ sub-step; its measurements into `st`. Returns the column's kinetic energy, the rows where
/// the new φ < [`PHI_ACTIVE`] and its largest |v|² (the caller finds that node: [`fastest_node`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn node_column(
    k: &Consts,
    cur: &Fields,
    grid: Grid,
    i: usize,
    left: &Corners,
    right: &Corners,
    area: &[f64],
    edge_y: &[f64],
    out: [&mut [f64]; 6],
    l0: usize,
    sponge: f64,
    quiet: &Quiet,
    st: &mut StepStats,
) -> (f64, (usize, usize), f64) {
    let ny = grid.ny;
    let [oux, ouy, opx, opy, ophi, omass] = out;
    let mut acc = NodeAcc {
        ke: V::ZERO,
        drag: V::ZERO,
        diss: V::ZERO,
        healed: V::ZERO,
        absorbed: V::ZERO,
        vmax2: V::ZERO,
        band: (usize::MAX, 0),
    };
    let col = i * ny..(i + 1) * ny;
    let col = NodeCol {
        k,
        cur: [
            &cur.ux[col.clone()],
            &cur.uy[col.clone()],
            &cur.px[col.clone()],
            &cur.py[col.clone()],
            &cur.phi[col],
        ],
        i,
        ny,
        right_edge: i + 1 == grid.nx,
        gather: Gather::new(left, right),
        area,
        edge_y,
        sponge,
        quiet,
    };
    // Sliced one by one, not by `map`: through `map` LLVM lost that every length is ny, and
    // kept a bounds check at each of a block's six stores.
    let col_out = l0..l0 + ny;
    let mut outs = [
        &mut oux[col_out.clone()],
        &mut ouy[col_out.clone()],
        &mut opx[col_out.clone()],
        &mut opy[col_out.clone()],
        &mut ophi[col_out.clone()],
        &mut omass[col_out],
    ];
    // Full blocks without masks; the last, partial one with them.
    let mut j = 0;
    while j + LANES <= ny {
        node_block::<true>(&col, j, &mut outs, &mut acc);
        j += LANES;
    }
    if j < ny {
        node_block::<false>(&col, j, &mut outs, &mut acc);
    }
    let ke_col = acc.ke.hsum();
    st.kinetic += ke_col;
    st.drag += acc.drag.hsum();
    st.absorbed += acc.absorbed.hsum();
    st.dissipated += acc.diss.hsum();
    st.healed += acc.healed.hsum() as u64;
    let band = if acc.band.0 < acc.band.1 {
        acc.band
    } else {
        (0, 0)
    };
    (ke_col, band, acc.vmax2.hmax())
}

/// The fastest node of a chunk: the lowest row of column i (the first column with the chunk's
/// largest |v|² `best`), found again from the stored momenta and masses with the same operations,
/// so the same bits.
#[allow(clippy::too_many_arguments)]
fn fastest_node(
    cur: &Fields,
    ny: usize,
    i: usize,
    l0: usize,
    out: &[&mut [f64]; 6],
    area: &[f64],
    best: f64,
    st: &mut StepStats,
) {
    let (opx, opy, omass) = (
        &out[2][l0..l0 + ny],
        &out[3][l0..l0 + ny],
        &out[5][l0..l0 + ny],
    );
    let jr = (0..ny)
        .find(|&j| {
            let im = 1.0 / omass[j];
            let (vx, vy) = (opx[j] * im, opy[j] * im);
            vx * vx + vy * vy == best
        })
        .expect("the largest |v|² is in its column");
    st.vmax = best.sqrt();
    st.vmax_mass = omass[jr] / area[jr];
    st.vmax_phi = cur.phi[i * ny + jr];
    st.vmax_node = (i, jr);
}

/// What [`node_block`] reads for one node column.
struct NodeCol<'a> {
    k: &'a Consts,
    /// Node column i of u_x, u_y, p_x, p_y and φ, each of length ny (the outputs are sliced to
    /// the column too, so a full block's bounds checks are the loop's own condition).
    cur: [&'a [f64]; 5],
    i: usize,
    ny: usize,
    right_edge: bool,
    gather: Gather<'a>,
    area: &'a [f64],
    edge_y: &'a [f64],
    sponge: f64,
    quiet: &'a Quiet,
}

/// The lane sums a node column collects, and its damaged rows.
struct NodeAcc {
    ke: V,
    drag: V,
    diss: V,
    healed: V,
    absorbed: V,
    vmax2: V,
    band: (usize, usize),
}

/// The node updates of rows j..j+LANES of a node column; `FULL`: all LANES rows exist.
#[inline(always)]
fn node_block<const FULL: bool>(
    c: &NodeCol<'_>,
    j: usize,
    out: &mut [&mut [f64]; 6],
    acc: &mut NodeAcc,
) {
    let (k, ny) = (c.k, c.ny);
    let p = &k.p;
    let dt_kick = 0.5 * (p.dt + p.dt_prev);
    let dtp = p.dt / p.n_sub as f64;
    let n = if FULL { LANES } else { ny - j };
    let valid = Mask::first(n);
    let keep = |v: V| if FULL { v } else { valid.select(v, V::ZERO) };
    let ld = |f: &[f64], pad: f64| {
        if FULL {
            V::load(f, j)
        } else {
            V::load_partial(f, j, n, pad)
        }
    };
    let [cux, cuy, cpx, cpy, cphi] = c.cur;
    let (ux, uy, px0, py0, phi) = (
        ld(cux, 0.0),
        ld(cuy, 0.0),
        ld(cpx, 0.0),
        ld(cpy, 0.0),
        ld(cphi, 1.0),
    );
    let g = &c.gather;
    let ar = V::load(c.area, j);
    let fx = g.sum(FX, j);
    let fy = g.sum(FY, j);
    let mut m = g.sum(MASS, j).max(p.g_floor * ar);
    if p.mass_scaling {
        // Light cells that stiffen (a wide-open broken band) are not in the adaptive Δt;
        // their nodes get the mass that keeps ω Δt stable.
        m = m.max(g.sum(MS, j) / p.s_allow);
    }
    let im = 1.0 / m;
    // Momentum with the implicit drag on nearly massless nodes (SPEC §9, item 3).
    let rd = if p.drag_gamma > 0.0 {
        let ratio = m / ar;
        let t = 1.0 - ratio / p.drag_g_thr;
        ratio.lt(V::splat(p.drag_g_thr)).select(t * t, V::ZERO)
    } else {
        V::ZERO
    };
    // Dirichlet components take no force: u_y on the top and bottom edges (and u_x there with
    // clamped grips), all of u on the right edge.
    let sx = if c.right_edge {
        V::ZERO
    } else if p.grips == Grips::Clamped {
        V::load(c.edge_y, j)
            .gt(V::ZERO)
            .select(V::ZERO, px0 + dt_kick * fx)
    } else {
        px0 + dt_kick * fx
    };
    let sy = if c.right_edge {
        V::ZERO
    } else {
        V::load(c.edge_y, j)
            .gt(V::ZERO)
            .select(V::ZERO, py0 + dt_kick * fy)
    };
    // Implicit damping by the drag, the scene's damping and the sponge; the sponge's share of
    // the energy taken leaves the box, the rest is booked with the drag.
    let sponge = c.sponge;
    let (npx, npy) = if p.drag_gamma > 0.0 || p.damping > 0.0 || sponge > 0.0 {
        let rate = p.drag_gamma * rd + p.damping;
        let damp = 1.0 / (1.0 + p.dt * (rate + sponge));
        let (npx, npy) = (sx * damp, sy * damp);
        let lost = 0.5 * ((sx * sx + sy * sy) - (npx * npx + npy * npy)).pos_part() * im;
        let dr = if sponge > 0.0 {
            let share = sponge / (rate + sponge);
            acc.absorbed = acc.absorbed + keep(lost * share);
            lost - lost * share
        } else {
            lost
        };
        acc.drag = acc.drag + keep(dr);
        (npx, npy)
    } else {
        (sx, sy)
    };
    let kn = 0.25 * (px0 * px0 + py0 * py0 + npx * npx + npy * npy) * im;
    acc.ke = acc.ke + keep(kn);
    let (vx, vy) = (npx * im, npy * im);
    let nux = ux + p.dt * vx;
    let nuy = uy + p.dt * vy;
    acc.vmax2 = keep(vx * vx + vy * vy).max(acc.vmax2);
    // φ: the first sub-step, with φⁿ and D at uⁿ.
    // A quiet block's residual is exactly zero: φ stays 1 with nothing dissipated.
    let still = p.freeze_phi || c.right_edge || c.quiet.node(c.i, j / LANES);
    let nphi = if still {
        phi
    } else {
        let (new, d, h) = phi_update_lanes(
            phi,
            g.sum(RES, j),
            g.sum(POS, j),
            ar,
            dtp,
            p.chi,
            p.irreversible_below,
        );
        acc.diss = acc.diss + keep(d);
        acc.healed = acc.healed + h.and(valid).select(V::splat(1.0), V::ZERO);
        new
    };
    if nphi.lt(V::splat(PHI_ACTIVE)).and(valid).any() {
        let np = nphi.to_array();
        for l in 0..n {
            if np[l] < PHI_ACTIVE {
                acc.band = (acc.band.0.min(j + l), acc.band.1.max(j + l + 1));
            }
        }
    }
    let [oux, ouy, opx, opy, ophi, omass] = out;
    for (f, v) in [
        (&mut **oux, nux),
        (&mut **ouy, nuy),
        (&mut **opx, npx),
        (&mut **opy, npy),
        (&mut **ophi, nphi),
        (&mut **omass, m),
    ] {
        if FULL {
            v.store(f, j);
        } else {
            v.store_partial(f, j, n);
        }
    }
}

/// A row range from lane minima and maxima (empty when nothing was found).
fn band_of(lo: f64, hi: f64) -> (usize, usize) {
    if lo < hi {
        (lo as usize, hi as usize)
    } else {
        (0, 0)
    }
}

/// [`phi_update`] on lanes: returns (φ, energy released, healed?).
#[inline(always)]
fn phi_update_lanes(
    phi: V,
    res: V,
    pos: V,
    area: V,
    dtp: f64,
    chi: f64,
    irreversible_below: f64,
) -> (V, V, Mask) {
    let inc = -dtp * chi * res / (area + dtp * chi * pos);
    let mut new = (phi + inc).clamp01();
    new = new.ge(V::splat(PHI_SNAP)).select(V::splat(1.0), new);
    let mut healed = Mask::splat(false);
    if irreversible_below > 0.0 {
        healed = phi.lt(V::splat(irreversible_below)).and(new.gt(phi));
        new = healed.select(phi, new);
    }
    (new, -res * (new - phi), healed)
}

/// The φ residual and implicit weight of cell rows `rows` of cell column c with the stored D_q.
#[inline(always)]
fn phi_cell_column(
    k: &Consts,
    phi: &[f64],
    ny: usize,
    c: usize,
    rows: (usize, usize),
    ds: &[f64],
    out: &mut Corners,
) {
    if k.p1 {
        phi_cell_column_on::<true>(k, phi, ny, c, rows, ds, out)
    } else {
        phi_cell_column_on::<false>(k, phi, ny, c, rows, ds, out)
    }
}

/// [`phi_cell_column`] on one element.
#[inline(always)]
fn phi_cell_column_on<const P1: bool>(
    k: &Consts,
    phi: &[f64],
    ny: usize,
    c: usize,
    rows: (usize, usize),
    ds: &[f64],
    out: &mut Corners,
) {
    let ncell = ny - 1;
    let dstride = ny + PAD;
    let kw2 = 2.0 * k.p.kappa * k.w;
    let mut r = rows.0;
    while r < rows.1 {
        let n = (ncell - r).min(LANES);
        let wq = &if P1 { k.wq[r & 1] } else { [V::splat(k.w); 4] };
        let ph = corner_loads(phi, ny, c, r, n, 1.0);
        let d = [
            V::load(ds, r),
            V::load(ds, dstride + r),
            V::load(ds, 2 * dstride + r),
            V::load(ds, 3 * dstride + r),
        ];
        let (pv, dx, dy) = interp::<P1>(k, &ph);
        let pc = [
            pv[0].clamp01(),
            pv[1].clamp01(),
            pv[2].clamp01(),
            pv[3].clamp01(),
        ];
        let g1 = [dg_l(pc[0]), dg_l(pc[1]), dg_l(pc[2]), dg_l(pc[3])];
        let g2 = [d2g_l(pc[0]), d2g_l(pc[1]), d2g_l(pc[2]), d2g_l(pc[3])];
        let react = scatter::<P1>(
            k,
            &[
                wq[0] * (g1[0] * d[0]),
                wq[1] * (g1[1] * d[1]),
                wq[2] * (g1[2] * d[2]),
                wq[3] * (g1[3] * d[3]),
            ],
        );
        let diff = scatter_grad(k, [kw2 * dx[0], kw2 * dx[1]], [kw2 * dy[0], kw2 * dy[1]]);
        let gd = [
            wq[0] * (g2[0] * d[0]).pos_part(),
            wq[1] * (g2[1] * d[1]).pos_part(),
            wq[2] * (g2[2] * d[2]).pos_part(),
            wq[3] * (g2[3] * d[3]).pos_part(),
        ];
        let pos = scatter::<P1>(k, &gd);
        let valid = Mask::first(n);
        for a in 0..4 {
            let res = diff[a] + react[a];
            let (res, pos) = if n == LANES {
                (res, pos[a])
            } else {
                (valid.select(res, V::ZERO), valid.select(pos[a], V::ZERO))
            };
            out.put(RES, a, r, res);
            out.put(POS, a, r, pos);
        }
        r += LANES;
    }
}

/// Which vector instructions the loop is compiled for (chosen once, at run time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Baseline,
}

impl Isa {
    /// The best the CPU has; `PFRAC_ISA=avx512|avx2|baseline` forces one (for benchmarks). On
    /// x86_64 the baseline is AVX (without AVX2 or FMA): the lanes are AVX registers, so a CPU
    /// without AVX (some Pentium, Celeron and Atom parts) is refused here, before any lane is used.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        assert!(
            is_x86_feature_detected!("avx"),
            "pfrac's stepping loop needs a CPU with AVX on x86_64"
        );
        let best = Isa::best();
        match std::env::var("PFRAC_ISA").as_deref() {
            Ok("baseline") => Isa::Baseline,
            Ok("avx2") if best != Isa::Baseline => Isa::Avx2,
            _ => best,
        }
    }
    fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }
}

/// Calls `$f::<M>($args)` compiled for the chosen instruction set. Results are the same bits
/// on every path: nothing is fused or reordered.
macro_rules! dispatch {
    ($isa:expr, $f:ident :: <$m:ty> ($($a:expr),* $(,)?)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            match $isa {
                Isa::Avx512 => unsafe { isa_avx512::$f::<$m>($($a),*) },
                Isa::Avx2 => unsafe { isa_avx2::$f::<$m>($($a),*) },
                Isa::Baseline => unsafe { isa_avx::$f::<$m>($($a),*) },
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $isa;
            $f::<$m>($($a),*)
        }
    }};
}

/// Everything a chunk of node columns writes in the main pass.
struct MainChunk<'a> {
    out: [&'a mut [f64]; 6],
    sc: &'a mut Scratch,
    dst: &'a mut [f64],
}

/// Per-chunk scratch, kept between steps.
struct Scratch {
    left: Corners,
    right: Corners,
    v2l: Vec<f64>,
    v2r: Vec<f64>,
    stats: StepStats,
    /// (elastic, surface, kinetic) of each node column of the chunk: the treadmill's bookkeeping.
    col_energy: Vec<[f64; 3]>,
    /// Rows of each node column where φ < [`PHI_ACTIVE`] after this chunk's last update.
    raw: Vec<(usize, usize)>,
    /// φ sub-steps: (dissipated, healed).
    sub: (f64, u64),
    /// The blocks whose φ work the main pass skips.
    quiet: Quiet,
}

/// The main pass over chunk k: cells, gathers, node updates.
#[inline(always)]
fn main_chunk_with<M: Material, C: Columns>(
    pass: &MainPass<'_, M>,
    kc: usize,
    ch: &mut MainChunk<'_>,
) {
    let MainPass {
        mat,
        k,
        cur,
        grid,
        dband,
        areas,
        sponge,
        measure,
        skip_quiet,
    } = *pass;
    let p = &k.p;
    let ny = grid.ny;
    let i0 = kc * CHUNK;
    let i1 = (i0 + CHUNK).min(grid.nx);
    let dstride = ny + PAD;
    let need_v2 = p.kinetic_term && !p.freeze_phi;
    let sc = &mut *ch.sc;
    sc.col_energy.fill([0.0; 3]);
    sc.raw.clear();
    sc.quiet
        .fill(&cur.phi, grid, i0, i1, !p.freeze_phi && skip_quiet);
    let mut st = StepStats::empty();
    let substeps = p.n_sub > 1 && !p.freeze_phi;
    let ncell = ny - 1;
    // The rows of |v|² that cell column c reads (the main pass's columns i0 − 1..i1 − 1).
    let rows = |c: usize| {
        if need_v2 && c + 1 < grid.nx && c + 1 >= i0 && c < i1 {
            let band = if substeps && c >= i0 {
                dband[c]
            } else {
                (0, 0)
            };
            v2_rows(&sc.quiet, c, ncell, band)
        } else {
            (0, 0)
        }
    };
    let rows_prev = if i0 > 0 { rows(i0 - 1) } else { (0, 0) };
    let mut rows_cur = rows(i0);
    if need_v2 {
        speed2_column(cur, ny, i0, &mut sc.v2r, union(rows_prev, rows_cur));
    }
    if i0 > 0 {
        if need_v2 {
            speed2_column(cur, ny, i0 - 1, &mut sc.v2l, rows_prev);
        }
        // The chunk to the left owns this column's measurements.
        let mut halo_stiffening = V::ZERO;
        let job = ColumnJob {
            cols: CellCol {
                mat,
                k,
                f: cur,
                ny,
                c: i0 - 1,
                v2l: &sc.v2l,
                v2r: &sc.v2r,
                quiet: &sc.quiet,
            },
            out: &mut sc.left,
            dst: None,
            stiffest: &mut halo_stiffening,
            meas: None,
        };
        // SAFETY: `C` is the instruction set this pass was dispatched for.
        unsafe { C::cell_column::<M, false>(job) };
    } else {
        sc.left.clear();
    }
    // The chunk's largest |v|² and the first column that has it.
    let mut fastest = (0.0, i0);
    for i in i0..i1 {
        if i + 1 < grid.nx {
            // v2r holds column i; make it v2l and compute column i + 1.
            std::mem::swap(&mut sc.v2l, &mut sc.v2r);
            let rows_next = rows(i + 1);
            if need_v2 {
                speed2_column(cur, ny, i + 1, &mut sc.v2r, union(rows_cur, rows_next));
            }
            rows_cur = rows_next;
            let d = if substeps {
                let o = (i - i0) * 4 * dstride;
                Some((&mut ch.dst[o..o + 4 * dstride], dband[i]))
            } else {
                None
            };
            let mut stiffest = V::ZERO;
            let mut acc = CellAcc::new();
            let job = ColumnJob {
                cols: CellCol {
                    mat,
                    k,
                    f: cur,
                    ny,
                    c: i,
                    v2l: &sc.v2l,
                    v2r: &sc.v2r,
                    quiet: &sc.quiet,
                },
                out: &mut sc.right,
                dst: d,
                stiffest: &mut stiffest,
                meas: measure.then_some((&mut acc, &mut st)),
            };
            // SAFETY: as for the halo column.
            unsafe {
                if measure {
                    C::cell_column::<M, true>(job)
                } else {
                    C::cell_column::<M, false>(job)
                }
            };
            if measure {
                let mut e = [0.0; 2];
                acc.finish(i, &mut st, &mut e);
                sc.col_energy[i - i0] = [e[0], e[1], 0.0];
            }
            st.stiffening = st.stiffening.max(stiffest.hmax());
        } else {
            sc.right.clear();
        }
        let area = if i == 0 || i + 1 == grid.nx {
            &areas.1
        } else {
            &areas.0
        };
        let [a, b, c, d, f, g] = &mut ch.out;
        let (ke_col, raw, vmax2) = node_column(
            k,
            cur,
            grid,
            i,
            &sc.left,
            &sc.right,
            area,
            &areas.2,
            [a, b, c, d, f, g],
            (i - i0) * ny,
            sponge.get(i).copied().unwrap_or(0.0),
            &sc.quiet,
            &mut st,
        );
        if vmax2 > fastest.0 {
            fastest = (vmax2, i);
        }
        sc.raw.push(raw);
        sc.col_energy[i - i0][2] = ke_col;
        std::mem::swap(&mut sc.left, &mut sc.right);
    }
    if fastest.0 > 0.0 {
        let (best, i) = fastest;
        let area = if i == 0 || i + 1 == grid.nx {
            &areas.1
        } else {
            &areas.0
        };
        fastest_node(cur, ny, i, (i - i0) * ny, &ch.out, area, best, &mut st);
    }
    sc.stats = st;
}

/// What every chunk of the main pass reads: the law, the constants, the fields the step starts
/// from, the stored-D_q band, the node areas, the sponge and the step's switches.
#[derive(Clone, Copy)]
struct MainPass<'a, M> {
    mat: &'a M,
    k: &'a Consts,
    cur: &'a Fields,
    grid: Grid,
    dband: &'a [(usize, usize)],
    areas: &'a (Vec<f64>, Vec<f64>, Vec<f64>),
    sponge: &'a [f64],
    measure: bool,
    skip_quiet: bool,
}

/// [`main_chunk_with`] on the baseline instruction set (not x86_64).
#[cfg(not(target_arch = "x86_64"))]
fn main_chunk<M: Material>(pass: &MainPass<'_, M>, kc: usize, ch: &mut MainChunk<'_>) {
    main_chunk_with::<M, Plain>(pass, kc, ch)
}

/// One φ sub-step over chunk kc: reads φ from `phi`, writes the active rows of `ophi` (the
/// chunk's columns of the other buffer).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
// Generic in the law only so that `dispatch!` calls it as it calls the others.
#[allow(clippy::extra_unused_type_parameters)]
fn sub_chunk<M: Material>(
    k: &Consts,
    grid: Grid,
    kc: usize,
    phi: &[f64],
    ophi: &mut [f64],
    sc: &mut Scratch,
    dstore: &[f64],
    active: &[(usize, usize)],
    cell_rows: &[(usize, usize)],
    areas: &(Vec<f64>, Vec<f64>, Vec<f64>),
) {
    let p = &k.p;
    let ny = grid.ny;
    let i0 = kc * CHUNK;
    let i1 = (i0 + CHUNK).min(grid.nx);
    let cs = 4 * (ny + PAD);
    let dtp = p.dt / p.n_sub as f64;
    let (mut diss, mut healed) = (V::ZERO, V::ZERO);
    sc.raw.clear();
    if i0 > 0 {
        let c = i0 - 1;
        phi_cell_column(
            k,
            phi,
            ny,
            c,
            cell_rows[c],
            &dstore[c * cs..(c + 1) * cs],
            &mut sc.left,
        );
    } else {
        sc.left.clear();
    }
    for i in i0..i1 {
        if i + 1 < grid.nx {
            phi_cell_column(
                k,
                phi,
                ny,
                i,
                cell_rows[i],
                &dstore[i * cs..(i + 1) * cs],
                &mut sc.right,
            );
        }
        let (lo, hi) = active[i];
        let (mut blo, mut bhi) = (V::splat(f64::INFINITY), V::splat(f64::NEG_INFINITY));
        if i + 1 < grid.nx && lo < hi {
            let area = if i == 0 { &areas.1 } else { &areas.0 };
            let g = Gather::new(&sc.left, &sc.right);
            let mut j = lo;
            while j < hi {
                let n = (hi - j).min(LANES);
                let valid = Mask::first(n);
                let a = i * ny + j;
                let ph = if a + LANES <= phi.len() {
                    V::load(phi, a)
                } else {
                    V::load_partial(phi, a, n, 1.0)
                };
                let (new, d, h) = phi_update_lanes(
                    ph,
                    g.sum(RES, j),
                    g.sum(POS, j),
                    V::load(area, j),
                    dtp,
                    p.chi,
                    p.irreversible_below,
                );
                diss = diss + valid.select(d, V::ZERO);
                healed = healed + h.and(valid).select(V::splat(1.0), V::ZERO);
                let dmg = new.lt(V::splat(PHI_ACTIVE)).and(valid);
                let rowv = V::splat(j as f64) + V::iota();
                blo = dmg.select(rowv, V::splat(f64::INFINITY)).min(blo);
                bhi = dmg.select(rowv + 1.0, V::splat(f64::NEG_INFINITY)).max(bhi);
                new.store_partial(ophi, (i - i0) * ny + j, n);
                j += LANES;
            }
        }
        sc.raw.push(band_of(blo.hmin(), bhi.hmax()));
        std::mem::swap(&mut sc.left, &mut sc.right);
    }
    sc.sub = (diss.hsum(), healed.hsum() as u64);
}

/// D_q for the cells of chunk kc that the sub-steps need and the main pass did not store.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fill_chunk<M: Material>(
    mat: &M,
    k: &Consts,
    old: &Fields,
    grid: Grid,
    kc: usize,
    dst: &mut [f64],
    dband: &[(usize, usize)],
    cell_rows: &[(usize, usize)],
) {
    let ny = grid.ny;
    let i0 = kc * CHUNK;
    let i1 = (i0 + CHUNK).min(grid.nx - 1);
    let cs = 4 * (ny + PAD);
    for c in i0..i1 {
        let (nlo, nhi) = cell_rows[c];
        if nlo >= nhi {
            continue;
        }
        let (dlo, dhi) = dband[c];
        let ds = &mut dst[(c - i0) * cs..(c - i0 + 1) * cs];
        if dlo >= dhi {
            drive_rows(mat, k, old, ny, c, (nlo, nhi), ds);
            continue;
        }
        if nlo < dlo {
            drive_rows(mat, k, old, ny, c, (nlo, nhi.min(dlo)), ds);
        }
        if nhi > dhi {
            drive_rows(mat, k, old, ny, c, (nlo.max(dhi), nhi), ds);
        }
    }
}

/// The same three entry points, and the [`Columns`] they call, compiled for one instruction set:
/// `$features` is the `target_feature` list, so each ISA gets its own machine code of the one
/// generic body.
macro_rules! isa_module {
    ($name:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        mod $name {
            use super::*;
            #[target_feature(enable = $features)]
            pub unsafe fn main_chunk<M: Material>(
                pass: &MainPass<'_, M>,
                kc: usize,
                ch: &mut MainChunk<'_>,
            ) {
                super::main_chunk_with::<M, Cols>(pass, kc, ch)
            }
            /// This instruction set's [`Columns`].
            pub struct Cols;
            impl Columns for Cols {
                #[target_feature(enable = $features)]
                #[inline(never)]
                unsafe fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>) {
                    super::cell_column::<M, MEASURE>(job)
                }
            }
            #[target_feature(enable = $features)]
            #[allow(clippy::too_many_arguments)]
            pub unsafe fn sub_chunk<M: Material>(
                k: &Consts,
                grid: Grid,
                kc: usize,
                phi: &[f64],
                ophi: &mut [f64],
                sc: &mut Scratch,
                dstore: &[f64],
                active: &[(usize, usize)],
                cell_rows: &[(usize, usize)],
                areas: &(Vec<f64>, Vec<f64>, Vec<f64>),
            ) {
                super::sub_chunk::<M>(k, grid, kc, phi, ophi, sc, dstore, active, cell_rows, areas)
            }
            #[target_feature(enable = $features)]
            #[allow(clippy::too_many_arguments)]
            pub unsafe fn fill_chunk<M: Material>(
                mat: &M,
                k: &Consts,
                old: &Fields,
                grid: Grid,
                kc: usize,
                dst: &mut [f64],
                dband: &[(usize, usize)],
                cell_rows: &[(usize, usize)],
            ) {
                super::fill_chunk::<M>(mat, k, old, grid, kc, dst, dband, cell_rows)
            }
        }
    };
}

isa_module!(isa_avx512, "avx512f,avx512dq,avx512vl,avx2,fma");
isa_module!(isa_avx2, "avx2,fma");
// The x86_64 baseline: the lanes are AVX registers ([`crate::lanes`]), so it needs AVX.
isa_module!(isa_avx, "avx");

/// The stepper: the double buffer, the stored D_q for sub-steps, and the scratch.
pub struct Stepper<M: Material> {
    pub mat: M,
    pub p: StepParams,
    grid: Grid,
    isa: Isa,
    next: Fields,
    /// D_q per cell column: 4 arrays of ny + PAD (one per Gauss point), for the φ sub-steps.
    /// Only the band around damaged material is written.
    dstore: Vec<f64>,
    /// Per node column, the rows [lo, hi) the φ sub-steps update.
    active: Vec<(usize, usize)>,
    /// Per node column, rows with φ < [`PHI_ACTIVE`] at the end of the last step, and the
    /// (step, shift) of the state they describe.
    raw: Vec<(usize, usize)>,
    raw_key: Option<(u64, u64)>,
    scratch: Vec<Scratch>,
    /// Lumped areas of an interior and an edge node column, and 1 on the top and bottom rows.
    areas: (Vec<f64>, Vec<f64>, Vec<f64>),
    /// Damping rate of each node column's absorbing layer (empty: no sponge).
    pub sponge: Vec<f64>,
    /// Whether the next step takes the cell measurements (elastic and surface energy, min J,
    /// the non-finite and inverted-cell checks); without them those [`StepStats`] fields stay
    /// empty. The stiffening, kinetic energy, dissipation and drag are always measured.
    pub measure: bool,
    /// Whether the main pass skips the φ work of quiet blocks ([`Quiet`]); the results are the
    /// same bits either way (a test holds it), so this exists for that test and for profiling.
    pub skip_quiet: bool,
}

impl<M: Material> Stepper<M> {
    pub fn new(mat: M, p: StepParams, grid: Grid) -> Self {
        let nchunks = grid.nx.div_ceil(CHUNK);
        let ny = grid.ny;
        let scratch = (0..nchunks)
            .map(|_| Scratch {
                left: Corners::new(ny),
                right: Corners::new(ny),
                v2l: vec![0.0; ny + PAD],
                v2r: vec![0.0; ny + PAD],
                stats: StepStats::empty(),
                col_energy: vec![[0.0; 3]; CHUNK],
                raw: Vec::with_capacity(CHUNK),
                sub: (0.0, 0),
                quiet: Quiet::new(),
            })
            .collect();
        let col = |i: usize| {
            let mut v: Vec<f64> = (0..ny).map(|j| grid.area(i, j)).collect();
            v.resize(ny + PAD, 1.0);
            v
        };
        let mut edge_y = vec![0.0; ny + PAD];
        edge_y[0] = 1.0;
        edge_y[ny - 1] = 1.0;
        Stepper {
            mat,
            p,
            grid,
            isa: Isa::detect(),
            areas: (col(1), col(0), edge_y),
            next: Fields::zeros(grid.nodes()),
            // Zeroed pages that no band ever touches are never faulted in.
            dstore: vec![0.0; nchunks * CHUNK * 4 * (ny + PAD)],
            active: vec![(0, 0); grid.nx],
            raw: Vec::new(),
            raw_key: None,
            scratch,
            sponge: Vec::new(),
            measure: true,
            skip_quiet: true,
        }
    }

    /// The instruction set the loop runs with.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// (quiet, all) node blocks of the last main pass, over the columns each chunk owns.
    pub fn quiet_blocks(&self) -> (usize, usize) {
        let nb = self.grid.ny.div_ceil(LANES);
        let (mut quiet, mut all) = (0, 0);
        for (kc, sc) in self.scratch.iter().enumerate() {
            let q = &sc.quiet;
            let i0 = kc * CHUNK;
            for i in i0..(i0 + CHUNK).min(self.grid.nx) {
                all += nb;
                if q.on {
                    quiet += (0..nb).filter(|&b| q.node(i, b)).count();
                }
            }
        }
        (quiet, all)
    }

    /// The energy the treadmill drops with the left column, from the last step: the elastic and
    /// surface energy of cell column 0, the kinetic energy of node column 0, and half of node
    /// column 1's (the half of its mass that sat in the dropped cells).
    pub fn left_column_energy(&self) -> f64 {
        let [e0, e1] = [self.scratch[0].col_energy[0], self.scratch[0].col_energy[1]];
        e0[0] + e0[1] + e0[2] + 0.5 * e1[2]
    }

    fn consts(&self) -> Consts {
        let p1 = self.p.element == Element::P1Alternating;
        let n0 = if p1 {
            0.0
        } else {
            0.5 * (1.0 - 1.0 / 3.0f64.sqrt())
        };
        let w = 0.25 * self.grid.h * self.grid.h;
        let mut k = Consts {
            n0,
            n1: 1.0 - n0,
            ih: 1.0 / self.grid.h,
            w,
            p: self.p,
            p1,
            wq: [[V::splat(w); 4]; 2],
            on: [[Mask::splat(true); 4]; 2],
            m_intact: [[V::ZERO; 4]; 2],
        };
        if p1 {
            // Cell row r + l of a block that starts at a row of parity `par`: / (triangles at
            // corners 1 and 2) when even, \ (0 and 3) when odd.
            for par in 0..2 {
                for q in 0..4 {
                    let mut on = [0u64; LANES];
                    let mut wl = [0.0; LANES];
                    for l in 0..LANES {
                        let slash = (par + l) % 2 == 0;
                        if slash == (q == 1 || q == 2) {
                            on[l] = u64::MAX;
                            wl[l] = 2.0 * w;
                        }
                    }
                    k.on[par][q] = Mask::from_bits(on);
                    k.wq[par][q] = V::from_array(wl);
                }
            }
        }
        // The general path's mass for g = 1, so the intact fast path gives the same bits.
        for par in 0..2 {
            let wg = k.wq[par].map(|x| x * 1.0);
            k.m_intact[par] = if p1 {
                scatter::<true>(&k, &wg)
            } else {
                scatter::<false>(&k, &wg)
            };
        }
        k
    }

    /// The band of cell rows per cell column whose D_q the main pass stores: around the damaged
    /// rows of the state the step starts from (as the last step left them), wide enough for the
    /// active set of this step; the rest is filled in afterwards if needed.
    fn drive_band(&mut self, s: &State) -> Vec<(usize, usize)> {
        let nx = self.grid.nx;
        let ncell = self.grid.ny - 1;
        let raw: Vec<(usize, usize)> = match self.raw_key {
            Some((step, shift)) if step == s.step && shift <= s.shift => {
                let k = (s.shift - shift) as usize;
                (0..nx)
                    .map(|i| self.raw.get(i + k).copied().unwrap_or((0, 0)))
                    .collect()
            }
            _ => vec![(0, 0); nx],
        };
        (0..nx)
            .map(|c| {
                let (mut lo, mut hi) = (usize::MAX, 0);
                for i in c.saturating_sub(2)..(c + 4).min(nx) {
                    let (l, h) = raw[i];
                    if l < h {
                        lo = lo.min(l);
                        hi = hi.max(h);
                    }
                }
                if lo < hi {
                    (lo.saturating_sub(4), (hi + 3).min(ncell))
                } else {
                    (0, 0)
                }
            })
            .collect()
    }

    /// Advances the state by one Δt. Returns the step's measurements; a failure is in
    /// `stats.failure` and leaves the state at the new (bad) values for diagnosis.
    pub fn step(&mut self, s: &mut State) -> StepStats {
        let grid = s.grid;
        assert_eq!(grid, self.grid, "the stepper was built for another grid");
        let ny = grid.ny;
        let cw = CHUNK * ny;
        let cs = 4 * (ny + PAD);
        let k = self.consts();
        let p = self.p;
        let mat = self.mat;
        let isa = self.isa;
        let substeps = p.n_sub > 1 && !p.freeze_phi;
        let dband = if substeps {
            self.drive_band(s)
        } else {
            Vec::new()
        };
        {
            let cur = &s.f;
            let nx = &mut self.next;
            let mut chunks: Vec<MainChunk<'_>> = nx
                .ux
                .chunks_mut(cw)
                .zip(nx.uy.chunks_mut(cw))
                .zip(nx.px.chunks_mut(cw))
                .zip(nx.py.chunks_mut(cw))
                .zip(nx.phi.chunks_mut(cw))
                .zip(nx.mass.chunks_mut(cw))
                .zip(self.scratch.iter_mut())
                .zip(self.dstore.chunks_mut(CHUNK * cs))
                .map(|(((((((a, b), c), d), e), f), sc), dst)| MainChunk {
                    out: [a, b, c, d, e, f],
                    sc,
                    dst,
                })
                .collect();
            let pass = MainPass {
                mat: &mat,
                k: &k,
                cur,
                grid,
                dband: &dband,
                areas: &self.areas,
                sponge: &self.sponge,
                measure: self.measure,
                skip_quiet: self.skip_quiet,
            };
            chunks
                .par_iter_mut()
                .enumerate()
                .for_each(|(kc, ch)| dispatch!(isa, main_chunk::<M>(&pass, kc, ch)));
        }
        std::mem::swap(&mut s.f, &mut self.next);
        if p.mass_mix > 0.0 {
            mix_towards_consistent_mass(grid, &mut s.f, p.mass_mix, p.dt, p.grips);
        }
        let mut stats = StepStats::empty();
        for sc in &self.scratch {
            stats.merge(&sc.stats);
        }
        // The elastic and surface sums come from the columns each chunk owns.
        stats.elastic = 0.0;
        stats.surface = 0.0;
        for sc in &self.scratch {
            for e in &sc.col_energy {
                stats.elastic += e[0];
                stats.surface += e[1];
            }
        }
        self.raw.clear();
        for sc in &self.scratch {
            self.raw.extend_from_slice(&sc.raw);
        }
        if substeps {
            self.find_active(grid);
            let cell_rows = self.cell_rows(grid);
            // D_q for active cells outside the stored band, from the old fields (now in `next`).
            {
                let old = &self.next;
                let (dband, cell_rows) = (&dband, &cell_rows);
                self.dstore
                    .par_chunks_mut(CHUNK * cs)
                    .enumerate()
                    .for_each(|(kc, dst)| {
                        dispatch!(
                            isa,
                            fill_chunk::<M>(&mat, &k, old, grid, kc, dst, dband, cell_rows)
                        )
                    });
            }
            sync_halo(grid, &cell_rows, &s.f.phi, &mut self.next.phi);
            for sub in 1..p.n_sub {
                let (src, dst) = if sub % 2 == 1 {
                    (&s.f.phi, &mut self.next.phi)
                } else {
                    (&self.next.phi, &mut s.f.phi)
                };
                let (dstore, active, cell_rows, areas) =
                    (&self.dstore, &self.active, &cell_rows, &self.areas);
                dst.par_chunks_mut(cw)
                    .zip(self.scratch.par_iter_mut())
                    .enumerate()
                    .for_each(|(kc, (ophi, sc))| {
                        dispatch!(
                            isa,
                            sub_chunk::<M>(
                                &k, grid, kc, src, ophi, sc, dstore, active, cell_rows, areas
                            )
                        )
                    });
                for sc in &self.scratch {
                    stats.dissipated += sc.sub.0;
                    stats.healed += sc.sub.1;
                }
            }
            self.raw.clear();
            for sc in &self.scratch {
                self.raw.extend_from_slice(&sc.raw);
            }
            if (p.n_sub - 1) % 2 == 1 {
                // The last sub-step wrote the other buffer: bring its active rows home.
                for (i, &(lo, hi)) in self.active.iter().enumerate() {
                    if lo < hi && i + 1 < grid.nx {
                        let r = i * ny + lo..i * ny + hi;
                        s.f.phi[r.clone()].copy_from_slice(&self.next.phi[r]);
                    }
                }
            }
        }
        s.t += p.dt;
        s.step += 1;
        self.raw_key = Some((s.step, s.shift));
        self.p.dt_prev = p.dt;
        stats
    }

    /// The rows of each node column where φ can change in a sub-step: nodes with φ < 1 − 10⁻⁹
    /// (found by the main pass), dilated by one column and two rows. Elsewhere φ = 1 to within
    /// 10⁻⁹ and g′(φ) ≈ 0, so φ stays put; the band grows by a column per step, faster than any
    /// tip moves (v Δt < h).
    fn find_active(&mut self, grid: Grid) {
        let ny = grid.ny;
        let raw = &self.raw;
        self.active.clear();
        for i in 0..grid.nx {
            let (mut lo, mut hi) = (ny, 0);
            for k in [i.wrapping_sub(1), i, i + 1] {
                if let Some(&(l, h)) = raw.get(k) {
                    if l < h {
                        lo = lo.min(l);
                        hi = hi.max(h);
                    }
                }
            }
            self.active.push(if lo < hi {
                (lo.saturating_sub(2), (hi + 2).min(ny))
            } else {
                (0, 0)
            });
        }
    }

    /// Cell rows of each cell column c that node columns c and c+1 need in a sub-step.
    fn cell_rows(&self, grid: Grid) -> Vec<(usize, usize)> {
        let active = &self.active;
        let ncell = grid.ny - 1;
        (0..grid.nx)
            .map(|c| {
                if c + 1 >= grid.nx {
                    return (0, 0);
                }
                let (a, b) = (active[c], active[c + 1]);
                let (mut lo, mut hi) = (usize::MAX, 0);
                for (l, h) in [a, b] {
                    if l < h {
                        lo = lo.min(l);
                        hi = hi.max(h);
                    }
                }
                if lo < hi {
                    (lo.saturating_sub(1), hi.min(ncell))
                } else {
                    (0, 0)
                }
            })
            .collect()
    }
}

/// The `mass_mix` experiment: corrects u ← u + Δt α (p/m − S(p)/S(m)) on free components, with S
/// the consistent Q1 mass stencil [1 4 1]⊗[1 4 1]/36 (so that the u update used
/// (1 + α)p/m − α S(p)/S(m)). Serial: an experiment, not tuned.
fn mix_towards_consistent_mass(grid: Grid, f: &mut Fields, alpha: f64, dt: f64, grips: Grips) {
    let (nx, ny) = (grid.nx, grid.ny);
    let w1 = [1.0, 4.0, 1.0];
    // The stencil reads p and m only, so u can take its correction in place.
    for i in 0..nx.saturating_sub(1) {
        for j in 0..ny {
            let (mut spx, mut spy, mut sm) = (0.0, 0.0, 0.0);
            for ii in i.saturating_sub(1)..=(i + 1).min(nx - 1) {
                for jj in j.saturating_sub(1)..=(j + 1).min(ny - 1) {
                    let b = grid.idx(ii, jj);
                    let w = w1[ii + 1 - i] * w1[jj + 1 - j];
                    spx += w * f.px[b];
                    spy += w * f.py[b];
                    sm += w * f.mass[b];
                }
            }
            let a = grid.idx(i, j);
            let m = f.mass[a];
            let interior = j > 0 && j + 1 < ny;
            if interior || grips == Grips::Sliding {
                f.ux[a] += dt * alpha * (f.px[a] / m - spx / sm);
            }
            if interior {
                f.uy[a] += dt * alpha * (f.py[a] / m - spy / sm);
            }
        }
    }
}

/// Copies into the spare φ buffer `dst` the rows the sub-steps read but do not write, so that the
/// two buffers agree there and the sub-steps can alternate between them.
fn sync_halo(grid: Grid, cell_rows: &[(usize, usize)], src: &[f64], dst: &mut [f64]) {
    let ny = grid.ny;
    dst.par_chunks_mut(ny).enumerate().for_each(|(i, col)| {
        let (mut lo, mut hi) = (usize::MAX, 0);
        for c in [i.wrapping_sub(1), i] {
            if let Some(&(l, h)) = cell_rows.get(c) {
                if l < h {
                    lo = lo.min(l);
                    hi = hi.max(h + 1);
                }
            }
        }
        if lo < hi {
            col[lo..hi].copy_from_slice(&src[i * ny + lo..i * ny + hi]);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The word-level [`v2_rows`] against a walk over the blocks with [`Quiet::cell`], on φ fields
    /// with scattered and banded damage, columns of every length modulo the lanes and the words.
    #[test]
    fn v2_rows_agrees_with_the_block_walk() {
        let walk = |q: &Quiet, c: usize, ncell: usize, band: (usize, usize)| {
            let (mut lo, mut hi) = (usize::MAX, 0);
            for r in (0..ncell).step_by(LANES) {
                if !q.cell(c, r / LANES) || (r < band.1 && r + LANES > band.0) {
                    lo = lo.min(r);
                    hi = r + LANES + 1;
                }
            }
            if lo < hi {
                (lo, hi)
            } else {
                (0, 0)
            }
        };
        let mut seed = 7u64;
        let mut rnd = move |n: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize % n
        };
        let mut checked = 0;
        for ny in [5, 9, 64, 254, 256, 257, 258, 259, 260, 512, 513, 1001] {
            let grid = Grid::new(12, ny, 0.25);
            for trial in 0..12 {
                let mut phi = vec![1.0; grid.nodes()];
                for _ in 0..trial * 3 {
                    phi[rnd(grid.nodes())] = 0.5;
                }
                if trial % 3 == 1 {
                    let (a, b) = (rnd(ny), rnd(ny));
                    for i in 0..grid.nx {
                        for j in a.min(b)..a.max(b) {
                            phi[i * ny + j] = 0.0;
                        }
                    }
                }
                for on in [true, false] {
                    let mut q = Quiet::new();
                    q.fill(&phi, grid, 4, 8, on);
                    let ncell = ny - 1;
                    for c in 3..8 {
                        for band in [
                            (0, 0),
                            (rnd(ny), ny),
                            (0, rnd(ny) + 1),
                            (rnd(ny), rnd(ny) + 2),
                        ] {
                            assert_eq!(
                                v2_rows(&q, c, ncell, band),
                                walk(&q, c, ncell, band),
                                "ny {ny}, trial {trial}, on {on}, c {c}, band {band:?}"
                            );
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(checked, 12 * 12 * 2 * 5 * 4);
    }

    /// The semi-implicit increment Δφ_a = −Δt_φ χ R_a / (A_a + Δt_φ χ Σ_q w_q max(0, g″D_q) N_a).
    fn phi_increment(res: f64, pos: f64, area: f64, dtp: f64, chi: f64) -> f64 {
        -dtp * chi * res / (area + dtp * chi * pos)
    }

    /// ∇N_a at (x, y) of the cell [0, h]²: N₀ = (1 − ξ)(1 − η), N₁ = ξ(1 − η), N₂ = (1 − ξ)η,
    /// N₃ = ξη; and H there from the corner displacements `u`.
    fn shape_grads(h: f64, x: f64, y: f64) -> [[f64; 2]; 4] {
        let (xi, eta) = (0.5 + x / h, 0.5 + y / h);
        [
            [-(1.0 - eta) / h, -(1.0 - xi) / h],
            [(1.0 - eta) / h, -xi / h],
            [-eta / h, (1.0 - xi) / h],
            [eta / h, xi / h],
        ]
    }

    fn h_at(u: &[[f64; 2]; 4], grad: &[[f64; 2]; 4]) -> crate::material::Mat2 {
        let d = |i: usize, j: usize| (0..4).map(|c| u[c][i] * grad[c][j]).sum::<f64>();
        crate::material::Mat2::new(d(0, 0), d(0, 1), d(1, 0), d(1, 1))
    }

    /// The 2×2 Gauss points of a cell of side h, about its centre.
    fn gauss_points(h: f64) -> [(f64, f64); 4] {
        let a = h / (2.0 * 3f64.sqrt());
        [(-a, -a), (a, -a), (-a, a), (a, a)]
    }

    /// J = det(I + H) at the Gauss points.
    fn gauss_j(u: &[[f64; 2]; 4], h: f64) -> [f64; 4] {
        gauss_points(h).map(|(x, y)| {
            let hq = h_at(u, &shape_grads(h, x, y));
            (1.0 + hq.xx) * (1.0 + hq.yy) - hq.xy * hq.yx
        })
    }

    /// The corner forces of one NH cell with corner displacements `u` (corners 0–3 as in
    /// [`corner_loads`]), from the four Gauss points with the scalar law (`expanded` false) or
    /// by [`Quadrature::Expanded`]'s kernel on lanes; and whether the expansion held. The
    /// expanded call also checks [`least_j`] against the points' J.
    fn cell_forces(u: [[f64; 2]; 4], expanded: bool) -> ([[f64; 2]; 4], bool) {
        use crate::material::NeoHookean;
        let h = 0.25;
        let st = Stepper::new(NeoHookean, params(0.01), Grid::new(9, 9, h));
        let k = st.consts();
        if expanded {
            let ux = u.map(|c| V::splat(c[0]));
            let uy = u.map(|c| V::splat(c[1]));
            let centre = centre_of(&k, &ux, &uy);
            let x = NeoHookean.expanded_lanes(&centre, k.w / 3.0, EXPANSION_TAU);
            // The least J of the points, as the measuring steps take it, against the points'.
            let jq = gauss_j(&u, h);
            let least = jq.iter().fold(f64::INFINITY, |m, &j| m.min(j));
            let lj = least_j(&centre, k.w / 3.0).lane(0);
            assert!(
                (lj - least).abs() < 1e-14,
                "least J {lj} against {least} ({jq:?})"
            );
            let [fx, fy] = expanded_forces(&k, &x.p, x.qx, x.qy);
            return (
                std::array::from_fn(|a| [fx[a].lane(0), fy[a].lane(0)]),
                x.ok.all(),
            );
        }
        let mut f = [[0.0; 2]; 4];
        for (x, y) in gauss_points(h) {
            let grad = shape_grads(h, x, y);
            let pk = NeoHookean.stress(h_at(&u, &grad));
            for (c, g) in grad.iter().enumerate() {
                f[c][0] -= 0.25 * h * h * (pk.xx * g[0] + pk.xy * g[1]);
                f[c][1] -= 0.25 * h * h * (pk.yx * g[0] + pk.yy * g[1]);
            }
        }
        (f, true)
    }

    /// [`Quadrature::Expanded`] against the Gauss points on single NH cells: equal to rounding
    /// under a uniform strain (the expansion's terms vanish), off by the dropped fourth-order
    /// energy terms otherwise, so the force error grows as the cube of the bilinear mode, and
    /// refused where J varies across the cell by more than √τ.
    #[test]
    fn expanded_quadrature_is_the_gauss_sum_to_fourth_order() {
        let h = 0.25;
        let corners = [(0.0, 0.0), (h, 0.0), (0.0, h), (h, h)];
        for (h0, mode) in [
            ([0.07, 0.16, 0.07, -0.26], [0.6, -0.8]),
            ([-0.11, 0.12, 0.07, 0.06], [-0.3, 0.9]),
            ([0.25, -0.05, 0.02, 0.18], [1.0, 0.2]),
        ] {
            let u = |hg: f64| -> [[f64; 2]; 4] {
                std::array::from_fn(|c| {
                    let (x, y) = (corners[c].0 - 0.5 * h, corners[c].1 - 0.5 * h);
                    let s = [1.0, -1.0, -1.0, 1.0][c] * hg * h;
                    [
                        h0[0] * x + h0[1] * y + s * mode[0],
                        h0[2] * x + h0[3] * y + s * mode[1],
                    ]
                })
            };
            let err = |hg: f64| {
                let ((g, _), (e, ok)) = (cell_forces(u(hg), false), cell_forces(u(hg), true));
                let scale = g.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                let d = (0..4)
                    .flat_map(|c| (0..2).map(move |i| (c, i)))
                    .fold(0.0f64, |m, (c, i)| m.max((g[c][i] - e[c][i]).abs()));
                (d / scale, ok)
            };
            let (e0, ok0) = err(0.0);
            assert!(ok0 && e0 < 1e-13, "uniform strain {h0:?}: {e0:e}");
            let (e1, ok1) = err(2e-4);
            let (e2, ok2) = err(4e-4);
            assert!(ok1 && ok2, "{h0:?}: the expansion holds at these modes");
            assert!(e2 < 1e-8, "{h0:?}: {e2:e}");
            let order = (e2 / e1).log2();
            assert!(
                (2.6..3.4).contains(&order),
                "{h0:?}: error ∝ mode^{order} ({e1:e}, {e2:e})"
            );
            let (_, ok_far) = err(0.05);
            assert!(
                !ok_far,
                "{h0:?}: a mode this strong is left to the Gauss points"
            );
        }
    }

    /// Two identical NH runs (W/Γ0 3, a 24 × `ly` ξ² box), to step side by side.
    fn two_nh_runs(
        ly: f64,
    ) -> (
        crate::simulation::Simulation<crate::material::NeoHookean>,
        crate::simulation::Simulation<crate::material::NeoHookean>,
    ) {
        use crate::material::NeoHookean;
        use crate::simulation::Simulation;
        use crate::{Scene, Setup};
        let sets = ["w_over_gamma0=3.0", "lx=24.0", "t_end=1000.0"]
            .map(String::from)
            .into_iter()
            .chain([format!("ly={ly}")])
            .collect::<Vec<_>>();
        let scene = Scene::from_toml_with_sets("", &sets).unwrap();
        let setup = Setup::new(&scene).unwrap();
        let sim = || Simulation::new(NeoHookean, scene.clone(), setup.clone(), Vec::new());
        (sim(), sim())
    }

    /// The stepper takes [`Quadrature::Expanded`] in the quiet blocks, and one step from the
    /// same state moves the momenta off the Gauss step's by no more than the dropped terms.
    #[test]
    fn expanded_quadrature_steps_the_quiet_blocks_as_the_gauss_points_do() {
        let (mut a, mut b) = two_nh_runs(40.0);
        while a.state.t < 10.0 {
            a.step();
            b.step();
        }
        b.stepper.p.quadrature = Quadrature::Expanded;
        a.step();
        b.step();
        let (q, n) = a.stepper.quiet_blocks();
        assert!(4 * q > n, "a good part is quiet: {q} of {n}");
        let big = a
            .state
            .f
            .px
            .iter()
            .chain(&a.state.f.py)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()))
        };
        let d = diff(&a.state.f.px, &b.state.f.px).max(diff(&a.state.f.py, &b.state.f.py));
        assert!(d > 0.0, "the expanded path was taken");
        assert!(d < 1e-7 * big, "{d:e} of {big:e}");
        assert_eq!(
            a.state.f.phi, b.state.f.phi,
            "φ is untouched: quiet cells give it nothing"
        );
        // The measuring steps measure the expanded cells' energy and least J as the Gauss
        // points do (the states themselves now differ by the step above).
        let n = a.tips.len();
        while a.tips.len() < n + 2 {
            a.step();
            b.step();
        }
        let (ta, tb) = (a.tips.last().unwrap(), b.tips.last().unwrap());
        // (Δt follows the stiffening, which the expansion takes at F₀ in its own rounding.)
        assert!((ta.t - tb.t).abs() < 1e-9 * ta.t, "{ta:?} {tb:?}");
        assert!(
            (ta.elastic - tb.elastic).abs() < 1e-9 * ta.elastic,
            "{ta:?} {tb:?}"
        );
        assert!((ta.min_j - tb.min_j).abs() < 1e-9, "{ta:?} {tb:?}");
        assert!(
            (ta.total - tb.total).abs() < 1e-9 * ta.total,
            "{ta:?} {tb:?}"
        );
    }

    /// The step parameters of the small unit-test patches, Δt = s.
    fn params(s: f64) -> StepParams {
        StepParams {
            e_c: 0.1,
            kappa: 0.2,
            chi: 1.0,
            dt: s,
            dt_prev: s,
            n_sub: 1,
            dt_phi_max: s,
            kinetic_term: true,
            irreversible_below: 0.0,
            freeze_phi: false,
            g_floor: 1e-4,
            drag_gamma: 20.0,
            drag_g_thr: 0.05,
            mass_scaling: true,
            s_allow: 1.0,
            eps0: 0.0,
            damping: 0.0,
            mass_mix: 0.0,
            element: Element::Q1,
            grips: Grips::Sliding,
            quadrature: Quadrature::Gauss,
        }
    }

    /// One unclamped φ sub-step at the centre node of a uniform patch with φ = φ0 and a wide-open D;
    /// `diag` replaces the row-sum weight by the diagonal Σ_q w g″D N_a² (4/9 of it here).
    fn centre_update(phi0: f64, d: f64, s: f64, diag: bool) -> f64 {
        let grid = Grid::new(9, 9, 0.25);
        let st = Stepper::new(Linear, params(s), grid);
        let k = st.consts();
        let ny = grid.ny;
        let phi = vec![phi0; grid.nodes()];
        let ds = vec![d; 4 * (ny + PAD)];
        let mut lo = Corners::new(ny);
        let mut hi = Corners::new(ny);
        phi_cell_column(&k, &phi, ny, 3, (0, ny - 1), &ds, &mut lo);
        phi_cell_column(&k, &phi, ny, 4, (0, ny - 1), &ds, &mut hi);
        let j = 4;
        let sum = |q: usize| {
            (lo.at(q, 1)[j + 1] + lo.at(q, 3)[j]) + (hi.at(q, 0)[j + 1] + hi.at(q, 2)[j])
        };
        let res = sum(RES);
        let mut pos = sum(POS);
        if diag {
            pos *= 4.0 / 9.0;
        }
        phi0 + phi_increment(res, pos, grid.area(4, 4), s, st.p.chi)
    }

    #[test]
    fn skipping_the_quiet_blocks_changes_no_bit() {
        let (mut a, mut b) = two_nh_runs(80.0);
        b.stepper.skip_quiet = false;
        let (mut quiet, mut all) = (0, 0);
        while a.state.t < 40.0 {
            a.step();
            b.step();
            let (q, n) = a.stepper.quiet_blocks();
            assert!(q < n, "some blocks hold the crack");
            assert_eq!(b.stepper.quiet_blocks().0, 0);
            (quiet, all) = (quiet + q, all + n);
        }
        // Far from the crack line φ is exactly 1 (its tail is snapped to 1 below 1 − 10⁻¹²).
        assert!(
            4 * quiet > all,
            "the test must skip a good part: {quiet} of {all}"
        );
        let (fa, fb) = (&a.state.f, &b.state.f);
        for (x, y) in [
            (&fa.ux, &fb.ux),
            (&fa.uy, &fb.uy),
            (&fa.px, &fb.px),
            (&fa.py, &fb.py),
            (&fa.phi, &fb.phi),
            (&fa.mass, &fb.mass),
        ] {
            assert!(x.iter().zip(y).all(|(u, v)| u.to_bits() == v.to_bits()));
        }
        assert!(a.state.shift > 0, "the crack ran into the treadmill");
    }

    #[test]
    fn row_sum_weight_keeps_the_wide_open_phi_update_stable() {
        // Linear growth factor of a smooth φ perturbation where Δt χ g″(φ) D = 40 (the mouth of
        // a wide-open crack), at φ = ⅓ where g‴ = 0: the row sum gives 1/(1 + 40), the diagonal
        // 1 − 40/(1 + 160/9) = −1.13, a period-2 blow-up (SPEC §9, item 1).
        let (phi0, d) = (1.0 / 3.0, 1.0);
        let s = 40.0 / d2g(phi0);
        let factor = |diag| {
            let e = 1e-7;
            (centre_update(phi0 + e, d, s, diag) - centre_update(phi0 - e, d, s, diag)) / (2.0 * e)
        };
        let (row, diag) = (factor(false), factor(true));
        assert!((row - 1.0 / 41.0).abs() < 0.01, "row-sum factor {row}");
        assert!(diag < -1.0, "diagonal factor {diag}");
    }
}
