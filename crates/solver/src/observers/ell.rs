//! The nonlinear length ℓ = √A (SPEC §3, seed Fig. S1): A is the area near the tip where
//! r = ‖∂e_nl/∂H‖/‖∂e_le/∂H‖ ≥ a threshold (0.5, and 0.3 as in Fig. S2), counted over intact
//! material (φ ≥ ½). Also the per-cell fields e(H), r(H) and φ that snapshots draw.
//!
//! How it is measured: every 2×2 Gauss point of a cell is a sub-cell of area h·dy/4 with its own H
//! and φ. Within a square of half-side `ell_radius` around the tip, the sub-cells with r ≥ the
//! threshold and φ ≥ `ell_phi_min` (½ by default, SPEC §3; the damaged shoulders of a wide-open
//! band have φ > ½ and huge strains, so a larger value keeps them out) that are connected (4-neighbours) to one within `ell_seed_radius` of the
//! tip form the region; A is their area. A region that reaches the edge of the square is not local
//! to the tip (the far field itself is that nonlinear, or a wave joins it to a far patch): that
//! sample is `None`. The observer samples ℓ every `ell_every` over the final window and reports
//! the mean of the local samples when they are at least half of all (`ell_samples` counts them).

use crate::model::material::{Law, Material};
use crate::numerics::grid::{Grid, Quadrature};
use crate::numerics::state::{Fields, State};
use crate::observers::observe::{Observer, ObserverError, Schedule, View};
use crate::observers::result::RunResult;
use crate::observers::tip::find_tip;
use crate::tensor::Mat2;

/// The thresholds on r of the paper: ℓ_0.5 (main text) and ℓ_0.3 (Fig. S2).
pub const ELL_THRESHOLDS: [f64; 2] = [0.5, 0.3];

/// H = ∇u at Gauss point k of cell (c, r).
#[inline]
fn gradient(grid: &Grid, q: &Quadrature, f: &Fields, c: usize, r: usize, k: usize) -> Mat2 {
    let a0 = grid.idx(c, r);
    let ids = [a0, a0 + grid.ny, a0 + 1, a0 + grid.ny + 1];
    let (mut h, n) = (Mat2::ZERO, ids.len());
    for (a, &id) in ids.iter().enumerate().take(n) {
        h.xx += q.gx[k][a] * f.ux[id];
        h.xy += q.gy[k][a] * f.ux[id];
        h.yx += q.gx[k][a] * f.uy[id];
        h.yy += q.gy[k][a] * f.uy[id];
    }
    h
}

#[inline]
fn phi_at(grid: &Grid, q: &Quadrature, f: &Fields, c: usize, r: usize, k: usize) -> f64 {
    let a0 = grid.idx(c, r);
    let ids = [a0, a0 + grid.ny, a0 + 1, a0 + grid.ny + 1];
    ids.iter()
        .enumerate()
        .map(|(a, &id)| q.n[k][a] * f.phi[id])
        .sum()
}

/// Where the nonlinear region is sought (`[observe]` keys `ell_radius`, `ell_seed_radius`,
/// `ell_phi_min`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllParams {
    /// Half-side (ξ) of the square around the tip.
    pub radius: f64,
    /// Radius (ξ) around the tip within which the region must start.
    pub seed_radius: f64,
    /// Least φ of the material counted as intact (SPEC §3: ½).
    pub phi_min: f64,
}

