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

use crate::grid::{Grid, Quadrature};
use crate::material::{Mat2, Material};
use crate::phasefield::{d2g, dg, g};
use crate::state::{Fields, State};
use rayon::prelude::*;
use serde::Serialize;

/// Node columns per parallel chunk (fixed, for determinism across thread counts).
const CHUNK: usize = 16;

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
    pub irreversible: bool,
    pub freeze_phi: bool,
    pub g_floor: f64,
    pub drag_gamma: f64,
    pub drag_g_thr: f64,
    /// Mass scaling of light material: m_a ≥ Σ w g N_a s_c / s_allow (see [`Stepper::step`]).
    pub mass_scaling: bool,
    /// The stiffening the current Δt tolerates, (Δt_base/Δt)².
    pub s_allow: f64,
    pub eps0: f64,
    /// Extra velocity damping rate (only during the relaxation phase), in c_s/ξ.
    pub damping: f64,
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

/// What a cell gives each of its four corners.
#[derive(Clone, Copy, Default)]
struct CellOut {
    fx: [f64; 4],
    fy: [f64; 4],
    m: [f64; 4],
    /// Σ_q w g N_a × the cell's stiffening: the mass the corner needs to be stable at s = 1.
    ms: [f64; 4],
    r: [f64; 4],
    pos: [f64; 4],
}

/// Per-chunk scratch, kept between steps.
struct Scratch {
    left: Vec<CellOut>,
    right: Vec<CellOut>,
    stats: StepStats,
    /// (elastic, surface, kinetic) of each node column of the chunk: the treadmill's bookkeeping.
    col_energy: Vec<[f64; 3]>,
}

/// The stepper: the double buffer, the stored D_q for sub-steps, and the scratch.
pub struct Stepper<M: Material> {
    pub mat: M,
    pub p: StepParams,
    quad: Quadrature,
    next: Fields,
    /// D_q per cell (for φ sub-steps), indexed like nodes of columns 0..nx−1 without the top row.
    dstore: Vec<[f64; 4]>,
    /// Per node column, the rows [lo, hi) the φ sub-steps update.
    active: Vec<(usize, usize)>,
    scratch: Vec<Scratch>,
}

/// The semi-implicit increment Δφ_a = −Δt_φ χ R_a / (A_a + Δt_φ χ Σ_q w_q max(0, g″D_q) N_a).
#[inline(always)]
fn phi_increment(res: f64, pos: f64, area: f64, dtp: f64, chi: f64) -> f64 {
    -dtp * chi * res / (area + dtp * chi * pos)
}

/// The φ update of one node (shared by the first sub-step and the rest): the increment, the
/// clamp to [0, 1] and the irreversibility. Returns (φ, energy released, healed?).
#[inline(always)]
fn phi_update(
    phi: f64,
    res: f64,
    pos: f64,
    area: f64,
    dtp: f64,
    chi: f64,
    irreversible: bool,
) -> (f64, f64, u64) {
    let mut new = (phi + phi_increment(res, pos, area, dtp, chi)).clamp(0.0, 1.0);
    let mut healed = 0;
    if irreversible && phi < 0.5 && new > phi {
        new = phi;
        healed = 1;
    }
    // The energy this move releases, −(∂E/∂φ_a)Δφ_a with the residual R_a = ∂(U + T)/∂φ_a at
    // fixed (u, p): exact to first order whatever the denominator, the clamp or the
    // irreversibility made of Δφ.
    (new, -res * (new - phi), healed)
}

impl<M: Material> Stepper<M> {
    pub fn new(mat: M, p: StepParams, grid: Grid) -> Self {
        let nchunks = grid.nx.div_ceil(CHUNK);
        let cells_per_col = grid.ny - 1;
        let scratch = (0..nchunks)
            .map(|_| Scratch {
                left: vec![CellOut::default(); cells_per_col],
                right: vec![CellOut::default(); cells_per_col],
                stats: StepStats::empty(),
                col_energy: vec![[0.0; 3]; CHUNK],
            })
            .collect();
        let dstore = if p.freeze_phi {
            Vec::new()
        } else {
            vec![[0.0; 4]; grid.nx * cells_per_col]
        };
        Stepper {
            mat,
            p,
            quad: Quadrature::new(grid.h),
            next: Fields::zeros(grid.nodes()),
            dstore,
            active: Vec::with_capacity(grid.nx),
            scratch,
        }
    }

