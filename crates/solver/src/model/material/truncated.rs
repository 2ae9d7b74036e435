//! The truncated neo-Hookean law (TNH, seed Eq. 2 taken in the stretch) and how it reads
//! inverted cells ([`TnhInversion`]).

use super::{linear_energy, Material};
use crate::lanes::{M2, V};
use crate::tensor::Mat2;
use serde::{Deserialize, Serialize};

/// `truncated-neo-hookean`: NH expanded to fourth order (seed Eq. 2), with the expansion taken in
/// the stretch X = U − I (U = √(FᵀF), the right stretch tensor) instead of in H **\[ours\]**:
/// e/μ = tr X² + tr²X − ½a³ − (3/2)a s − (1/8)a⁴ + (9/4)a² s + (3/8)s², a = tr X, s = tr X².
///
/// Why not in H, as the seed writes it ([`TruncatedNeoHookean::seed_energy`]): the polynomial in
/// H is not frame-indifferent. A rigid rotation R(θ) − I costs e < 0 (−0.0027 at θ = 0.3, −0.050
/// at 0.5, falling as −θ⁶ and faster) with H:P < 0, so the Supplemental Material's regulariser
/// (P_le wherever H:P < 0) acts in every rotated cell and applies P_le(R − I) = −6(1 − cos θ)I,
/// a pressure on a rigidly turned body. The crack's opening flanks turn through tenths of a
/// radian at a fast tip; there the switch between the two stresses, which is not the gradient of
/// any energy, did work until the run blew up (W/Γ0 ≥ 2.5, docs/validation.md "TNH").
///
/// In X the law is exact to the same order: NH is frame-indifferent, e_NH(F) = e_NH(I + X), so
/// this polynomial is NH's fourth-order Taylor expansion too, and it differs from Eq. 2 only at
/// O(|H|⁵), where both differ from NH. Rotations cost nothing, and on the physical range X ≥ −I
/// the energy is bounded below, vanishes only at X = 0 and does not decrease along any ray
/// (X:∂e/∂X ≥ 0): the regulariser's condition holds everywhere, so it never acts and is not
/// applied (tests check both). As X is a function of the invariants, tr U = √(tr C + 2|J|) and
/// tr X² = tr C − 2 tr U + 2: no eigen-decomposition is needed.
///
/// An inverted cell (J < 0), which broken cells reach, is read as [`TnhInversion`] says (the
/// scene's `tnh_inversion`): by default its smaller principal stretch is negative, so the
/// polynomial runs on smoothly through J = 0 and inverting a cell costs ever more energy, as
/// NH's continuation below `J_EXT` makes it do. "mirror" counts it as its mirror image (|J|), so
/// a cell pushed past J = 0 relaxes towards the mirror of the rest state at no cost.
///
/// The law is not strongly elliptic in strong compression, with or without the mirror: a shear
/// wave's stiffness turns negative below J ≈ 0.5 (λ₂ < 0.495 at λ₁ = 1, λ < 0.705 biaxially),
/// where NH's J⁻² keeps it positive. The lost mode is isochoric, so no barrier in J mends it.
/// Intact material of a running crack stays far above it (tests in `tests/solver/laws.rs`).
#[derive(Clone, Copy, Debug, Default)]
pub struct TruncatedNeoHookean {
    /// Whether an inverted cell counts as its mirror image (`TnhInversion::Mirror`).
    mirror: bool,
}

/// How TNH reads an inverted cell (J = det F < 0): the scene's `tnh_inversion`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TnhInversion {
    /// The smaller principal stretch is negative (tr U = √(tr C + 2J)): the polynomial is smooth
    /// through J = 0 and an inverted cell's energy grows as it inverts further.
    #[default]
    Signed,
    /// The cell counts as its mirror image (tr U = √(tr C + 2|J|)): J = 0 is a ridge of finite
    /// height (6.5μ in uniaxial strain), and the inverted side falls to the mirror of the rest
    /// state, F = diag(1, −1), at zero energy. What pfrac ≤ 0.5.0 ran.
    Mirror,
}

impl TnhInversion {
    /// The name a scene file gives it.
    pub fn name(self) -> &'static str {
        match self {
            TnhInversion::Signed => "signed",
            TnhInversion::Mirror => "mirror",
        }
    }
}

