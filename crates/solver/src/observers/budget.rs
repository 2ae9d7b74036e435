//! The energy budget of a run and the measured fracture energy Γ(v) (SPEC §6).
//!
//! The energy that reaches the tip is consumed in three ways: dissipated by the φ dynamics,
//! taken by the drag on nearly massless nodes (numerical, but spent at the tip), and left in the
//! wake as the surface energy of the broken band, Σ w [½κ|∇φ|² + e_c(1 − g)] (Γ0 per unit length
//! for a band at rest). With the treadmill, the wake leaves the box at the left edge; the observer
//! adds up the surface energy of the columns it drops (that of the current leftmost cell column
//! times the number of columns dropped since its last look, which it takes at the treadmill's
//! cadence). So the energy consumed is
//!   C(t) = dissipated + drag + surface in the box + surface dropped,
//! and Γ = ΔC/Δx_tip over the final window. A steady crack has Γ(v) = W (the energy released per
//! unit advance): the straight branch measures Γ(v).

use crate::model::material::Material;
use crate::model::phasefield::g;
use crate::numerics::grid::Grid;
use crate::numerics::state::State;
use crate::observers::observe::{Observer, ObserverError, Schedule, View};
use crate::observers::result::{EnergyBudget, RunResult};
use crate::tensor::Mat2;

/// (gradient, degradation) energies of cell columns c0..c1 (exclusive).
pub fn surface_parts(
    grid: &Grid,
    phi: &[f64],
    kappa: f64,
    e_c: f64,
    c0: usize,
    c1: usize,
) -> (f64, f64) {
    let qs = grid.row_quadratures();
    let (mut grad, mut deg) = (0.0, 0.0);
    for c in c0..c1.min(grid.nx - 1) {
        for r in 0..grid.ny - 1 {
            let q = Grid::quad_row(&qs, r);
            let a0 = grid.idx(c, r);
            let ph = [
                phi[a0],
                phi[a0 + grid.ny],
                phi[a0 + 1],
                phi[a0 + grid.ny + 1],
            ];
            for k in 0..4 {
                let (mut p, mut px, mut py) = (0.0, 0.0, 0.0);
                for (a, v) in ph.iter().enumerate() {
                    p += q.n[k][a] * v;
                    px += q.gx[k][a] * v;
                    py += q.gy[k][a] * v;
                }
                grad += q.w * 0.5 * kappa * (px * px + py * py);
                deg += q.w * e_c * (1.0 - g(p.clamp(0.0, 1.0)));
            }
        }
    }
    (grad, deg)
}

/// Elastic energy Σ w g(φ) e(H) over the Gauss points with φ < ½, plus the kinetic energy of
/// the nodes with φ < ½, in cell columns c0..c1 (exclusive): the energy held by broken material.
///
/// Only the rows between a column's first and last broken node are visited (the cells and nodes
/// outside add nothing), so the cost is about one read of φ per node outside the broken band.
pub fn broken_energy<M: Material>(mat: &M, state: &State, c0: usize, c1: usize) -> f64 {
    let grid = state.grid;
    let f = &state.f;
    let qs = grid.row_quadratures();
    let ny = grid.ny;
    let broken_rows = |i: usize| {
        let col = &f.phi[i * ny..(i + 1) * ny];
        let lo = col.iter().position(|&v| v < 0.5)?;
        let hi = col.iter().rposition(|&v| v < 0.5)?;
        Some((lo, hi))
    };
    let mut e = 0.0;
    let c1 = c1.min(grid.nx - 1);
    let mut right = if c0 < c1 { broken_rows(c0) } else { None };
    for c in c0..c1 {
        let left = right;
        right = broken_rows(c + 1);
        // Cells with a broken corner: rows lo − 1 ..= hi of the two node columns' broken rows.
        let cells = match (left, right) {
            (None, None) => continue,
            (Some(a), None) | (None, Some(a)) => a,
            (Some(a), Some(b)) => (a.0.min(b.0), a.1.max(b.1)),
        };
        for r in cells.0.saturating_sub(1)..=cells.1.min(ny - 2) {
            let q = Grid::quad_row(&qs, r);
            let a0 = grid.idx(c, r);
            let ids = [a0, a0 + grid.ny, a0 + 1, a0 + grid.ny + 1];
            if ids.iter().all(|&a| f.phi[a] >= 0.5) {
                continue;
            }
            for k in 0..4 {
                let (mut p, mut h) = (0.0, Mat2::ZERO);
                for (a, &id) in ids.iter().enumerate() {
                    p += q.n[k][a] * f.phi[id];
                    h.xx += q.gx[k][a] * f.ux[id];
                    h.xy += q.gy[k][a] * f.ux[id];
                    h.yx += q.gx[k][a] * f.uy[id];
                    h.yy += q.gy[k][a] * f.uy[id];
                }
                if p < 0.5 {
                    e += q.w * g(p.clamp(0.0, 1.0)) * mat.energy(h);
                }
            }
        }
        for r in left.map_or(0..0, |(lo, hi)| lo..hi + 1) {
            let a = grid.idx(c, r);
            if f.phi[a] < 0.5 && f.mass[a] > 0.0 {
                // Nodes shared with the next column count once: only the left node column.
                e += 0.5 * (f.px[a] * f.px[a] + f.py[a] * f.py[a]) / f.mass[a];
            }
        }
    }
    e
}

/// Tracks the energy consumed at the tip and fills `gamma_measured` and `energy`.
pub struct BudgetObserver {
    every: u64,
    last_shift: u64,
    dropped_surface: f64,
    dropped_broken: f64,
    /// (t, x_tip, C) at each look.
    consumed: Vec<(f64, f64, f64)>,
}