/// The areas A (ξ²) of the nonlinear region for each threshold, around a tip at (x_tip, y_tip)
/// in the grid frame (module docs). `None` for a threshold whose region is not local to the tip.
pub fn nonlinear_areas<M: Material>(
    mat: &M,
    grid: &Grid,
    f: &Fields,
    tip: (f64, f64),
    thresholds: &[f64],
    p: EllParams,
) -> Vec<Option<f64>> {
    let (radius, seed_radius) = (p.radius, p.seed_radius);
    if M::IS_LINEAR {
        return thresholds.iter().map(|_| Some(0.0)).collect();
    }
    let qs = grid.row_quadratures();
    let h = grid.h;
    let cells_x = grid.nx - 1;
    let cells_y = grid.ny - 1;
    let c_lo = (((tip.0 - radius) / h).floor().max(0.0) as usize).min(cells_x - 1);
    let c_hi = (((tip.0 + radius) / h).ceil().max(0.0) as usize).min(cells_x - 1);
    let (r_lo, r_hi) = if grid.graded() {
        (grid.cell_row(tip.1 - radius), grid.cell_row(tip.1 + radius))
    } else {
        let y0 = grid.y(0);
        (
            (((tip.1 - radius - y0) / h).floor().max(0.0) as usize).min(cells_y - 1),
            (((tip.1 + radius - y0) / h).ceil().max(0.0) as usize).min(cells_y - 1),
        )
    };
    let (w, hgt) = (2 * (c_hi - c_lo + 1), 2 * (r_hi - r_lo + 1));
    // r at every sub-cell of the square, NaN where broken (φ < ½).
    let s = 1.0 / 3.0f64.sqrt();
    let pts = [0.5 * (1.0 - s), 0.5 * (1.0 + s)];
    let mut rv = vec![f64::NAN; w * hgt];
    let mut pos = vec![(0.0, 0.0); w * hgt];
    for c in c_lo..=c_hi {
        for r in r_lo..=r_hi {
            for k in 0..4 {
                let (kx, ky) = (k % 2, k / 2);
                let (sx, sy) = (2 * (c - c_lo) + kx, 2 * (r - r_lo) + ky);
                let id = sy * w + sx;
                pos[id] = (grid.x(c) + pts[kx] * h, grid.y(r) + pts[ky] * grid.dy(r));
                let q = Grid::quad_row(&qs, r);
                if phi_at(grid, q, f, c, r, k) >= p.phi_min {
                    rv[id] = mat.nonlinearity(gradient(grid, q, f, c, r, k));
                }
            }
        }
    }
    let area = 0.25 * h * h;
    thresholds
        .iter()
        .map(|&thr| {
            let mut seen = vec![false; w * hgt];
            let mut stack: Vec<usize> = Vec::new();
            for id in 0..w * hgt {
                let (dx, dy) = (pos[id].0 - tip.0, pos[id].1 - tip.1);
                if rv[id] >= thr && dx * dx + dy * dy <= seed_radius * seed_radius {
                    seen[id] = true;
                    stack.push(id);
                }
            }
            let (mut count, mut edge) = (0usize, false);
            // Graded rows: the sub-cells' own areas h·dy/4 (uniform: count × h²/4).
            let mut graded_area = 0.0;
            while let Some(id) = stack.pop() {
                count += 1;
                if grid.graded() {
                    graded_area += 0.25 * h * grid.dy(r_lo + id / w / 2);
                }
                let (sx, sy) = (id % w, id / w);
                if sx == 0 || sy == 0 || sx + 1 == w || sy + 1 == hgt {
                    edge = true;
                }
                let mut push = |n: usize| {
                    if !seen[n] && rv[n] >= thr {
                        seen[n] = true;
                        stack.push(n);
                    }
                };
                if sx > 0 {
                    push(id - 1);
                }
                if sx + 1 < w {
                    push(id + 1);
                }
                if sy > 0 {
                    push(id - w);
                }
                if sy + 1 < hgt {
                    push(id + w);
                }
            }
            if edge {
                None
            } else if grid.graded() {
                Some(graded_area)
            } else {
                Some(count as f64 * area)
            }
        })
        .collect()
}

/// ℓ = √A for each of [`ELL_THRESHOLDS`] at the state's current tip; `None` without a tip.
pub fn measure_ell(law: Law, state: &State, p: EllParams) -> Option<[Option<f64>; 2]> {
    let tip = find_tip(&state.grid, &state.f.phi)?;
    let a = crate::with_material!(law, |m| nonlinear_areas(
        &m,
        &state.grid,
        &state.f,
        (tip.x, tip.y),
        &ELL_THRESHOLDS,
        p
    ));
    Some([a[0].map(f64::sqrt), a[1].map(f64::sqrt)])
}