impl TruncatedNeoHookean {
    /// The floor of tr U in the stress's division (see [`Material::energy_stress`]).
    const U_FLOOR: f64 = 1e-8;
    /// The law reading inverted cells as `inversion` says.
    pub fn with_inversion(inversion: TnhInversion) -> Self {
        TruncatedNeoHookean {
            mirror: inversion == TnhInversion::Mirror,
        }
    }
    /// J, or |J| where inverted cells count as their mirror image.
    #[inline]
    fn read_j(&self, j: f64) -> f64 {
        if self.mirror && j < 0.0 {
            -j
        } else {
            j
        }
    }
    /// Eq. 2 as the seed writes it, in H: what the law would be without the stretch (tests
    /// compare the two).
    pub fn seed_energy(h: Mat2) -> f64 {
        let a = h.trace();
        let s = h.matmul(h).trace();
        let a2 = a * a;
        linear_energy(h) - 0.5 * a2 * a - 1.5 * a * s - 0.125 * a2 * a2
            + 2.25 * a2 * s
            + 0.375 * s * s
    }
    /// F, ∂J̃/∂J (J̃ the J read, [`TruncatedNeoHookean::read_j`]), tr U, a = tr X and s = tr X².
    /// tr C + 2J̃ = (σ₁ ± σ₂)² ≥ 0 (σ the singular values); it is floored at 0 against rounding.
    #[inline]
    fn stretch(&self, h: Mat2) -> (Mat2, f64, f64, f64, f64) {
        let f = h + Mat2::IDENTITY;
        let j = f.det();
        let i1 = f.ddot(f);
        let aj = self.read_j(j);
        let sg = if aj == j { 1.0 } else { -1.0 };
        let u = (i1 + 2.0 * aj).max(0.0).sqrt();
        (f, sg, u, u - 2.0, i1 - 2.0 * u + 2.0)
    }
    /// The polynomial ψ(a, s) and its partial derivatives ψ_a, ψ_s.
    #[inline]
    fn psi(a: f64, s: f64) -> (f64, f64, f64) {
        let a2 = a * a;
        let e =
            s + a2 - 0.5 * a2 * a - 1.5 * a * s - 0.125 * a2 * a2 + 2.25 * a2 * s + 0.375 * s * s;
        let pa = 2.0 * a - 1.5 * a2 - 1.5 * s - 0.5 * a2 * a + 4.5 * a * s;
        let ps = 1.0 - 1.5 * a + 2.25 * a2 + 0.75 * s;
        (e, pa, ps)
    }
}

impl Material for TruncatedNeoHookean {
    const NAME: &'static str = "truncated-neo-hookean";
    #[inline]
    fn energy(&self, h: Mat2) -> f64 {
        let (_, _, _, a, s) = self.stretch(h);
        Self::psi(a, s).0
    }
    #[inline]
    fn stress(&self, h: Mat2) -> Mat2 {
        self.energy_stress(h).1
    }
    /// ∂a/∂F = ∂tr U/∂F = (F + sgn J cof F)/tr U and ∂s/∂F = 2F − 2∂a/∂F, so
    /// P = 2ψ_s F + (ψ_a − 2ψ_s)(F + sgn J cof F)/tr U. |F + sgn J cof F|² = 2 tr² U, so P
    /// stays bounded where tr U → 0 (F = 0, or a signed inverted cell with σ₁ = σ₂); tr U is
    /// floored at `U_FLOOR` there against rounding.
    #[inline]
    fn energy_stress(&self, h: Mat2) -> (f64, Mat2) {
        let (f, sg, u, a, s) = self.stretch(h);
        let (e, pa, ps) = Self::psi(a, s);
        let c = (pa - 2.0 * ps) / u.max(Self::U_FLOOR);
        (e, f * (2.0 * ps) + (f + f.cofactor() * sg) * c)
    }
    /// The tangent's largest |eigenvalue| over 6, its value at H = 0. The law is an isotropic
    /// function Ψ(x₁, x₂) of the principal stretches λᵢ = 1 + xᵢ, so its tangent's eigenvalues are
    /// those of ∂²Ψ/∂xᵢ∂xⱼ and the two of the rotation modes, (Ψ₁ − Ψ₂)/(λ₁ − λ₂) = 2ψ_s and
    /// (Ψ₁ + Ψ₂)/(λ₁ + λ₂) = (2ψ_a + 2aψ_s)/tr U (λ₁λ₂ = |J|, (λ₁ − λ₂)² = tr C − 2|J|). Exact,
    /// not an estimate; tr U is floored at 10⁻³ (a cell crushed to a point) to keep it finite.
    #[inline]
    fn stiffening(&self, h: Mat2) -> f64 {
        let (f, _, u, a, s) = self.stretch(h);
        let i1 = f.ddot(f);
        let aj = self.read_j(f.det());
        let d = (i1 - 2.0 * aj).max(0.0).sqrt();
        let x1 = 0.5 * (u + d) - 1.0;
        let x2 = 0.5 * (u - d) - 1.0;
        let (_, pa, ps) = Self::psi(a, s);
        let paa = 2.0 - 3.0 * a - 1.5 * a * a + 4.5 * s;
        let pas = -1.5 + 4.5 * a;
        let k11 = paa + 4.0 * x1 * pas + 3.0 * x1 * x1 + 2.0 * ps;
        let k22 = paa + 4.0 * x2 * pas + 3.0 * x2 * x2 + 2.0 * ps;
        let k12 = paa + 2.0 * a * pas + 3.0 * x1 * x2;
        let m = 0.5 * (k11 + k22);
        let hd = 0.5 * (k11 - k22);
        let abs = |x: f64| if x >= 0.0 { x } else { -x }; // as on lanes, to the bit
        let block = abs(m) + (hd * hd + k12 * k12).sqrt();
        let twist = abs(2.0 * ps);
        let flip = abs((2.0 * pa + 2.0 * a * ps) / u.max(1e-3));
        block.max(twist).max(flip) / 6.0
    }
    #[inline(always)]
    fn energy_stress_lanes(&self, h: M2) -> (V, M2) {
        let (f, sg, u, a, s) = self.stretch_lanes(h);
        let (e, pa, ps) = Self::psi_lanes(a, s);
        let c = (pa - 2.0 * ps) / u.max(V::splat(Self::U_FLOOR));
        let fc = f + f.cofactor().scale(sg);
        (e, f.scale(2.0 * ps) + fc.scale(c))
    }
    #[inline(always)]
    fn stiffening_lanes(&self, h: M2) -> V {
        let (f, _, u, a, s) = self.stretch_lanes(h);
        let i1 = f.ddot(f);
        let aj = self.read_j_lanes(f.det());
        let d = (i1 - 2.0 * aj).max(V::ZERO).sqrt();
        let x1 = 0.5 * (u + d) - 1.0;
        let x2 = 0.5 * (u - d) - 1.0;
        let (_, pa, ps) = Self::psi_lanes(a, s);
        let paa = 2.0 - 3.0 * a - 1.5 * a * a + 4.5 * s;
        let pas = -1.5 + 4.5 * a;
        let k11 = paa + 4.0 * x1 * pas + 3.0 * x1 * x1 + 2.0 * ps;
        let k22 = paa + 4.0 * x2 * pas + 3.0 * x2 * x2 + 2.0 * ps;
        let k12 = paa + 2.0 * a * pas + 3.0 * x1 * x2;
        let m = 0.5 * (k11 + k22);
        let hd = 0.5 * (k11 - k22);
        let block = abs(m) + (hd * hd + k12 * k12).sqrt();
        let twist = abs(2.0 * ps);
        let flip = abs((2.0 * pa + 2.0 * a * ps) / u.max(V::splat(1e-3)));
        block.max(twist).max(flip) / 6.0
    }
}

