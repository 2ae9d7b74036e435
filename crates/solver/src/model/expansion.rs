//! What a law's expanded quadrature ([`crate::model::material::Material::expanded_lanes`]) is
//! given about a Q1 cell (its centre and where its Gauss points sit) and what it gives back.

use crate::lanes::{Mask, M2, V};

/// A Q1 cell about its centre, on lanes: F₀ = F there, the bilinear mode d̂ = ∂²u/∂x∂y (x and
/// y parts), and J over the cell, which is affine there: J = J₀ + X J_x + Y J_y (X, Y from the
/// centre), J_x = cof F₀ : ∂F/∂X = F_xx d̂_y − F_yx d̂_x, J_y = F_yy d̂_x − F_xy d̂_y.
#[derive(Clone, Copy)]
pub struct Centre {
    pub f0: M2,
    pub dx: V,
    pub dy: V,
    pub j0: V,
    pub jx: V,
    pub jy: V,
}

impl Centre {
    #[inline(always)]
    pub fn new(f0: M2, dx: V, dy: V) -> Centre {
        Centre {
            f0,
            dx,
            dy,
            j0: f0.det(),
            jx: f0.xx * dy - f0.yx * dx,
            jy: f0.yy * dx - f0.xy * dy,
        }
    }
}

/// Where a Q1 cell's 2×2 Gauss points sit about its centre, X = ±a_x and Y = ±a_y: a_x² = h²/12
/// along the uniform columns and a_y² = dy²/12 per lane (the rows may be graded). `expanded_lanes`
/// takes `SQUARE` when dy = h in every lane: it then reads a_x² alone and keeps the square cell's
/// expressions, so a uniform grid's bits do not depend on the rectangle's.
#[derive(Clone, Copy)]
pub struct Spread {
    pub ax2: f64,
    pub ay2: V,
}

/// What [`crate::model::material::Material::expanded_lanes`] gives for a cell: P̂ = ∂Ẽ/∂F₀,
/// Q̂ = ∂Ẽ/∂d̂ (x, y), the energy per area Ẽ, the stiffening, and the lanes where the expansion
/// holds.
#[derive(Clone, Copy)]
pub struct Expanded {
    pub p: M2,
    pub qx: V,
    pub qy: V,
    pub energy: V,
    pub stiff: V,
    pub ok: Mask,
}