    /// The energy the treadmill drops with the left column, from the last step: the elastic and
    /// surface energy of cell column 0, the kinetic energy of node column 0, and half of node
    /// column 1's (the half of its mass that sat in the dropped cells).
    pub fn left_column_energy(&self) -> f64 {
        let [e0, e1] = [self.scratch[0].col_energy[0], self.scratch[0].col_energy[1]];
        e0[0] + e0[1] + e0[2] + 0.5 * e1[2]
    }

    /// Advances the state by one Δt. Returns the step's measurements; a failure is in
    /// `stats.failure` and leaves the state at the new (bad) values for diagnosis.
    pub fn step(&mut self, s: &mut State) -> StepStats {
        let grid = s.grid;
        let ny = grid.ny;
        let cw = CHUNK * ny;
        let cells_per_col = ny - 1;
        let mat = self.mat;
        let p = self.p;
        let q = self.quad;
        let cur = &s.f;
        let store_d = p.n_sub > 1 && !p.freeze_phi;
        let dt_kick = 0.5 * (p.dt + p.dt_prev);
        let dchunks: Vec<&mut [[f64; 4]]> = if store_d {
            self.dstore.chunks_mut(CHUNK * cells_per_col).collect()
        } else {
            self.scratch.iter().map(|_| &mut [][..]).collect()
        };
        let nx = &mut self.next;
        (
            nx.ux.par_chunks_mut(cw),
            nx.uy.par_chunks_mut(cw),
            nx.px.par_chunks_mut(cw),
            nx.py.par_chunks_mut(cw),
            nx.phi.par_chunks_mut(cw),
            nx.mass.par_chunks_mut(cw),
            self.scratch.par_iter_mut(),
            dchunks.into_par_iter(),
        )
            .into_par_iter()
            .enumerate()
            .for_each(|(k, (oux, ouy, opx, opy, ophi, omass, sc, dst))| {
                let i0 = k * CHUNK;
                let i1 = (i0 + CHUNK).min(grid.nx);
                sc.stats = StepStats::empty();
                sc.col_energy.fill([0.0; 3]);
                let mut scratch_e = [0.0; 2];
                let mut st = StepStats::empty();
                if i0 > 0 {
                    cell_column(
                        &mat,
                        &q,
                        &p,
                        cur,
                        grid,
                        i0 - 1,
                        &mut sc.left,
                        None,
                        &mut scratch_e,
                        &mut st,
                    );
                } else {
                    sc.left.fill(CellOut::default());
                }
                for i in i0..i1 {
                    let mut e = [0.0; 2];
                    if i + 1 < grid.nx {
                        let d = if store_d {
                            Some(&mut dst[(i - i0) * cells_per_col..(i - i0 + 1) * cells_per_col])
                        } else {
                            None
                        };
                        cell_column(
                            &mat,
                            &q,
                            &p,
                            cur,
                            grid,
                            i,
                            &mut sc.right,
                            d,
                            &mut e,
                            &mut st,
                        );
                    } else {
                        sc.right.fill(CellOut::default());
                    }
                    let mut ke_col = 0.0;
                    for j in 0..ny {
                        let a = grid.idx(i, j);
                        let l = a - i0 * ny;
                        let gather = |f: fn(&CellOut) -> &[f64; 4]| {
                            corner_sum(&sc.left, &sc.right, j, |c, k| f(c)[k])
                        };
                        let fx = gather(|c| &c.fx);
                        let fy = gather(|c| &c.fy);
                        let msum = gather(|c| &c.m);
                        let area = grid.area(i, j);
                        let mut m = msum.max(p.g_floor * area);
                        if p.mass_scaling {
                            // Light cells that stiffen (a wide-open broken band) are not in the
                            // adaptive Δt; their nodes get the mass that keeps ω Δt stable.
                            m = m.max(gather(|c| &c.ms) / p.s_allow);
                        }
                        // Momentum with the implicit drag on nearly massless nodes (SPEC §9, item 3).
                        let ratio = m / area;
                        let r = if ratio < p.drag_g_thr {
                            let t = 1.0 - ratio / p.drag_g_thr;
                            t * t
                        } else {
                            0.0
                        };
                        let (px0, py0) = (cur.px[a], cur.py[a]);
                        let right_edge = i + 1 == grid.nx;
                        let fixed_y = j == 0 || j + 1 == ny || right_edge;
                        // Dirichlet components take no force: u_y on the top and bottom edges,
                        // all of u on the right edge.
                        let sx = if right_edge { 0.0 } else { px0 + dt_kick * fx };
                        let sy = if fixed_y { 0.0 } else { py0 + dt_kick * fy };
                        let damp = 1.0 / (1.0 + p.dt * (p.drag_gamma * r + p.damping));
                        let (npx, npy) = (sx * damp, sy * damp);
                        st.drag +=
                            0.5 * ((sx * sx + sy * sy) - (npx * npx + npy * npy)).max(0.0) / m;
                        let ke = 0.25 * (px0 * px0 + py0 * py0 + npx * npx + npy * npy) / m;
                        st.kinetic += ke;
                        ke_col += ke;
                        oux[l] = cur.ux[a] + p.dt * npx / m;
                        ouy[l] = cur.uy[a] + p.dt * npy / m;
                        opx[l] = npx;
                        opy[l] = npy;
                        omass[l] = m;
                        let sp2 = (npx * npx + npy * npy) / (m * m);
                        if sp2 > st.vmax * st.vmax {
                            st.vmax = sp2.sqrt();
                            st.vmax_mass = ratio;
                            st.vmax_phi = cur.phi[a];
                            st.vmax_node = (i, j);
                        }
                        // φ: the first sub-step, with φⁿ and D at uⁿ.
                        ophi[l] = if p.freeze_phi || right_edge {
                            cur.phi[a]
                        } else {
                            let res = gather(|c| &c.r);
                            let pos = gather(|c| &c.pos);
                            let dtp = p.dt / p.n_sub as f64;
                            let (new, diss, healed) =
                                phi_update(cur.phi[a], res, pos, area, dtp, p.chi, p.irreversible);
                            st.dissipated += diss;
                            st.healed += healed;
                            new
                        };
                    }
                    sc.col_energy[i - i0] = [e[0], e[1], ke_col];
                    std::mem::swap(&mut sc.left, &mut sc.right);
                }
                sc.stats = st;
            });
        std::mem::swap(&mut s.f, &mut self.next);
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
        if p.n_sub > 1 && !p.freeze_phi {
            self.find_active(grid, &s.f.phi);
        }
        for _ in 1..p.n_sub {
            if p.freeze_phi {
                break;
            }
            let (d, h) = self.phi_substep(s);
            stats.dissipated += d;
            stats.healed += h;
        }
        s.t += p.dt;
        s.step += 1;
        self.p.dt_prev = p.dt;
        stats
    }

