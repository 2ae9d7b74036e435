//! The φ sub-steps: the explicit update with its implicit row-sum weight, and the D_q they read.

use super::element::{
    corner_cols, corner_loads, d2g_l, dg_l, drive, gradients, interp, scatter, scatter_grad,
    Consts, Corners, Gather,
};
use super::scratch::Scratch;
use super::{CHUNK, PAD, PHI_SNAP, POS, RES};
use crate::lanes::{Mask, LANES, V};
use crate::model::material::Material;
use crate::numerics::grid::Grid;
use crate::numerics::state::Fields;

/// D_q of cell rows `rows` of cell column c, from the fields the step started from: the same
/// expressions as [`cell_column`], for cells the stored band missed.
#[inline(always)]
pub(super) fn drive_rows<M: Material>(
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
        let hq = gradients(k, k.row(r).iy, &ux, &uy);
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

/// [`phi_update`] on lanes, with `drift` (an RKL stage's w(Y_{j−1} − Y_{j−2})) added before
/// the clamp: returns (φ, energy released, healed?).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn phi_update_lanes(
    phi: V,
    res: V,
    pos: V,
    area: V,
    dtp: f64,
    chi: f64,
    irreversible_below: f64,
    drift: Option<V>,
) -> (V, V, Mask) {
    let inc = -dtp * chi * res / (area + dtp * chi * pos);
    let mut new = match drift {
        None => phi + inc,
        Some(d) => phi + inc + d,
    }
    .clamp01();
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
pub(super) fn phi_cell_column(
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
pub(super) fn phi_cell_column_on<const P1: bool>(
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
    let mut r = rows.0;
    while r < rows.1 {
        let n = (ncell - r).min(LANES);
        let geo = k.row(r);
        let kw2 = (2.0 * k.p.kappa) * geo.w;
        let wq = &if P1 { k.wq[r & 1] } else { [geo.w; 4] };
        let ph = corner_loads(phi, ny, c, r, n, 1.0);
        let d = [
            V::load(ds, r),
            V::load(ds, dstride + r),
            V::load(ds, 2 * dstride + r),
            V::load(ds, 3 * dstride + r),
        ];
        let (pv, dx, dy) = interp::<P1>(k, geo.iy, &ph);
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
        let diff = scatter_grad(
            k,
            geo.ry,
            [kw2 * dx[0], kw2 * dx[1]],
            [kw2 * dy[0], kw2 * dy[1]],
        );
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

/// One φ sub-step over chunk kc: reads φ from `phi`, writes the active rows of `ophi` (the
/// chunk's columns of the other buffer). `stage` is the update's step and the weight w of the
/// previous change ([`crate::numerics::stepper::StepParams::phi_stage`]); with w > 0 `ophi`
/// holds the update before last on entry, and the new value adds w times φ's change since.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
// Generic in the law only so that `dispatch!` calls it as it calls the others.
#[allow(clippy::extra_unused_type_parameters)]
pub(super) fn sub_chunk<M: Material>(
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
    stage: (f64, f64),
) {
    let p = &k.p;
    let ny = grid.ny;
    let i0 = kc * CHUNK;
    let i1 = (i0 + CHUNK).min(grid.nx);
    let cs = 4 * (ny + PAD);
    let (dtp, w) = stage;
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
                let o = (i - i0) * ny + j;
                let drift = if w > 0.0 {
                    let prev = if n == LANES {
                        V::load(ophi, o)
                    } else {
                        V::load_partial(ophi, o, n, 1.0)
                    };
                    Some(w * (ph - prev))
                } else {
                    None
                };
                let (new, d, h) = phi_update_lanes(
                    ph,
                    g.sum(RES, j),
                    g.sum(POS, j),
                    V::load(area, j),
                    dtp,
                    p.chi,
                    p.irreversible_below,
                    drift,
                );
                diss = diss + valid.select(d, V::ZERO);
                healed = healed + h.and(valid).select(V::splat(1.0), V::ZERO);
                let dmg = new.lt(V::splat(p.phi_active)).and(valid);
                let rowv = V::splat(j as f64) + V::iota();
                blo = dmg.select(rowv, V::splat(f64::INFINITY)).min(blo);
                bhi = dmg.select(rowv + 1.0, V::splat(f64::NEG_INFINITY)).max(bhi);
                new.store_partial(ophi, o, n);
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
pub(super) fn fill_chunk<M: Material>(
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

/// A row range from lane minima and maxima (empty when nothing was found).
pub(super) fn band_of(lo: f64, hi: f64) -> (usize, usize) {
    if lo < hi {
        (lo as usize, hi as usize)
    } else {
        (0, 0)
    }
}