impl BudgetObserver {
    pub fn new(every: u64) -> Self {
        BudgetObserver {
            every,
            last_shift: 0,
            dropped_surface: 0.0,
            dropped_broken: 0.0,
            consumed: Vec::new(),
        }
    }

    fn column_surface(state: &State, kappa: f64, e_c: f64) -> f64 {
        let (a, b) = surface_parts(&state.grid, &state.f.phi, kappa, e_c, 0, 1);
        a + b
    }
}

/// Γ = ΔC/Δx over the samples with t ≥ t0; `None` when the tip moved less than `min_dx`.
pub fn gamma_over_window(consumed: &[(f64, f64, f64)], t0: f64, min_dx: f64) -> Option<f64> {
    let w: Vec<&(f64, f64, f64)> = consumed
        .iter()
        .filter(|s| s.0 >= t0 && s.1.is_finite())
        .collect();
    let (a, b) = (w.first()?, w.last()?);
    let dx = b.1 - a.1;
    (dx >= min_dx).then(|| (b.2 - a.2) / dx)
}

impl Observer for BudgetObserver {
    fn name(&self) -> &'static str {
        "budget"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Steps(self.every)
    }
    fn save(&self, w: &mut crate::checkpoint::Writer) {
        w.u64(self.last_shift);
        w.f64(self.dropped_surface);
        w.f64(self.dropped_broken);
        w.u64(self.consumed.len() as u64);
        for &(a, b, c) in &self.consumed {
            w.f64(a);
            w.f64(b);
            w.f64(c);
        }
    }
    fn load(
        &mut self,
        r: &mut crate::checkpoint::Reader<'_>,
    ) -> Result<(), crate::checkpoint::CheckpointError> {
        self.last_shift = r.u64()?;
        self.dropped_surface = r.f64()?;
        self.dropped_broken = r.f64()?;
        let n = r.u64()? as usize;
        self.consumed = (0..n)
            .map(|_| Ok((r.f64()?, r.f64()?, r.f64()?)))
            .collect::<Result<_, crate::checkpoint::CheckpointError>>()?;
        Ok(())
    }
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError> {
        // The tip sample of this step was taken before the treadmill moved: its surface still
        // holds the columns dropped just now, so C uses the dropped total from before them.
        let before = self.dropped_surface + self.dropped_broken;
        let shift = view.state.shift;
        let law = view.scene.law();
        let st = view.state;
        if shift > self.last_shift {
            let s = Self::column_surface(st, view.setup.kappa, view.scene.e_c);
            let b = crate::with_material!(law, |m| broken_energy(&m, st, 0, 1));
            self.dropped_surface += s * (shift - self.last_shift) as f64;
            self.dropped_broken += b * (shift - self.last_shift) as f64;
            self.last_shift = shift;
        }
        if let Some(tip) = view.tips.last() {
            if tip.t == st.t {
                let b = crate::with_material!(law, |m| broken_energy(&m, st, 0, st.grid.nx));
                self.consumed.push((
                    tip.t,
                    tip.x_tip,
                    tip.dissipated + tip.drag + tip.surface + b + before,
                ));
            }
        }
        Ok(())
    }
    fn finish(&mut self, view: &View<'_>, result: &mut RunResult) -> Result<(), ObserverError> {
        let t0 = crate::observers::analysis::window_start(
            view.tips,
            view.scene.classify.window_fraction,
        );
        result.observables.gamma_measured =
            gamma_over_window(&self.consumed, t0, 4.0 * view.scene.h);
        let (gradient, degradation) = surface_parts(
            &view.state.grid,
            &view.state.f.phi,
            view.setup.kappa,
            view.scene.e_c,
            0,
            view.state.grid.nx - 1,
        );
        let last = view.tips.last().copied().unwrap_or_default();
        result.observables.energy = Some(EnergyBudget {
            elastic: last.elastic,
            kinetic: last.kinetic,
            gradient,
            degradation,
            dissipated: last.dissipated,
            drag: last.drag,
            dropped_surface: self.dropped_surface,
            dropped_broken: self.dropped_broken,
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::phasefield::{gamma0, BandProfile};

    #[test]
    fn a_band_at_rest_carries_gamma0_per_unit_length() {
        let e_c = 0.1;
        let grid = Grid::new(41, 161, 0.125);
        let p = BandProfile::new();
        let mut phi = vec![1.0; grid.nodes()];
        for i in 0..grid.nx {
            for j in 0..grid.ny {
                phi[grid.idx(i, j)] = p.at(grid.y(j));
            }
        }
        let (a, b) = surface_parts(&grid, &phi, 2.0 * e_c, e_c, 0, grid.nx - 1);
        let per_length = (a + b) / grid.lx();
        assert!(
            (per_length / gamma0(e_c) - 1.0).abs() < 0.01,
            "{per_length}"
        );
    }

    #[test]
    fn gamma_is_the_slope_of_consumed_energy_over_the_window() {
        let c: Vec<(f64, f64, f64)> = (0..100)
            .map(|k| {
                let t = k as f64;
                (t, 0.5 * t, 7.0 + 0.3 * 0.5 * t)
            })
            .collect();
        let g = gamma_over_window(&c, 50.0, 1.0).unwrap();
        assert!((g - 0.3).abs() < 1e-12);
        assert_eq!(gamma_over_window(&c, 99.5, 1.0), None);
    }
}
