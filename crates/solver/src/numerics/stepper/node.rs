//! The node pass: each node gathers its four cells' sums and takes the leapfrog update.

use super::element::{Consts, Corners, Gather};
use super::params::StepStats;
use super::phi::phi_update_lanes;
use super::quiet::Quiet;
use super::{FX, FY, MASS, MS, POS, RES};
use crate::lanes::{Mask, LANES, V};
use crate::model::discretisation::Grips;
use crate::numerics::grid::Grid;
use crate::numerics::state::Fields;

/// The node updates of node column i: momentum with the implicit drag, u, the mass, and the first
/// φ sub-step; its measurements into `st`. Returns the column's kinetic energy, the rows where
/// the new φ < `phi_active` and its largest |v|² (the caller finds that node: [`fastest_node`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn node_column(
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
pub(super) fn fastest_node(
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
pub(super) struct NodeCol<'a> {
    pub(super) k: &'a Consts,
    /// Node column i of u_x, u_y, p_x, p_y and φ, each of length ny (the outputs are sliced to
    /// the column too, so a full block's bounds checks are the loop's own condition).
    pub(super) cur: [&'a [f64]; 5],
    pub(super) i: usize,
    pub(super) ny: usize,
    pub(super) right_edge: bool,
    pub(super) gather: Gather<'a>,
    pub(super) area: &'a [f64],
    pub(super) edge_y: &'a [f64],
    pub(super) sponge: f64,
    pub(super) quiet: &'a Quiet,
}

/// The lane sums a node column collects, and its damaged rows.
pub(super) struct NodeAcc {
    pub(super) ke: V,
    pub(super) drag: V,
    pub(super) diss: V,
    pub(super) healed: V,
    pub(super) absorbed: V,
    pub(super) vmax2: V,
    pub(super) band: (usize, usize),
}

/// The node updates of rows j..j+LANES of a node column; `FULL`: all LANES rows exist.
#[inline(always)]
pub(super) fn node_block<const FULL: bool>(
    c: &NodeCol<'_>,
    j: usize,
    out: &mut [&mut [f64]; 6],
    acc: &mut NodeAcc,
) {
    let (k, ny) = (c.k, c.ny);
    let p = &k.p;
    let dt_kick = 0.5 * (p.dt + p.dt_prev);
    let dtp = p.phi_stage(1).0;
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
            None,
        );
        acc.diss = acc.diss + keep(d);
        acc.healed = acc.healed + h.and(valid).select(V::splat(1.0), V::ZERO);
        new
    };
    // The rows of the sub-steps' band: φ below phi_active, and (with phi_still) moving.
    let mut band = nphi.lt(V::splat(p.phi_active)).and(valid);
    if p.phi_still > 0.0 {
        let s = V::splat(p.phi_still);
        let moved = nphi - phi;
        band = band.and(moved.ge(s).or(moved.le(-s)));
    }
    if band.any() {
        let b = band.to_bits();
        for (l, &bit) in b.iter().enumerate().take(n) {
            if bit != 0 {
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
