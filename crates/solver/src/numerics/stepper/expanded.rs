//! The expanded quadrature ([`crate::model::discretisation::Quadrature::Expanded`]): a quiet cell's
//! 2×2 Gauss sum written about its centre, one evaluation of the law per cell, square or stretched.

use super::element::{Consts, RowGeom};
use crate::lanes::{M2, V};
use crate::model::material::{Centre, Spread};

/// The largest variance of J over a cell's Gauss points, a_x²J_x² + a_y²J_y², that
/// [`crate::model::discretisation::Quadrature::Expanded`] expands: the dropped fourth-order terms are then ≤ 7.5 J₀⁻⁶ τ² ≈
/// 10⁻¹¹ per area (NH, J₀ ≈ 1), against e ≈ 0.1 in the loaded far field, and the corner forces,
/// their derivatives, are off by O(τ^{3/2}): 2.6·10⁻⁹ of them at a²S = 2.4·10⁻⁷ in
/// `tests::expanded_quadrature_is_the_gauss_sum_to_fourth_order`, so ≈ 2·10⁻⁸ at the bound.
/// With 10⁻⁴ instead, a 60 × 30 run's tip moved 1.3·10⁻³ ξ off the Gauss run's by t = 40; with
/// 10⁻⁶, 2·10⁻⁷ ξ (docs/performance.md).
pub const EXPANSION_TAU: f64 = 1e-6;

/// A cell's centre (F₀, its bilinear mode d̂ = (u₀ − u₁ − u₂ + u₃)/(h·dy), J over the cell) from
/// the corner displacements: what [`super::cell::quiet_expanded`] expands about. `SQUARE`: dy = h
/// in every lane of `geo` (the square cell's expressions, [`Spread`]).
#[inline(always)]
pub(super) fn centre_of<const SQUARE: bool>(
    k: &Consts,
    geo: &RowGeom,
    ux: &[V; 4],
    uy: &[V; 4],
) -> Centre {
    let hh = 0.5 * k.ih;
    // ∂/∂y and the mixed derivative's scale: 1/2h and 1/h² on a square.
    let (hy, ixy) = if SQUARE {
        (V::splat(hh), V::splat(k.ih * k.ih))
    } else {
        (0.5 * geo.iy, geo.iy * k.ih)
    };
    let bx = ((ux[1] - ux[0]) + (ux[3] - ux[2])) * hh;
    let cx = ((ux[2] - ux[0]) + (ux[3] - ux[1])) * hy;
    let by = ((uy[1] - uy[0]) + (uy[3] - uy[2])) * hh;
    let cy = ((uy[2] - uy[0]) + (uy[3] - uy[1])) * hy;
    let dx = ((ux[0] - ux[1]) - (ux[2] - ux[3])) * ixy;
    let dy = ((uy[0] - uy[1]) - (uy[2] - uy[3])) * ixy;
    Centre::new(M2::new(bx + 1.0, cx, by, cy + 1.0), dx, dy)
}

/// Where the Gauss points of cell rows `geo` sit: a_x² = h²/12 = w/3 of the square cell, and
/// a_y² = dy²/12 = (4/3)(w_r/h)² from the rows' weight w_r = h·dy/4 (a_x² again on a square).
#[inline(always)]
pub(super) fn spread_of<const SQUARE: bool>(k: &Consts, geo: &RowGeom) -> Spread {
    let ax2 = k.w / 3.0;
    let ay2 = if SQUARE {
        V::splat(ax2)
    } else {
        let dyh = geo.w * k.ih;
        (dyh * dyh) * (4.0 / 3.0)
    };
    Spread { ax2, ay2 }
}

/// The least J of a cell's four Gauss points: J is affine over the cell, so J₀ − a_x|J_x| −
/// a_y|J_y|.
#[inline(always)]
pub(super) fn least_j<const SQUARE: bool>(c: &Centre, a: &Spread) -> V {
    let (jx, jy) = (c.jx, c.jy);
    if SQUARE {
        c.j0 - a.ax2.sqrt() * (jx.max(-jx) + jy.max(-jy))
    } else {
        c.j0 - (a.ax2.sqrt() * jx.max(-jx) + a.ay2.sqrt() * jy.max(-jy))
    }
}

/// The corner forces (x, then y; corners 0–3) of [`super::cell::quiet_expanded`] from P̂ and Q̂:
/// f_a = −A(P̂ : ∂F₀/∂u_a + Q̂ ∂d̂/∂u_a) over the cell's area A = h·dy, ∂F₀/∂u_a = (sx/2h,
/// sy/2dy), ∂d̂/∂u_a = γ_a/(h·dy), with sx = (−, +, −, +), sy = (−, −, +, +), γ = (+, −, −, +):
/// so the x-column of P̂ weighs dy/2, the y-column h/2.
#[inline(always)]
pub(super) fn expanded_forces<const SQUARE: bool>(
    k: &Consts,
    geo: &RowGeom,
    p: &M2,
    qx: V,
    qy: V,
) -> [[V; 4]; 2] {
    let (ax, bx, ay, by) = if SQUARE {
        // h/2 = (h²/2)/h, from w = h²/4.
        let hw = (2.0 * k.w) * k.ih;
        (
            (p.xx + p.xy) * hw,
            (p.xx - p.xy) * hw,
            (p.yx + p.yy) * hw,
            (p.yx - p.yy) * hw,
        )
    } else {
        // dy/2 = 2w_r/h and h/2 = 2w_r/dy.
        let (wx, wy) = ((2.0 * geo.w) * k.ih, (2.0 * geo.w) * geo.iy);
        let (sx, sy) = (p.xx * wx, p.yx * wx);
        let (tx, ty) = (p.xy * wy, p.yy * wy);
        (sx + tx, sx - tx, sy + ty, sy - ty)
    };
    [
        [ax - qx, qx - bx, bx + qx, -ax - qx],
        [ay - qy, qy - by, by + qy, -ay - qy],
    ]
}