/// |x| on lanes, as a select (the sign of −0 aside, what f64::abs gives).
#[inline(always)]
fn abs(x: V) -> V {
    x.ge(V::ZERO).select(x, -x)
}

// The lane forms below repeat the scalar ones expression for expression, on purpose: the scalar
// law runs in `Setup::new` and the observers, before and outside the stepper's ISA check, where
// lane code would be compiled as out-of-line AVX calls (`.ci/lane-calls.sh` refuses them). The
// test `lane_laws_give_the_bits_of_the_scalar_laws` keeps the two forms bit for bit equal.
impl TruncatedNeoHookean {
    /// [`TruncatedNeoHookean::read_j`] on lanes.
    #[inline(always)]
    fn read_j_lanes(&self, j: V) -> V {
        if self.mirror {
            j.ge(V::ZERO).select(j, -j)
        } else {
            j
        }
    }
    /// [`TruncatedNeoHookean::stretch`] on lanes.
    #[inline(always)]
    fn stretch_lanes(&self, h: M2) -> (M2, V, V, V, V) {
        let f = h.plus_identity();
        let j = f.det();
        let i1 = f.ddot(f);
        let aj = self.read_j_lanes(j);
        let sg = aj.eq(j).select(V::splat(1.0), V::splat(-1.0));
        let u = (i1 + 2.0 * aj).max(V::ZERO).sqrt();
        (f, sg, u, u - 2.0, i1 - 2.0 * u + 2.0)
    }
    /// [`TruncatedNeoHookean::psi`] on lanes.
    #[inline(always)]
    fn psi_lanes(a: V, s: V) -> (V, V, V) {
        let a2 = a * a;
        let e =
            s + a2 - 0.5 * a2 * a - 1.5 * a * s - 0.125 * a2 * a2 + 2.25 * a2 * s + 0.375 * s * s;
        let pa = 2.0 * a - 1.5 * a2 - 1.5 * s - 0.5 * a2 * a + 4.5 * a * s;
        let ps = 1.0 - 1.5 * a + 2.25 * a2 + 0.75 * s;
        (e, pa, ps)
    }
}
