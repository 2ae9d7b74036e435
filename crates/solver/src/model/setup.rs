//! What follows from a scene before the first step: the applied strain ε₀ solved from W/Γ0 with the
//! material's own energy, the grid size, the model constants κ and χ, and the time steps chosen
//! from every stability limit (SPEC §1, §5).

use crate::model::error::SceneError;
use crate::model::material::MaterialKind;
use crate::model::scene::{Dt, Scene};
use crate::tensor::Mat2;
use serde::Serialize;

/// Derived constants of a run, all in the units of SPEC §1.
#[derive(Clone, Debug, Serialize)]
pub struct Setup {
    /// Applied strain ε₀ (u_y = ±ε₀ L_y/2 on the edges).
    pub eps0: f64,
    /// Γ0/μξ.
    pub gamma0: f64,
    /// Nodes along x and y.
    pub nx: usize,
    pub ny: usize,
    /// The node rows' y of a graded grid (`None`: uniform rows at h).
    #[serde(skip)]
    pub rows: Option<Vec<f64>>,
    /// The smallest cell side (ξ), which sets the stability limits: h, or a graded grid's
    /// smallest row spacing where that is smaller.
    pub h_min: f64,
    /// Gradient coefficient κ = 2 e_c ξ².
    pub kappa: f64,
    /// Phase-field mobility χ = 1/(2 e_c β).
    pub chi: f64,
    /// The mechanical step Δt.
    pub dt: f64,
    /// The wave stability limit for Δt at the applied strain.
    pub dt_limit: f64,
    /// φ sub-steps per mechanical step at the initial Δt (explicit diffusion limit).
    pub n_sub: usize,
    /// The explicit φ diffusion limit: the Q1 Laplacian's largest eigenvalue is 4/h² (P1's
    /// 8/h²), so Δt_φ ≤ h²β/2 (h²β/4), h the smallest cell side `h_min`; 0.9 of it is used.
    pub dt_phi_max: f64,
    /// Δt before the stiffening of the law at the applied strain: dt_factor·h_min/√5, or the
    /// user's dt.
    pub dt_base: f64,
    /// Tangent wave-speed factor of the law at the applied strain (1 for small strain).
    pub stiffening: f64,
    /// The wave limit's denominator before stiffening: Δt ≤ h/wave_factor, wave_factor = √5 for
    /// the lumped Q1 mass (√5.5 for P1), √5·√(1 + 8α/9) with `mass_mix` α. The adaptive step divides it by the
    /// current stiffening.
    pub wave_factor: f64,
}

/// Solves L_y · e(diag(0, ε₀)) = (W/Γ0) · Γ0 for ε₀ by bisection (e is increasing in ε₀ for every law).
pub fn solve_eps0(kind: MaterialKind, w_over_gamma0: f64, e_c: f64, ly: f64) -> Option<f64> {
    let target = w_over_gamma0 * crate::model::phasefield::gamma0(e_c) / ly;
    let f = |eps: f64| kind.energy(Mat2::new(0.0, 0.0, 0.0, eps)) - target;
    let (mut a, mut b) = (0.0, 0.6);
    if f(b) < 0.0 {
        return None;
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(m) < 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    Some(0.5 * (a + b))
}

impl Setup {
    pub fn new(scene: &Scene) -> Result<Setup, SceneError> {
        let eps0 = solve_eps0(scene.material, scene.w_over_gamma0, scene.e_c, scene.ly)
            .ok_or_else(|| {
                crate::model::error::range_error(
                    "w_over_gamma0",
                    scene.w_over_gamma0,
                    format!(
                        "a loading reachable with strain below 60% in ly = {}",
                        scene.ly
                    ),
                )
            })?;
        let nx = (scene.lx / scene.h).round() as usize + 1;
        let rows = scene.graded_rows();
        let (ny, h_min) = match &rows {
            None => ((scene.ly / scene.h).round() as usize + 1, scene.h),
            Some(y) => (
                y.len(),
                crate::model::grading::spacings(scene.h, y)
                    .into_iter()
                    .fold(scene.h, f64::min),
            ),
        };
        let kappa = 2.0 * scene.e_c;
        let chi = 1.0 / (2.0 * scene.e_c * scene.beta);
        let h0 = Mat2::new(0.0, 0.0, 0.0, eps0);
        let stiffening = crate::with_material!(scene.law(), |m| {
            crate::model::material::Material::stiffening(&m, h0)
        })
        .max(1.0)
        .sqrt();
        // Q1 cells, 2×2 quadrature, lumped mass: ω_max ≤ 2√(c_d² + c_s²)/h with c_d = 2, c_s = 1
        // (P1: its own bound, [`crate::model::discretisation::Element::omega2_bound`]). A mass mixed towards the
        // consistent one lightens the checkerboard by 1 + 8α/9.
        let wave_factor = (0.25 * scene.element.omega2_bound()).sqrt()
            * (1.0 + 8.0 * scene.mass_mix / 9.0).sqrt();
        // A cell h × dy has ω² ∝ 1/h² + 1/dy², below the square's of side min(h, dy).
        let dt_limit = h_min / (wave_factor * stiffening);
        let dt = match scene.dt {
            Dt::Auto(_) => scene.dt_factor * dt_limit,
            Dt::Fixed(dt) => {
                if dt > dt_limit {
                    return Err(crate::model::error::range_error(
                        "dt",
                        dt,
                        format!("dt ≤ {dt_limit:.5} (the wave stability limit h/({wave_factor:.4}·{stiffening:.3}) for h = {h_min})"),
                    ));
                }
                dt
            }
        };
        let dt_base = match scene.dt {
            Dt::Auto(_) => scene.dt_factor * h_min / wave_factor,
            Dt::Fixed(dt) => dt,
        };
        let dt_phi_max = 0.9 * 2.0 / scene.element.laplacian_bound() * h_min * h_min * scene.beta;
        let n_sub = if scene.freeze_phi {
            1
        } else {
            scene.phi_scheme.updates(dt / dt_phi_max)
        };
        Ok(Setup {
            eps0,
            gamma0: scene.gamma0(),
            nx,
            ny,
            rows,
            h_min,
            kappa,
            chi,
            dt,
            dt_limit,
            n_sub,
            dt_phi_max,
            dt_base,
            stiffening,
            wave_factor,
        })
    }

    pub fn cells(&self) -> usize {
        (self.nx - 1) * (self.ny - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eps0_reproduces_w() {
        for kind in MaterialKind::ALL {
            let e = solve_eps0(kind, 2.5, 0.1, 40.0).unwrap();
            let w = 40.0 * kind.energy(Mat2::new(0.0, 0.0, 0.0, e));
            assert!(
                (w / crate::model::phasefield::gamma0(0.1) - 2.5).abs() < 1e-9,
                "{kind}"
            );
        }
    }
}