    /// The rows of each node column where φ can change in a sub-step: nodes with φ < 1 − 10⁻⁹,
    /// dilated by one column and two rows. Elsewhere φ = 1 exactly and g′(1) = 0, so φ stays put;
    /// the band grows by a column per step, faster than any tip moves (v Δt < h).
    fn find_active(&mut self, grid: Grid, phi: &[f64]) {
        let ny = grid.ny;
        let raw: Vec<(usize, usize)> = phi
            .par_chunks(ny)
            .map(|col| {
                let lo = col.iter().position(|&v| v < 1.0 - 1e-9);
                match lo {
                    Some(lo) => (
                        lo,
                        ny - col.iter().rev().position(|&v| v < 1.0 - 1e-9).unwrap_or(0),
                    ),
                    None => (ny, 0),
                }
            })
            .collect();
        self.active.clear();
        for i in 0..grid.nx {
            let (mut lo, mut hi) = raw[i];
            for k in [i.wrapping_sub(1), i + 1] {
                if let Some(&(l, h)) = raw.get(k) {
                    lo = lo.min(l);
                    hi = hi.max(h);
                }
            }
            self.active.push(if lo < hi {
                (lo.saturating_sub(2), (hi + 2).min(ny))
            } else {
                (0, 0)
            });
        }
    }