/// Cell-centred maps for pictures: e(H)/e_c, r(H) (NaN where broken), φ and J = det F, each
/// (nx − 1) × (ny − 1) cells, indexed `c * (ny − 1) + r` like the grid.
pub struct CellMaps {
    pub cells_x: usize,
    pub cells_y: usize,
    pub e_over_ec: Vec<f64>,
    pub r: Vec<f64>,
    pub phi: Vec<f64>,
    pub j: Vec<f64>,
    /// The node rows' y (ξ, grid frame) of a graded grid, cells_y + 1 of them; `None` where the
    /// rows are uniform, cells_y cells across L_y.
    pub rows_y: Option<Vec<f64>>,
}

/// The maps of [`CellMaps`] from a state, with H at the cell centre.
pub fn cell_maps(law: Law, e_c: f64, state: &State) -> CellMaps {
    crate::with_material!(law, |m| cell_maps_for(&m, e_c, state))
}

fn cell_maps_for<M: Material>(mat: &M, e_c: f64, state: &State) -> CellMaps {
    let grid = state.grid;
    let f = &state.f;
    let (cx, cy) = (grid.nx - 1, grid.ny - 1);
    let mut out = CellMaps {
        cells_x: cx,
        cells_y: cy,
        e_over_ec: vec![0.0; cx * cy],
        r: vec![f64::NAN; cx * cy],
        phi: vec![0.0; cx * cy],
        j: vec![0.0; cx * cy],
        rows_y: grid
            .graded()
            .then(|| (0..grid.ny).map(|j| grid.y(j)).collect()),
    };
    let h = grid.h;
    for c in 0..cx {
        for r in 0..cy {
            let a = grid.idx(c, r);
            let (b, t, bt) = (a + grid.ny, a + 1, a + grid.ny + 1);
            let dy = grid.dy(r);
            let hm = Mat2::new(
                0.5 * (f.ux[b] - f.ux[a] + f.ux[bt] - f.ux[t]) / h,
                0.5 * (f.ux[t] - f.ux[a] + f.ux[bt] - f.ux[b]) / dy,
                0.5 * (f.uy[b] - f.uy[a] + f.uy[bt] - f.uy[t]) / h,
                0.5 * (f.uy[t] - f.uy[a] + f.uy[bt] - f.uy[b]) / dy,
            );
            let phi = 0.25 * (f.phi[a] + f.phi[b] + f.phi[t] + f.phi[bt]);
            let id = c * cy + r;
            out.e_over_ec[id] = mat.energy(hm) / e_c;
            out.phi[id] = phi;
            out.j[id] = (hm + Mat2::IDENTITY).det();
            if phi >= 0.5 {
                out.r[id] = if M::IS_LINEAR {
                    0.0
                } else {
                    mat.nonlinearity(hm)
                };
            }
        }
    }
    out
}

/// Samples ℓ over the final window (`observe.ell_every`); fills `ell_05`, `ell_03`.
pub struct EllObserver {
    every: f64,
    params: EllParams,
    samples: Vec<[Option<f64>; 2]>,
}

impl EllObserver {
    pub fn new(every: f64, params: EllParams) -> Self {
        EllObserver {
            every,
            params,
            samples: Vec::new(),
        }
    }
}

