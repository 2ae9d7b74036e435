//! The expanded quadrature ([`crate::model::discretisation::Quadrature::Expanded`]): a quiet cell's
//! 2×2 Gauss sum written about its centre, one evaluation of the law per cell.

use super::element::Consts;
use crate::lanes::{M2, V};
use crate::model::material::Centre;

/// The largest variance of J over a cell's Gauss points, a²|∇J|², that [`Quadrature::Expanded`]
/// expands: the dropped fourth-order terms are then ≤ 7.5 J₀⁻⁶ τ² ≈ 10⁻¹¹ per area (NH,
/// J₀ ≈ 1), against e ≈ 0.1 in the loaded far field, and the corner forces, their derivatives,
/// are off by O(τ^{3/2}): 2.6·10⁻⁹ of them at a²S = 2.4·10⁻⁷ in
/// `tests::expanded_quadrature_is_the_gauss_sum_to_fourth_order`, so ≈ 2·10⁻⁸ at the bound.
/// With 10⁻⁴ instead, a 60 × 30 run's tip moved 1.3·10⁻³ ξ off the Gauss run's by t = 40; with
/// 10⁻⁶, 2·10⁻⁷ ξ (docs/performance.md).
pub const EXPANSION_TAU: f64 = 1e-6;

/// A cell's centre (F₀, its bilinear mode d̂ = (u₀ − u₁ − u₂ + u₃)/h², J over the cell) from
/// the corner displacements: what [`super::cell::quiet_expanded`] expands about.
#[inline(always)]
pub(super) fn centre_of(k: &Consts, ux: &[V; 4], uy: &[V; 4]) -> Centre {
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
pub(super) fn least_j(c: &Centre, a2: f64) -> V {
    let (jx, jy) = (c.jx, c.jy);
    c.j0 - a2.sqrt() * (jx.max(-jx) + jy.max(-jy))
}

/// The corner forces (x, then y; corners 0–3) of [`super::cell::quiet_expanded`] from P̂ and Q̂:
/// f_a = −h²(P̂ : ∂F₀/∂u_a + Q̂ ∂d̂/∂u_a), ∂F₀/∂u_a = (sx, sy)/2h, ∂d̂/∂u_a = γ_a/h², with
/// sx = (−, +, −, +), sy = (−, −, +, +), γ = (+, −, −, +).
#[inline(always)]
pub(super) fn expanded_forces(k: &Consts, p: &M2, qx: V, qy: V) -> [[V; 4]; 2] {
    // h/2 = (h²/2)/h, from w = h²/4.
    let hw = (2.0 * k.w) * k.ih;
    let (ax, bx) = ((p.xx + p.xy) * hw, (p.xx - p.xy) * hw);
    let (ay, by) = ((p.yx + p.yy) * hw, (p.yx - p.yy) * hw);
    [
        [ax - qx, qx - bx, bx + qx, -ax - qx],
        [ay - qy, qy - by, by + qy, -ay - qy],
    ]
}
