//! The cell kernel: one column of cells gives its corners forces, mass and φ residuals, and on
//! measuring steps the energies and the least J.

use super::element::{
    corner_cols, corner_loads, d2g_l, dg_l, drive, gradients, phase_points, scatter, scatter_grad,
    Consts, Corners, PhasePoints, RowGeom,
};
use super::expanded::{centre_of, expanded_forces, least_j, spread_of, EXPANSION_TAU};
use super::params::{Failure, StepStats};
use super::quiet::Quiet;
use super::{FX, FY, MASS, MS, PAD, POS, RES};
use crate::lanes::{Mask, LANES, M2, V};
use crate::model::discretisation::Quadrature;
use crate::model::material::Material;
use crate::numerics::state::Fields;

/// Per-column lane accumulators of the cell kernel's measurements.
pub(super) struct CellAcc {
    pub(super) elastic: V,
    pub(super) surface: V,
    pub(super) min_j: V,
    pub(super) min_j_row: V,
    pub(super) min_j_intact: V,
}

impl CellAcc {
    pub(super) fn new() -> Self {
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
    pub(super) fn note_min_j(&mut self, r: usize, cellmin: V) {
        let better = cellmin.lt(self.min_j);
        self.min_j = better.select(cellmin, self.min_j);
        self.min_j_row = better.select(V::splat(r as f64) + V::iota(), self.min_j_row);
    }
    /// Folds the column into the chunk's stats (lowest row first among equal minima, so the
    /// first cell in row order wins as a sequential scan would have it).
    pub(super) fn finish(self, c: usize, st: &mut StepStats, energy: &mut [f64; 2]) {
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
pub(super) struct Points {
    pub(super) hq: [M2; 4],
    pub(super) e: [V; 4],
    pub(super) pk: [M2; 4],
    pub(super) ph: [V; 4],
    /// φ = 1 at all corners in all lanes: g = 1, g′ = 0, g″ = −12, ∇φ = 0, so the general φ path
    /// would give the same bits there and can be skipped.
    pub(super) intact: bool,
}

/// [`Points`] of cell rows r..r+LANES of cell column c (`n` real); `calm`: the block is quiet.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn points<M: Material, const G: bool>(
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
    let hq = gradients(k, k.row_of::<G>(r).iy, &ux, &uy);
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
pub(super) fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>) {
    let ColumnJob {
        cols,
        out,
        mut dst,
        stiffest,
        mut meas,
    } = job;
    debug_assert_eq!(MEASURE, meas.is_some());
    // The element and the rows are decided here, once per column: Q1's blocks carry none of
    // P1's weights, a uniform grid's none of the graded rows' loads (P1 is never graded).
    if cols.k.p1 {
        cell_blocks::<M, MEASURE, true, false>(&cols, out, &mut dst, stiffest, &mut meas);
    } else if cols.k.graded {
        cell_blocks::<M, MEASURE, false, true>(&cols, out, &mut dst, stiffest, &mut meas);
    } else {
        cell_blocks::<M, MEASURE, false, false>(&cols, out, &mut dst, stiffest, &mut meas);
    }
}

/// The blocks of one cell column on one element (`G`: graded rows): full blocks without masks;
/// the last, partial one with them.
#[inline(always)]
pub(super) fn cell_blocks<M: Material, const MEASURE: bool, const P1: bool, const G: bool>(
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
            && quiet_expanded::<M, MEASURE, G>(cols, r, out, stiffest, meas)
        {
            r += LANES;
            continue;
        }
        cell_block::<M, true, MEASURE, P1, G>(cols, r, out, dst, stiffest, meas);
        r += LANES;
    }
    if r < ncell {
        cell_block::<M, false, MEASURE, P1, G>(cols, r, out, dst, stiffest, meas);
    }
}

/// Whether the block of cell rows r..r+LANES stores its D_q (it overlaps `dst`'s band).
#[inline(always)]
pub(super) fn wants_d(dst: &Option<(&mut [f64], (usize, usize))>, r: usize) -> bool {
    dst.as_ref()
        .is_some_and(|(_, (lo, hi))| r < *hi && r + LANES > *lo)
}

/// What a block gives its corners besides its forces and φ terms: its lumped mass and, with
/// mass scaling, the mass times its stiffening. `keep` zeroes the lanes that are not cells.
#[inline(always)]
pub(super) fn put_mass(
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

/// One call of [`cell_column`]: what it reads, and where its corners, D_q, stiffening and
/// measurements go.
pub(super) struct ColumnJob<'a, M> {
    pub(super) cols: CellCol<'a, M>,
    pub(super) out: &'a mut Corners,
    pub(super) dst: Option<(&'a mut [f64], (usize, usize))>,
    pub(super) stiffest: &'a mut V,
    pub(super) meas: Option<(&'a mut CellAcc, &'a mut StepStats)>,
}

/// What [`cell_block`] reads for one cell column.
pub(super) struct CellCol<'a, M> {
    pub(super) mat: &'a M,
    pub(super) k: &'a Consts,
    pub(super) f: &'a Fields,
    pub(super) ny: usize,
    pub(super) c: usize,
    pub(super) v2l: &'a [f64],
    pub(super) v2r: &'a [f64],
    pub(super) quiet: &'a Quiet,
}

/// Cell rows r..r+LANES of a cell column; `FULL`: all LANES cells exist; `MEASURE` and `meas` as
/// in [`cell_column`].
#[inline(always)]
pub(super) fn cell_block<
    M: Material,
    const FULL: bool,
    const MEASURE: bool,
    const P1: bool,
    const G: bool,
>(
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
    let geo = k.row_of::<G>(r);
    let w = geo.w;
    let wq = &if P1 { k.wq[r & 1] } else { [w; 4] };
    let dstride = ny + PAD;
    let n = if FULL { LANES } else { ncell - r };
    let valid = Mask::first(n);
    // A quiet block is intact and nobody reads its φ residual: D_q only if stored.
    let calm = phi_on && quiet.cell(c, r / LANES);
    let want_d = wants_d(dst, r);
    let pts = points::<M, G>(mat, k, f, ny, c, r, n, calm);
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
        mass = if G {
            scatter::<P1>(k, wq)
        } else {
            k.m_intact[if P1 { r & 1 } else { 0 }]
        };
        if let (true, Some((ca, st))) = (MEASURE, meas.as_mut()) {
            measure_block::<P1, G>(k, c, r, n, &pts, &wg, None, ca, st);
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
        let phase = phase_points::<P1>(k, geo.iy, &ph);
        let (pc, gq, dx, dy) = phase;
        wg = [wq[0] * gq[0], wq[1] * gq[1], wq[2] * gq[2], wq[3] * gq[3]];
        gsum = gq[0] + gq[1] + gq[2] + gq[3];
        mass = scatter::<P1>(k, &wg);
        if let (true, Some((ca, st))) = (MEASURE, meas.as_mut()) {
            measure_block::<P1, G>(k, c, r, n, &pts, &wg, Some(&phase), ca, st);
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
            let kw2 = (2.0 * kap) * w;
            let diff = scatter_grad(
                k,
                geo.ry,
                [kw2 * dx[0], kw2 * dx[1]],
                [kw2 * dy[0], kw2 * dy[1]],
            );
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
        geo.ry,
        [s0.xx + s1.xx, s2.xx + s3.xx],
        [s0.xy + s2.xy, s1.xy + s3.xy],
    );
    let fy = scatter_grad(
        k,
        geo.ry,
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
pub(super) fn measure_block<const P1: bool, const G: bool>(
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
        ([k.row_of::<G>(r).w; 4], [Mask::splat(true); 4])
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

/// Cell rows r..r+LANES of cell column c, a quiet full block, by the expanded quadrature: the
/// 2×2 Gauss sum of the cell's energy written about its centre (exact for the quadratic part,
/// to O(a⁴) for the rest: [`Material::expanded_lanes`]), so one evaluation of the law per cell
/// instead of four. Stores what [`cell_block`] stores for a quiet block and, on measuring steps,
/// measures what [`measure_block`] does for an intact one: the expanded energy, and the least J
/// of the Gauss points (J is affine over the cell). A block the expansion holds in cannot fail
/// [`measure_block`]'s checks (every J_q ≥ `J_EXT` and finite), so none are made. False
/// (nothing stored or measured) where a lane leaves the expansion's range, for [`cell_block`]
/// to do. Graded rows' stretched cells take the rectangle's expressions; square ones keep the
/// square's, and its bits.
#[inline(always)]
pub(super) fn quiet_expanded<M: Material, const MEASURE: bool, const G: bool>(
    cols: &CellCol<'_, M>,
    r: usize,
    out: &mut Corners,
    stiffest: &mut V,
    meas: &mut Option<(&mut CellAcc, &mut StepStats)>,
) -> bool {
    let geo = cols.k.row_of::<G>(r);
    if !G || geo.ry.eq(V::splat(1.0)).all() {
        expanded_block::<M, MEASURE, true>(cols, &geo, r, out, stiffest, meas)
    } else {
        expanded_block::<M, MEASURE, false>(cols, &geo, r, out, stiffest, meas)
    }
}

/// [`quiet_expanded`] on cells of rows `geo`, square (`SQUARE`) or not.
#[inline(always)]
fn expanded_block<M: Material, const MEASURE: bool, const SQUARE: bool>(
    cols: &CellCol<'_, M>,
    geo: &RowGeom,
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
    let centre = centre_of::<SQUARE>(k, geo, &ux, &uy);
    let a = spread_of::<SQUARE>(k, geo);
    let x = mat.expanded_lanes::<SQUARE>(&centre, a, EXPANSION_TAU);
    if !x.ok.all() {
        return false;
    }
    let [fx, fy] = expanded_forces::<SQUARE>(k, geo, &x.p, x.qx, x.qy);
    out.put4(FX, r, fx);
    out.put4(FY, r, fy);
    // The general path's mass for g = 1 (cell_block's, for these rows).
    let mass = if SQUARE {
        k.m_intact[0]
    } else {
        scatter::<false>(k, &[geo.w; 4])
    };
    put_mass(k, out, r, mass, x.stiff, |v| v);
    // cell_block's rule for Σ_q g = 4 in every lane, as a branch: its mask and select per block
    // made the expanded step slower in paired runs.
    if 4.0 >= 4.0 * k.p.drag_g_thr {
        *stiffest = x.stiff.max(*stiffest);
    }
    if let (true, Some((ca, _))) = (MEASURE, meas.as_mut()) {
        // The cell's area, h² = 4w on a square.
        let area = if SQUARE {
            V::splat(4.0 * k.w)
        } else {
            4.0 * geo.w
        };
        ca.elastic = ca.elastic + area * x.energy;
        let cellmin = least_j::<SQUARE>(&centre, &a);
        ca.min_j_intact = cellmin.min(ca.min_j_intact);
        ca.note_min_j(r, cellmin);
    }
    true
}
