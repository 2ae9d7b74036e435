//! The scene's choice of discretisation: the element, what the grips hold, the quadrature and the
//! φ equation's time integrator.

use serde::{Deserialize, Serialize};

/// The finite element on the node grid (the scene's `element`).
///
/// P1 runs through the same cell kernel: a triangle with its right angle at corner q has the
/// gradient Q1's kernel gives at "Gauss point" q when the 1D weights are (n0, n1) = (0, 1) (∂ₓ
/// along the cell edge through q, ∂ᵧ along the other), so P1 is Q1's four points with those
/// weights, the two triangles of the cell's diagonal weighted h²/2 each and the other two 0, and
/// values at the triangle's centroid (⅓ of each of its corners) instead of Q1's tensor weights.
/// The inactive points cost as much as active ones (P1 takes about Q1's time per step, for half
/// the points): this is a check, not a fast path. Left as Q1's on P1: the lumped node areas A_a of the φ
/// update and the mass floor on the left and right edge columns (P1's alternate 4/3 and 2/3 of
/// Q1's h²/2 there), and the band-energy and ℓ observers ([`crate::numerics::grid`]'s Q1 geometry).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Element {
    #[default]
    Q1,
    /// Diagonal / (corners 0–3; the triangles at corners 1 and 2) in even cell rows, \ (1–2;
    /// triangles at 0 and 3) in odd ones: mirror-symmetric about every node row, and unchanged by
    /// the treadmill's shift of whole columns.
    P1Alternating,
}

impl Element {
    pub fn is_q1(&self) -> bool {
        *self == Element::Q1
    }
    /// The bound on ω_max² h² of linear elasticity (c_s = 1, c_d = 2) with the lumped mass: Q1's
    /// 4(c_d² + c_s²) = 20 (its exact value is 16); P1-alternating's is 21.71 (power iteration
    /// on a periodic 8 × 8 patch), bounded by 22.
    pub fn omega2_bound(&self) -> f64 {
        match self {
            Element::Q1 => 20.0,
            Element::P1Alternating => 22.0,
        }
    }
    /// The largest eigenvalue of the lumped Laplacian, times h²: Q1's 9-point one 4, P1's
    /// 5-point one 8.
    pub fn laplacian_bound(&self) -> f64 {
        match self {
            Element::Q1 => 4.0,
            Element::P1Alternating => 8.0,
        }
    }
}

/// What the top and bottom edges hold besides u_y = ±ε₀L_y/2 (SPEC §4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Grips {
    /// Zero shear traction (SPEC §4 as written): u_x is free on the grips, and the strip holds
    /// only ≈ 3/4 of W (docs/validation.md).
    Sliding,
    /// u_x = 0 on the grips too: fixed grips, under which the pre-strained state
    /// u = (0, ε₀y) is in equilibrium with the traction-free left edge, so that W = L_y·e(H₀) is
    /// the energy a crack finds per unit advance (docs/validation.md). The default.
    #[default]
    Clamped,
}

/// How a cell's energy is integrated (the scene's `quadrature`).
///
/// `Gauss`: the 2×2 Gauss points in every cell. `Expanded` **\[ours\]**: in the quiet cells (φ = 1
/// at all four corners) of a law that has the expansion ([`crate::model::material::Material::EXPANDED`]: neo-Hookean),
/// the same 2×2 Gauss sum written about the cell's centre, one evaluation of the law per cell
/// instead of four (the stepper's expanded kernel). Over a Q1 cell J is affine, J_q = J₀ + X_q J_x +
/// Y_q J_y, and ½|F|² is quadratic, so the sum over a cell h × dy is
/// h·dy[e(F₀) + ½(a_x² + a_y²)|d̂|² + ¼f″(J₀)σ²] up to the terms of fourth order in the variation
/// of J across the cell, at most f⁗(J₀)σ⁴/16 per area, with σ² = a_x²J_x² + a_y²J_y² its variance
/// over the points (a_x = h/2√3, a_y = dy/2√3, f = J⁻², d̂ = ∂²u/∂x∂y); graded rows' stretched
/// cells take it as square ones do. A block takes it only where σ² ≤
/// [`crate::numerics::stepper::EXPANSION_TAU`] in every lane and J₀ is far enough above NH's
/// `J_EXT` ((J₀ − J_EXT)² ≥ 2σ²); the other blocks, and blocks whose D_q is stored,
/// take the Gauss points. On measuring steps the expanded cells measure the expanded energy
/// and the least J of their points. The far field passes; cells near the tip, whose J varies
/// faster, mostly do not.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Quadrature {
    #[default]
    Gauss,
    Expanded,
}