    /// One more explicit φ sub-step with the stored D_q (u and v frozen), on the active rows only.
    /// Returns (dissipated, healed).
    fn phi_substep(&mut self, s: &mut State) -> (f64, u64) {
        let grid = s.grid;
        let ny = grid.ny;
        let cw = CHUNK * ny;
        let cells_per_col = ny - 1;
        let p = self.p;
        let q = self.quad;
        let phi = &s.f.phi;
        let dstore = &self.dstore;
        let active = &self.active;
        // Cell rows of cell column c that node columns c and c+1 need.
        let cell_rows = |c: usize| -> (usize, usize) {
            let (a, b) = (active[c], active.get(c + 1).copied().unwrap_or((0, 0)));
            let lo = if a.0 < a.1 { a.0 } else { b.0 }.min(if b.0 < b.1 { b.0 } else { a.0 });
            let hi = a.1.max(b.1);
            (lo.saturating_sub(1), hi.min(cells_per_col))
        };
        let dtp = p.dt / p.n_sub as f64;
        let out: Vec<(f64, u64)> = self
            .next
            .phi
            .par_chunks_mut(cw)
            .zip(self.scratch.par_iter_mut())
            .enumerate()
            .map(|(k, (ophi, sc))| {
                let i0 = k * CHUNK;
                let i1 = (i0 + CHUNK).min(grid.nx);
                let (mut diss, mut healed) = (0.0, 0u64);
                if i0 > 0 {
                    phi_cell_column(
                        &q,
                        &p,
                        phi,
                        dstore,
                        grid,
                        i0 - 1,
                        cell_rows(i0 - 1),
                        &mut sc.left,
                    );
                }
                for i in i0..i1 {
                    let col = i * ny..(i + 1) * ny;
                    ophi[col.start - i0 * ny..col.end - i0 * ny].copy_from_slice(&phi[col]);
                    let (lo, hi) = active[i];
                    if i + 1 == grid.nx || lo >= hi {
                        std::mem::swap(&mut sc.left, &mut sc.right);
                        if i + 1 < grid.nx {
                            phi_cell_column(
                                &q,
                                &p,
                                phi,
                                dstore,
                                grid,
                                i,
                                cell_rows(i),
                                &mut sc.left,
                            );
                        }
                        continue;
                    }
                    phi_cell_column(&q, &p, phi, dstore, grid, i, cell_rows(i), &mut sc.right);
                    if i == 0 {
                        sc.left.fill(CellOut::default());
                    }
                    for j in lo..hi {
                        let a = grid.idx(i, j);
                        let res = corner_sum(&sc.left, &sc.right, j, |c, k| c.r[k]);
                        let pos = corner_sum(&sc.left, &sc.right, j, |c, k| c.pos[k]);
                        let (new, d, h) = phi_update(
                            phi[a],
                            res,
                            pos,
                            grid.area(i, j),
                            dtp,
                            p.chi,
                            p.irreversible,
                        );
                        ophi[a - i0 * ny] = new;
                        diss += d;
                        healed += h;
                    }
                    std::mem::swap(&mut sc.left, &mut sc.right);
                }
                (diss, healed)
            })
            .collect();
        std::mem::swap(&mut s.f.phi, &mut self.next.phi);
        out.iter().fold((0.0, 0), |(d, h), (a, b)| (d + a, h + b))
    }
}