impl Observer for EllObserver {
    fn name(&self) -> &'static str {
        "ell"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Time(self.every)
    }
    fn save(&self, w: &mut crate::checkpoint::Writer) {
        w.u64(self.samples.len() as u64);
        for s in &self.samples {
            for v in s {
                // NaN marks a missing value (a checkpoint keeps bits, not JSON).
                w.f64(v.unwrap_or(f64::NAN));
            }
        }
    }
    fn load(
        &mut self,
        r: &mut crate::checkpoint::Reader<'_>,
    ) -> Result<(), crate::checkpoint::CheckpointError> {
        let n = r.u64()? as usize;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let a = r.f64()?;
            let b = r.f64()?;
            out.push([
                Some(a).filter(|x| !x.is_nan()),
                Some(b).filter(|x| !x.is_nan()),
            ]);
        }
        self.samples = out;
        Ok(())
    }
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError> {
        let t0 = (1.0 - view.scene.classify.window_fraction) * view.scene.t_end;
        if view.state.t >= t0 {
            if let Some(s) = measure_ell(view.scene.law(), view.state, self.params) {
                self.samples.push(s);
            }
        }
        Ok(())
    }
    fn finish(&mut self, view: &View<'_>, result: &mut RunResult) -> Result<(), ObserverError> {
        if self.samples.is_empty() {
            if let Some(s) = measure_ell(view.scene.law(), view.state, self.params) {
                self.samples.push(s);
            }
        }
        // Waves passing the tip now and then join the region to far-away patches: the mean is
        // over the samples where it was local, if they are at least half of them.
        let local = |k: usize| -> Vec<f64> { self.samples.iter().filter_map(|s| s[k]).collect() };
        let mean = |v: &[f64]| {
            (!v.is_empty() && 2 * v.len() >= self.samples.len())
                .then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let (l5, l3) = (local(0), local(1));
        result.observables.ell_05 = mean(&l5);
        result.observables.ell_03 = mean(&l3);
        result.observables.ell_samples = Some(l5.len() as u32);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::material::{Linear, NeoHookean};

    const P8: EllParams = EllParams {
        radius: 8.0,
        seed_radius: 2.0,
        phi_min: 0.5,
    };

    /// A displacement field with a strong local strain around (x0, 0): u_y = a·y·exp(−ρ²/w²).
    fn bump(grid: Grid, x0: f64, amp: f64, width: f64) -> Fields {
        let mut f = Fields::zeros(grid.nodes());
        for i in 0..grid.nx {
            for j in 0..grid.ny {
                let (x, y) = (grid.x(i) - x0, grid.y(j));
                let a = grid.idx(i, j);
                f.uy[a] = amp * y * (-(x * x + y * y) / (width * width)).exp();
            }
        }
        f
    }

    #[test]
    fn nonlinear_region_grows_with_strain_and_is_zero_for_linear() {
        let grid = Grid::new(161, 81, 0.25);
        let small = bump(grid, 20.0, 0.05, 3.0);
        let large = bump(grid, 20.0, 1.2, 3.0);
        let nh = NeoHookean;
        let a_small = nonlinear_areas(&nh, &grid, &small, (20.0, 0.0), &[0.5], P8)[0];
        let a_large = nonlinear_areas(&nh, &grid, &large, (20.0, 0.0), &[0.5], P8)[0];
        assert_eq!(a_small, Some(0.0));
        let a = a_large.unwrap();
        assert!(a > 1.0 && a < 100.0, "{a}");
        let lin = nonlinear_areas(&Linear, &grid, &large, (20.0, 0.0), &[0.5], P8)[0];
        assert_eq!(lin, Some(0.0));
        // A lower threshold gives a larger region.
        let both = nonlinear_areas(&nh, &grid, &large, (20.0, 0.0), &ELL_THRESHOLDS, P8);
        assert!(both[1].unwrap() >= both[0].unwrap());
    }

    #[test]
    fn a_region_that_reaches_the_search_square_is_not_local() {
        let grid = Grid::new(161, 81, 0.25);
        // Uniform large strain everywhere: r ≥ 0.3 in the whole box.
        let mut f = Fields::zeros(grid.nodes());
        for i in 0..grid.nx {
            for j in 0..grid.ny {
                f.uy[grid.idx(i, j)] = 0.8 * grid.y(j);
            }
        }
        let a = nonlinear_areas(
            &NeoHookean,
            &grid,
            &f,
            (20.0, 0.0),
            &[0.3],
            EllParams { radius: 5.0, ..P8 },
        );
        assert_eq!(a[0], None);
    }
}