impl Quadrature {
    pub fn is_gauss(&self) -> bool {
        *self == Quadrature::Gauss
    }
}

/// How φ is integrated over a step (the scene's `phi_scheme`). The diffusion limit
/// Δt_φ,max ∝ h² lies below the wave step Δt ∝ h, so φ takes several explicit updates a step.
/// "euler": n = ⌈Δt/Δt_φ,max⌉ forward-Euler sub-steps of Δt/n. "rkl1": the first-order
/// Runge–Kutta–Legendre super-step (Meyer, Balsara & Aslam, J. Comput. Phys. 257, 594 (2014)):
/// the fewest s stages with s(s + 1)/2 ≥ Δt/Δt_φ,max, Y_j = Y_{j−1} + h_j L(Y_{j−1}) +
/// ((j − 1)/j)(Y_{j−1} − Y_{j−2}), h_j = (2j − 1)/j · 2Δt/(s(s + 1)), whose stability interval
/// grows as s², so the updates per step grow as √(Δt/Δt_φ,max) instead of linearly. Both are
/// first order in Δt; each stage keeps the implicit reaction weight, the clamp to [0, 1] and
/// the irreversibility.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PhiScheme {
    #[default]
    Euler,
    Rkl1,
}

impl PhiScheme {
    pub fn is_euler(&self) -> bool {
        *self == PhiScheme::Euler
    }

    /// φ updates per step for Δt/Δt_φ,max = `ratio` (at least 1).
    pub fn updates(self, ratio: f64) -> usize {
        match self {
            PhiScheme::Euler => ratio.ceil().max(1.0) as usize,
            PhiScheme::Rkl1 => {
                let mut s = 1;
                while ((s * (s + 1)) as f64) < 2.0 * ratio {
                    s += 1;
                }
                s
            }
        }
    }

    /// The step h_j and the weight w_j of the previous change for update j (1-based) of `n`
    /// over Δt = `dt`: Y_j = Y_{j−1} + h_j L(Y_{j−1}) + w_j (Y_{j−1} − Y_{j−2}).
    pub fn stage(self, dt: f64, n: usize, j: usize) -> (f64, f64) {
        match self {
            PhiScheme::Euler => (dt / n as f64, 0.0),
            PhiScheme::Rkl1 => {
                let (s, j) = (n as f64, j as f64);
                let h1 = 2.0 * dt / (s * (s + 1.0));
                if j == 1.0 {
                    (h1, 0.0)
                } else {
                    ((2.0 * j - 1.0) / j * h1, (j - 1.0) / j)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::PhiScheme;

    /// The RKL1 stages of `updates(ratio)` applied to y′ = −λy over Δt = ratio (Δt_φ,max = 1):
    /// stable for every λ the explicit limit allows (λ ≤ 2), first order for small λΔt, and as
    /// few as s(s + 1)/2 ≥ ratio permits; Euler's sub-steps are ⌈ratio⌉ of Δt/n.
    #[test]
    fn rkl1_stages_are_stable_to_the_explicit_limit_and_first_order() {
        let solve = |ratio: f64, lambda: f64| {
            let s = PhiScheme::Rkl1.updates(ratio);
            let (mut prev, mut y) = (1.0, 1.0);
            for j in 1..=s {
                let (h, w) = PhiScheme::Rkl1.stage(ratio, s, j);
                let next = y - h * lambda * y + w * (y - prev);
                (prev, y) = (y, next);
            }
            y
        };
        for ratio in [1.0, 2.5, 3.0, 20.0, 21.0, 22.3, 40.0] {
            let s = PhiScheme::Rkl1.updates(ratio);
            assert!(
                s * (s + 1) >= (2.0 * ratio) as usize
                    && (s - 1) * s < (2.0 * ratio).ceil() as usize,
                "{ratio}: {s}"
            );
            assert_eq!(PhiScheme::Euler.updates(ratio), ratio.ceil() as usize);
            for k in 0..=2000 {
                let lambda = 2.0 * k as f64 / 2000.0;
                let y = solve(ratio, lambda);
                assert!(
                    y.abs() <= 1.0 + 1e-12,
                    "ratio {ratio}, λ {lambda}: |y| = {y}"
                );
            }
            for lambda in [1e-3, 2e-3] {
                let z = lambda * ratio;
                let err = (solve(ratio, lambda) - (-z).exp()).abs();
                assert!(err < 0.5 * z * z, "ratio {ratio}, λΔt {z}: error {err:e}");
            }
        }
        assert_eq!(PhiScheme::Rkl1.updates(20.0), 6);
        assert_eq!(PhiScheme::Rkl1.stage(1.0, 1, 1), (1.0, 0.0));
    }
}