/// The sum over the four cells around node row j of a node column: `lo` is the cell column to
/// its left, `hi` to its right; missing cells (edges) give nothing. The order is fixed.
#[inline(always)]
fn corner_sum(lo: &[CellOut], hi: &[CellOut], j: usize, f: impl Fn(&CellOut, usize) -> f64) -> f64 {
    let n = lo.len();
    let mut s = 0.0;
    if j > 0 {
        s += f(&lo[j - 1], 3);
    }
    if j < n {
        s += f(&lo[j], 1);
    }
    if j > 0 {
        s += f(&hi[j - 1], 2);
    }
    if j < n {
        s += f(&hi[j], 0);
    }
    s
}

/// φ at a quadrature point, clamped for g.
#[inline(always)]
fn interp(w: &[f64; 4], v: &[f64; 4]) -> f64 {
    w[0] * v[0] + w[1] * v[1] + w[2] * v[2] + w[3] * v[3]
}

/// Everything one cell column c (between node columns c and c+1) gives its corners.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn cell_column<M: Material>(
    mat: &M,
    q: &Quadrature,
    p: &StepParams,
    f: &Fields,
    grid: Grid,
    c: usize,
    out: &mut [CellOut],
    mut dstore: Option<&mut [[f64; 4]]>,
    energy: &mut [f64; 2],
    st: &mut StepStats,
) {
    let ny = grid.ny;
    for (r, o) in out.iter_mut().enumerate() {
        let a0 = c * ny + r;
        let ids = [a0, a0 + ny, a0 + 1, a0 + ny + 1];
        let ux = ids.map(|a| f.ux[a]);
        let uy = ids.map(|a| f.uy[a]);
        let ph = ids.map(|a| f.phi[a]);
        let v2 = if p.kinetic_term {
            ids.map(|a| {
                let m = f.mass[a];
                (f.px[a] * f.px[a] + f.py[a] * f.py[a]) / (m * m)
            })
        } else {
            [0.0; 4]
        };
        *o = CellOut::default();
        let mut dq = [0.0; 4];
        let mut hsum = Mat2::ZERO;
        let mut gsum = 0.0;
        for k in 0..4 {
            let (n, gx, gy) = (&q.n[k], &q.gx[k], &q.gy[k]);
            let h = Mat2::new(
                interp(gx, &ux),
                interp(gy, &ux),
                interp(gx, &uy),
                interp(gy, &uy),
            );
            let phq = interp(n, &ph).clamp(0.0, 1.0);
            let (phx, phy) = (interp(gx, &ph), interp(gy, &ph));
            let gq = g(phq);
            let (e, pk) = mat.energy_stress(h);
            let jdet = 1.0 + h.xx + h.yy + h.det();
            if !(e.is_finite() && pk.xx.is_finite() && pk.yy.is_finite()) && st.failure.is_none() {
                st.failure = Some(Failure::NonFinite { cell: (c, r) });
            }
            if jdet < st.min_j {
                st.min_j = jdet;
                st.min_j_cell = (c, r);
            }
            if phq >= 0.5 {
                st.min_j_intact = st.min_j_intact.min(jdet);
                if jdet <= 0.0 && st.failure.is_none() {
                    st.failure = Some(Failure::NonPositiveJacobian {
                        cell: (c, r),
                        j: jdet,
                    });
                }
            }
            let wg = q.w * gq;
            hsum = hsum + h;
            gsum += gq;
            for a in 0..4 {
                o.fx[a] -= wg * (pk.xx * gx[a] + pk.xy * gy[a]);
                o.fy[a] -= wg * (pk.yx * gx[a] + pk.yy * gy[a]);
                o.m[a] += wg * n[a];
            }
            energy[0] += wg * e;
            energy[1] += q.w * (0.5 * p.kappa * (phx * phx + phy * phy) + p.e_c * (1.0 - gq));
            if !p.freeze_phi {
                let d = e - p.e_c - 0.5 * interp(n, &v2);
                dq[k] = d;
                let (g1, g2) = (dg(phq), d2g(phq) * d);
                for a in 0..4 {
                    o.r[a] += q.w * (p.kappa * (phx * gx[a] + phy * gy[a]) + g1 * d * n[a]);
                    o.pos[a] += q.w * g2.max(0.0) * n[a];
                }
            }
        }
        if let Some(ds) = dstore.as_deref_mut() {
            ds[r] = dq;
        }
        let stiff = mat.stiffening(hsum * 0.25);
        if gsum >= 4.0 * p.drag_g_thr {
            st.stiffening = st.stiffening.max(stiff);
        }
        if p.mass_scaling {
            for a in 0..4 {
                o.ms[a] = o.m[a] * stiff;
            }
        }
    }
}

/// The φ residual and the implicit weight of one cell column, with D_q from the last force pass.
/// Only cell rows `rows` are computed; the others keep stale values nobody reads.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn phi_cell_column(
    q: &Quadrature,
    p: &StepParams,
    phi: &[f64],
    dstore: &[[f64; 4]],
    grid: Grid,
    c: usize,
    rows: (usize, usize),
    out: &mut [CellOut],
) {
    let ny = grid.ny;
    let cells_per_col = ny - 1;
    for r in rows.0..rows.1 {
        let o = &mut out[r];
        let a0 = c * ny + r;
        let ph = [phi[a0], phi[a0 + ny], phi[a0 + 1], phi[a0 + ny + 1]];
        let dq = dstore[c * cells_per_col + r];
        o.r = [0.0; 4];
        o.pos = [0.0; 4];
        for k in 0..4 {
            let (n, gx, gy) = (&q.n[k], &q.gx[k], &q.gy[k]);
            let phq = interp(n, &ph).clamp(0.0, 1.0);
            let (phx, phy) = (interp(gx, &ph), interp(gy, &ph));
            let d = dq[k];
            let (g1, g2) = (dg(phq), d2g(phq) * d);
            for a in 0..4 {
                o.r[a] += q.w * (p.kappa * (phx * gx[a] + phy * gy[a]) + g1 * d * n[a]);
                o.pos[a] += q.w * g2.max(0.0) * n[a];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One unclamped φ sub-step at the centre node of a uniform patch with φ = φ0 and a wide-open D;
    /// `diag` replaces the row-sum weight by the diagonal Σ_q w g″D N_a² (4/9 of it here).
    fn centre_update(phi0: f64, d: f64, s: f64, diag: bool) -> f64 {
        let grid = Grid::new(9, 9, 0.25);
        let q = Quadrature::new(grid.h);
        let p = StepParams {
            e_c: 0.1,
            kappa: 0.2,
            chi: 1.0,
            dt: s,
            dt_prev: s,
            n_sub: 1,
            dt_phi_max: s,
            kinetic_term: true,
            irreversible: false,
            freeze_phi: false,
            g_floor: 1e-4,
            drag_gamma: 20.0,
            drag_g_thr: 0.05,
            mass_scaling: true,
            s_allow: 1.0,
            eps0: 0.0,
            damping: 0.0,
        };
        let phi = vec![phi0; grid.nodes()];
        let dstore = vec![[d; 4]; grid.nx * (grid.ny - 1)];
        let mut lo = vec![CellOut::default(); grid.ny - 1];
        let mut hi = lo.clone();
        phi_cell_column(&q, &p, &phi, &dstore, grid, 3, (0, grid.ny - 1), &mut lo);
        phi_cell_column(&q, &p, &phi, &dstore, grid, 4, (0, grid.ny - 1), &mut hi);
        let res = corner_sum(&lo, &hi, 4, |c, k| c.r[k]);
        let mut pos = corner_sum(&lo, &hi, 4, |c, k| c.pos[k]);
        if diag {
            pos *= 4.0 / 9.0;
        }
        phi0 + phi_increment(res, pos, grid.area(4, 4), s, p.chi)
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
