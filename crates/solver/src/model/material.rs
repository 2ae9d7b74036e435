//! The constitutive laws: strain energy e(H), first Piola–Kirchhoff stress P = ∂e/∂H, and the split
//! e = e_le + e_nl into the shared linear part and the nonlinear rest (SPEC §3).
//!
//! Units: energy densities in μ (so μ = 1 here) and Lamé λ̃ = 2μ for every law. A law is a small
//! `Copy` value with `#[inline]` pointwise functions; the stepping loop is generic over [`Material`],
//! so each law gets its own machine code. [`MaterialKind`] is the stable runtime name, turned into a
//! type in exactly one place ([`with_material!`](crate::with_material)).

use crate::lanes::{self, Mask, M2, V};
pub use crate::model::expansion::{Centre, Expanded, Spread};
use crate::tensor::Mat2;
use serde::{Deserialize, Serialize};
use std::fmt;
pub use truncated::{TnhInversion, TruncatedNeoHookean};

mod truncated;

/// The linear part shared by every law: e_le = μ[tr(ε²) + (tr ε)²], ε = ½(H + Hᵀ) (Lamé λ̃ = 2μ).
#[inline]
pub fn linear_energy(h: Mat2) -> f64 {
    let e = h.symmetric_part();
    let t = e.trace();
    e.ddot(e) + t * t
}

/// P_le = ∂e_le/∂H = 2ε + 2 tr(ε) I.
#[inline]
pub fn linear_stress(h: Mat2) -> Mat2 {
    let e = h.symmetric_part();
    let t = e.trace();
    Mat2::new(2.0 * (e.xx + t), 2.0 * e.xy, 2.0 * e.yx, 2.0 * (e.yy + t))
}

/// A constitutive law. Implementors are tiny `Copy` values; all functions are pointwise.
pub trait Material: Copy + Send + Sync + 'static {
    /// The stable kebab-case name, as written in scene files and the store.
    const NAME: &'static str;
    /// True when the law has no nonlinear part (ℓ = 0 and the r-field is skipped).
    const IS_LINEAR: bool = false;
    /// Strain energy density e(H), in μ.
    fn energy(&self, h: Mat2) -> f64;
    /// First Piola–Kirchhoff stress P(H) = ∂e/∂H (TNH: regularised, see its docs).
    fn stress(&self, h: Mat2) -> Mat2;
    /// Energy and stress together; laws override it where the two share work.
    #[inline]
    fn energy_stress(&self, h: Mat2) -> (f64, Mat2) {
        (self.energy(h), self.stress(h))
    }
    /// A cheap upper estimate of the largest tangent modulus at H relative to the one at H = 0.
    /// Its square root is the factor by which the fastest wave outruns c_d, so the stable time
    /// step shrinks by that factor (the adaptive step of SPEC §5 uses it).
    #[inline]
    fn stiffening(&self, _h: Mat2) -> f64 {
        1.0
    }
    /// [`Material::energy_stress`] on four lanes (`LANES`) at once, for the stepping loop. Laws override it
    /// with the same expressions on lanes (bit-identical to the scalar ones); the default calls the
    /// scalar law lane by lane.
    #[inline(always)]
    fn energy_stress_lanes(&self, h: M2) -> (V, M2) {
        let mut e = [0.0; lanes::LANES];
        let p = M2::from_lanes(|l| {
            let (el, pl) = self.energy_stress(h.lane(l));
            e[l] = el;
            pl
        });
        (V::from_array(e), p)
    }
    /// [`Material::stiffening`] on four lanes (`LANES`).
    #[inline(always)]
    fn stiffening_lanes(&self, h: M2) -> V {
        V::from_array(std::array::from_fn(|l| self.stiffening(h.lane(l))))
    }
    /// Whether the law has [`Material::expanded_lanes`], the expanded quadrature of quiet cells
    /// ([`crate::model::discretisation::Quadrature::Expanded`]).
    const EXPANDED: bool = false;
    /// The expanded quadrature of an intact cell about its centre `c` (its Gauss points at `a`,
    /// τ the bound on the variance of J over them, a_x²J_x² + a_y²J_y²): the stress P̂ = ∂Ẽ/∂F₀
    /// and Q̂ = ∂Ẽ/∂d̂ of the cell's 2×2 Gauss energy per area Ẽ, Ẽ itself, the stiffening at F₀
    /// ([`Material::stiffening`] there), and the lanes where the expansion holds. `SQUARE`: see
    /// [`Spread`]. Asked only of laws with `EXPANDED`.
    #[inline(always)]
    fn expanded_lanes<const SQUARE: bool>(&self, _c: &Centre, _a: Spread, _tau: f64) -> Expanded {
        unreachable!("{} has no expanded quadrature", Self::NAME)
    }
    /// The nonlinear part of the energy, e_nl = e − e_le.
    #[inline]
    fn energy_nonlinear(&self, h: Mat2) -> f64 {
        self.energy(h) - linear_energy(h)
    }
    /// The paper's nonlinearity measure r = ‖∂e_nl/∂H‖ / ‖∂e_le/∂H‖ (0 where P_le = 0).
    #[inline]
    fn nonlinearity(&self, h: Mat2) -> f64 {
        let ple = linear_stress(h);
        let d = ple.norm();
        if d == 0.0 {
            0.0
        } else {
            (self.stress(h) - ple).norm() / d
        }
    }
}

/// `linear`: small-strain isotropic elasticity, e = e_le.
#[derive(Clone, Copy, Debug, Default)]
pub struct Linear;

impl Material for Linear {
    const NAME: &'static str = "linear";
    const IS_LINEAR: bool = true;
    #[inline]
    fn energy(&self, h: Mat2) -> f64 {
        linear_energy(h)
    }
    #[inline]
    fn stress(&self, h: Mat2) -> Mat2 {
        linear_stress(h)
    }
    #[inline(always)]
    fn energy_stress_lanes(&self, h: M2) -> (V, M2) {
        (lanes::linear_energy(h), lanes::linear_stress(h))
    }
    #[inline(always)]
    fn stiffening_lanes(&self, _h: M2) -> V {
        V::splat(1.0)
    }
}

/// `neo-hookean`: e = ½μ[tr(FᵀF) + J⁻² − 3], P = μ(F − J⁻² F⁻ᵀ) (paper, after Knowles).
///
/// Below J = `J_EXT` the J⁻² term is continued by its tangent line, a C¹ safety net that keeps a
/// collapsing broken cell finite instead of exploding (SPEC §9). The line keeps the law's tangent
/// bounded however far a cell is inverted (|∂P/∂F| ≤ 1 + ½|f′(J_EXT)| = 9): a quadratic (C²)
/// continuation grows it as 48|F|² + 48|J|, so inverted broken cells (J ≈ −2 … −15, tangents
/// 150–450× intact) are as stiff as intact ones at g ≈ 0.001–0.01 and fling their floor-mass
/// nodes (the e_c 0.2 blow-up, docs/validation.md). In intact material J
/// stays near 1 and the extension is never reached; the stepper reports J ≤ 0 as a failure where
/// the material carries stiffness.
#[derive(Clone, Copy, Debug, Default)]
pub struct NeoHookean;

impl NeoHookean {
    /// Where the J⁻² term leaves for its tangent line. A constant (no scene sets it), so the
    /// line's coefficients fold at compile time.
    pub const J_EXT: f64 = 0.5;
    /// f(J) = J⁻² and f′(J), continued below `J_EXT` by its tangent line.
    #[inline]
    fn inv_j2(&self, j: f64) -> (f64, f64) {
        if j >= Self::J_EXT {
            let ij = 1.0 / j;
            let r = ij * ij;
            (r, -2.0 * r * ij)
        } else {
            let j0 = Self::J_EXT;
            let r0 = 1.0 / (j0 * j0);
            let f1 = -2.0 * r0 / j0;
            (r0 + f1 * (j - j0), f1)
        }
    }
    /// [`Material::stiffening`] on lanes from 1/J (J clamped to `J_EXT` from below) and |F|²;
    /// `above`: J ≥ `J_EXT`, where the J⁻² term has its curvature.
    #[inline(always)]
    fn stiffening_from(ij: V, f2: V, above: Mask) -> V {
        let r = ij * ij;
        let curv = above.select(3.0 * r * r, V::ZERO);
        (1.0 + curv * f2 + r * ij) / 8.0
    }
    /// [`NeoHookean::inv_j2`] on lanes: both branches, then a select.
    #[inline(always)]
    fn inv_j2_lanes(&self, j: V) -> (V, V) {
        let ij = 1.0 / j;
        let r = ij * ij;
        let above = (r, -2.0 * r * ij);
        let j0 = Self::J_EXT;
        let r0 = 1.0 / (j0 * j0);
        let f1 = -2.0 * r0 / j0;
        let below = (r0 + f1 * (j - j0), V::splat(f1));
        let m = j.ge(V::splat(j0));
        (m.select(above.0, below.0), m.select(above.1, below.1))
    }
}

impl Material for NeoHookean {
    const NAME: &'static str = "neo-hookean";
    #[inline]
    fn energy(&self, h: Mat2) -> f64 {
        self.energy_stress(h).0
    }
    #[inline]
    fn stress(&self, h: Mat2) -> Mat2 {
        self.energy_stress(h).1
    }
    #[inline]
    fn energy_stress(&self, h: Mat2) -> (f64, Mat2) {
        let f = h + Mat2::IDENTITY;
        let j = f.det();
        let (fj, dfj) = self.inv_j2(j);
        // ∂J/∂F = cof F; so P = F + ½ f′(J) cof F  (= F − J⁻² F⁻ᵀ above J_EXT).
        let e = 0.5 * (f.ddot(f) + fj - 3.0);
        (e, f + f.cofactor() * (0.5 * dfj))
    }
    /// Hessian of ½|F|² + ½f(J) is bounded by 1 + ½f″(J)|F|² + ½|f′(J)| (∂²J/∂F² has
    /// eigenvalues ±1); at F = I this is 8. On the tangent line below `J_EXT`, f″ = 0 and
    /// f′ = f′(J_EXT).
    #[inline]
    fn stiffening(&self, h: Mat2) -> f64 {
        let f = h + Mat2::IDENTITY;
        let j = f.det();
        let ij = 1.0 / j.max(Self::J_EXT);
        let r = ij * ij;
        let curv = if j >= Self::J_EXT { 3.0 * r * r } else { 0.0 };
        (1.0 + curv * f.ddot(f) + r * ij) / 8.0
    }
    #[inline(always)]
    fn energy_stress_lanes(&self, h: M2) -> (V, M2) {
        let f = h.plus_identity();
        let j = f.det();
        let (fj, dfj) = self.inv_j2_lanes(j);
        let e = 0.5 * (f.ddot(f) + fj - 3.0);
        (e, f + f.cofactor().scale(0.5 * dfj))
    }
    const EXPANDED: bool = true;
    /// Ẽ = ½|F₀|² + ½(a_x² + a_y²)|d̂|² + ½f(J₀) + ¼f″(J₀)σ² − 3/2 (f = J⁻², σ² = a_x²J_x² +
    /// a_y²J_y², the variance of J over the points; a² S with S = J_x² + J_y² on a square): ½|F|²
    /// integrates exactly, Σ_q w |F_q|² = A(|F₀|² + (a_x² + a_y²)|d̂|²) over the cell's area A, and
    /// Σ_q w f(J_q) = A[f(J₀) + ½f″(J₀)σ²] + O(f⁗σ⁴), the odd terms cancelling at the symmetric
    /// points. Holds where every J_q stays above `J_EXT` (f smooth there), (J₀ − J_EXT)² ≥ 2σ²,
    /// and where σ² ≤ τ. The stiffening is [`Material::stiffening`]'s above `J_EXT` at F₀.
    #[inline(always)]
    fn expanded_lanes<const SQUARE: bool>(&self, c: &Centre, a: Spread, tau: f64) -> Expanded {
        let Centre {
            f0: f,
            dx,
            dy,
            j0,
            jx,
            jy,
        } = *c;
        let a2 = a.ax2;
        // σ², and S on a square (σ² = a²S there).
        let s = jx * jx + jy * jy;
        let var = if SQUARE {
            a2 * s
        } else {
            a2 * (jx * jx) + a.ay2 * (jy * jy)
        };
        let de = j0 - Self::J_EXT;
        let ok = de
            .gt(V::ZERO)
            .and((de * de).ge(2.0 * var))
            .and(var.le(V::splat(tau)));
        let ij = 1.0 / j0;
        let ij2 = ij * ij;
        let ij3 = ij2 * ij;
        let ij4 = ij2 * ij2;
        let ij5 = ij4 * ij;
        // ½f′ + ¼f‴σ², and ½f″a_x², ½f″a_y² (the same on a square).
        let (c1, tx, ty) = if SQUARE {
            let t = (3.0 * a2) * ij4;
            (-ij3 - (6.0 * a2) * (ij5 * s), t, t)
        } else {
            (
                -ij3 - 6.0 * (ij5 * var),
                (3.0 * a2) * ij4,
                (3.0 * a.ay2) * ij4,
            )
        };
        let p = M2::new(
            f.xx + c1 * f.yy + tx * (jx * dy),
            f.xy - c1 * f.yx - ty * (jy * dy),
            f.yx - c1 * f.xy - tx * (jx * dx),
            f.yy + c1 * f.xx + ty * (jy * dx),
        );
        let f2 = f.ddot(f);
        let base = 0.5 * (f2 + ij2 - 3.0);
        let (qx, qy, energy) = if SQUARE {
            (
                (2.0 * a2) * dx + tx * (jy * f.yy - jx * f.yx),
                (2.0 * a2) * dy + tx * (jx * f.xx - jy * f.xy),
                base + a2 * (dx * dx + dy * dy) + (1.5 * a2) * (ij4 * s),
            )
        } else {
            let asum = a.ay2 + a2;
            (
                asum * dx + (ty * (jy * f.yy) - tx * (jx * f.yx)),
                asum * dy + (tx * (jx * f.xx) - ty * (jy * f.xy)),
                base + (0.5 * asum) * (dx * dx + dy * dy) + 1.5 * (ij4 * var),
            )
        };
        let stiff = Self::stiffening_from(ij, f2, Mask::splat(true));
        Expanded {
            p,
            qx,
            qy,
            energy,
            stiff,
            ok,
        }
    }
    #[inline(always)]
    fn stiffening_lanes(&self, h: M2) -> V {
        let f = h.plus_identity();
        let j = f.det();
        // V::max is f64::max here: J_EXT > 0, and a NaN J gives J_EXT either way.
        let ij = 1.0 / j.max(V::splat(Self::J_EXT));
        Self::stiffening_from(ij, f.ddot(f), j.ge(V::splat(Self::J_EXT)))
    }
}

/// `saint-venant-kirchhoff`: e = ½λ̃ tr²(E) + μ tr(E²), E = ½(FᵀF − I); P = F S, S = λ̃ tr(E) I + 2μE.
///
/// SVK alone does not resist crushing: its compressive stress peaks (uniaxially at J = 1/√3, σ =
/// −0.77μ) and falls to zero at J = 0, and e(F) = e(−F), so an inverted cell costs nothing more
/// than an upright one. Below J = [`SVK_J_BARRIER`] it is therefore stiffened by a barrier
/// ½k(J_b − J)², k = [`SVK_K_BARRIER`] (C¹ at J_b; the uniaxial tangent 2(3J² − 1) + k stays
/// positive for every J < J_b), the counterpart of NH's continuation below `J_EXT` **\[ours\]**:
/// a squeezed-shut side branch crushed its cells through J = 0 without it (docs/validation.md,
/// Table S1 1b). It acts only where J < J_b, far outside the strains of an intact running crack;
/// the scene's `svk_j_barrier` sets J_b (0 = off, the bare law).
#[derive(Clone, Copy, Debug)]
pub struct SaintVenantKirchhoff {
    /// J_b, or −∞ where the barrier is off (so J_b − J is never positive).
    j_b: f64,
}

impl Default for SaintVenantKirchhoff {
    fn default() -> Self {
        SaintVenantKirchhoff::with_barrier(SVK_J_BARRIER)
    }
}

/// Where SVK's compression barrier starts: just above the uniaxial stress peak at J = 1/√3.
pub const SVK_J_BARRIER: f64 = 0.6;
/// The barrier's stiffness (in μ): k > 2 keeps the uniaxial tangent positive down to J = 0 and beyond.
pub const SVK_K_BARRIER: f64 = 4.0;

impl SaintVenantKirchhoff {
    /// The law with its barrier below J = `j_b`; `j_b` ≤ 0 turns it off.
    pub fn with_barrier(j_b: f64) -> Self {
        SaintVenantKirchhoff {
            j_b: if j_b > 0.0 { j_b } else { f64::NEG_INFINITY },
        }
    }
    /// F, C = FᵀF, the Green–Lagrange strain E and the second Piola–Kirchhoff stress S.
    #[inline]
    fn kinematics(h: Mat2) -> (Mat2, Mat2, Mat2, Mat2) {
        let f = h + Mat2::IDENTITY;
        let c = f.transpose().matmul(f);
        let e = (c - Mat2::IDENTITY) * 0.5;
        let t = e.trace();
        let s = Mat2::new(2.0 * (t + e.xx), 2.0 * e.xy, 2.0 * e.yx, 2.0 * (t + e.yy));
        (f, c, e, s)
    }
    #[inline(always)]
    fn kinematics_lanes(h: M2) -> (M2, M2, M2, M2) {
        let f = h.plus_identity();
        let c = f.transpose().matmul(f);
        let e = M2::new(c.xx - 1.0, c.xy, c.yx, c.yy - 1.0).scale(V::splat(0.5));
        let t = e.trace();
        let s = M2::new(2.0 * (t + e.xx), 2.0 * e.xy, 2.0 * e.yx, 2.0 * (t + e.yy));
        (f, c, e, s)
    }
}

impl Material for SaintVenantKirchhoff {
    const NAME: &'static str = "saint-venant-kirchhoff";
    #[inline]
    fn energy(&self, h: Mat2) -> f64 {
        self.energy_stress(h).0
    }
    #[inline]
    fn stress(&self, h: Mat2) -> Mat2 {
        self.energy_stress(h).1
    }
    #[inline]
    fn energy_stress(&self, h: Mat2) -> (f64, Mat2) {
        let (f, _, e, s) = Self::kinematics(h);
        let t = e.trace();
        let (en, p) = (t * t + e.ddot(e), f.matmul(s)); // ½·2·tr² + tr(E²) with λ̃ = 2, μ = 1
        let d = self.j_b - f.det();
        if d > 0.0 {
            // ∂J/∂F = cof F.
            let k = SVK_K_BARRIER;
            (en + 0.5 * k * d * d, p - f.cofactor() * (k * d))
        } else {
            (en, p)
        }
    }
    /// The tangent is F·ℂ·Fᵀ + S⊗I: bounded by 6 λ_max(FᵀF) + λ_max(S); 6 at H = 0. The barrier
    /// adds k cof F ⊗ cof F + k(J_b − J) ∂²J/∂F², bounded by k(|F|² + J_b − J).
    #[inline]
    fn stiffening(&self, h: Mat2) -> f64 {
        let (f, c, _, s) = Self::kinematics(h);
        // Largest eigenvalue of a symmetric 2×2 tensor.
        let lmax = |m: Mat2| {
            let d = 0.5 * (m.xx - m.yy);
            0.5 * m.trace() + (d * d + m.xy * m.xy).sqrt()
        };
        let d = self.j_b - f.det();
        let barrier = if d > 0.0 {
            SVK_K_BARRIER * (c.trace() + d)
        } else {
            0.0
        };
        ((6.0 * lmax(c) + lmax(s) + barrier) / 6.0).max(1.0)
    }
    #[inline(always)]
    fn energy_stress_lanes(&self, h: M2) -> (V, M2) {
        let (f, _, e, s) = Self::kinematics_lanes(h);
        let t = e.trace();
        let (en, p) = (t * t + e.ddot(e), f.matmul(s));
        let d = V::splat(self.j_b) - f.det();
        let on = d.gt(V::ZERO);
        let k = SVK_K_BARRIER;
        let eb = en + 0.5 * k * d * d;
        let pb = p - f.cofactor().scale(k * d);
        (on.select(eb, en), M2::select(on, pb, p))
    }
    #[inline(always)]
    fn stiffening_lanes(&self, h: M2) -> V {
        let (f, c, _, s) = Self::kinematics_lanes(h);
        // A function, not a closure: LLVM left the closure out of line, outside the ISA
        // module's target features, where every lane operation became a call (`.ci/lane-calls.sh`
        // fails on that).
        #[inline(always)]
        fn lmax(m: M2) -> V {
            let d = 0.5 * (m.xx - m.yy);
            0.5 * m.trace() + (d * d + m.xy * m.xy).sqrt()
        }
        let d = V::splat(self.j_b) - f.det();
        let on = d.gt(V::ZERO);
        let barrier = on.select(SVK_K_BARRIER * (c.trace() + d), V::ZERO);
        ((6.0 * lmax(c) + lmax(s) + barrier) / 6.0).max(V::splat(1.0))
    }
}

/// The runtime name of a law, as scene files and the store spell it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
pub enum MaterialKind {
    #[serde(rename = "linear")]
    Linear,
    #[serde(rename = "neo-hookean", alias = "nh")]
    NeoHookean,
    #[serde(rename = "saint-venant-kirchhoff", alias = "svk")]
    SaintVenantKirchhoff,
    #[serde(rename = "truncated-neo-hookean", alias = "tnh")]
    TruncatedNeoHookean,
}

impl MaterialKind {
    /// The law with its default parameters.
    pub fn law(self) -> Law {
        Law {
            kind: self,
            svk_j_barrier: SVK_J_BARRIER,
            tnh_inversion: TnhInversion::Signed,
        }
    }

    pub const ALL: [MaterialKind; 4] = [
        MaterialKind::Linear,
        MaterialKind::NeoHookean,
        MaterialKind::SaintVenantKirchhoff,
        MaterialKind::TruncatedNeoHookean,
    ];

    pub fn name(self) -> &'static str {
        match self {
            MaterialKind::Linear => Linear::NAME,
            MaterialKind::NeoHookean => NeoHookean::NAME,
            MaterialKind::SaintVenantKirchhoff => SaintVenantKirchhoff::NAME,
            MaterialKind::TruncatedNeoHookean => TruncatedNeoHookean::NAME,
        }
    }

    /// Parses a stable name; short forms nh, svk, tnh are accepted too.
    pub fn parse(s: &str) -> Option<MaterialKind> {
        match s {
            "linear" => Some(MaterialKind::Linear),
            "neo-hookean" | "nh" => Some(MaterialKind::NeoHookean),
            "saint-venant-kirchhoff" | "svk" => Some(MaterialKind::SaintVenantKirchhoff),
            "truncated-neo-hookean" | "tnh" => Some(MaterialKind::TruncatedNeoHookean),
            _ => None,
        }
    }

    /// e(H) through the runtime name (not for hot loops).
    pub fn energy(self, h: Mat2) -> f64 {
        crate::with_material!(self.law(), |m| m.energy(h))
    }
    /// P(H) through the runtime name (not for hot loops).
    pub fn stress(self, h: Mat2) -> Mat2 {
        crate::with_material!(self.law(), |m| m.stress(h))
    }
    /// r(H) through the runtime name (not for hot loops).
    pub fn nonlinearity(self, h: Mat2) -> f64 {
        crate::with_material!(self.law(), |m| m.nonlinearity(h))
    }
}

impl fmt::Display for MaterialKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A law by name with its parameters: what [`with_material!`](crate::with_material) turns into a
/// type. A scene gives its own ([`Scene::law`](crate::Scene::law)); [`MaterialKind::law`] gives
/// the defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Law {
    pub kind: MaterialKind,
    /// SVK's compression barrier J_b (0 = off); the other laws ignore it.
    pub svk_j_barrier: f64,
    /// How TNH reads an inverted cell; the other laws ignore it.
    pub tnh_inversion: TnhInversion,
}

/// Turns a [`Law`] into a concrete law value bound to `$m` and evaluates `$body` with it: the one
/// `match` from runtime name to type.
#[macro_export]
macro_rules! with_material {
    ($law:expr, |$m:ident| $body:expr) => {{
        let law: $crate::model::material::Law = $law;
        match law.kind {
            $crate::model::material::MaterialKind::Linear => {
                let $m = $crate::model::material::Linear;
                $body
            }
            $crate::model::material::MaterialKind::NeoHookean => {
                let $m = $crate::model::material::NeoHookean;
                $body
            }
            $crate::model::material::MaterialKind::SaintVenantKirchhoff => {
                let $m =
                    $crate::model::material::SaintVenantKirchhoff::with_barrier(law.svk_j_barrier);
                $body
            }
            $crate::model::material::MaterialKind::TruncatedNeoHookean => {
                let $m =
                    $crate::model::material::TruncatedNeoHookean::with_inversion(law.tnh_inversion);
                $body
            }
        }
    }};
}

/// Nominal stress P_xx under uniaxial tension H = diag(ε, η) with the lateral stress P_yy = 0
/// (Fig. 1d). η is found by bracketing and bisection on P_yy(ε, η) = 0 nearest to η = 0.
pub fn uniaxial_stress(kind: MaterialKind, strain: f64) -> Option<f64> {
    let pyy = |eta: f64| kind.stress(Mat2::new(strain, 0.0, 0.0, eta)).yy;
    let f0 = pyy(0.0);
    if f0 == 0.0 {
        return Some(kind.stress(Mat2::new(strain, 0.0, 0.0, 0.0)).xx);
    }
    // Tension pulls laterally inward: search η < 0 first, then η > 0.
    let dir = if f0 > 0.0 { -1.0 } else { 1.0 };
    let mut a = 0.0;
    let mut b = 0.0;
    let mut step = 1e-3;
    let mut found = false;
    while step < 0.9 {
        b = dir * step;
        if pyy(b).signum() != f0.signum() {
            found = true;
            break;
        }
        a = b;
        step *= 1.5;
    }
    if !found {
        return None;
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if pyy(m).signum() == f0.signum() {
            a = m;
        } else {
            b = m;
        }
    }
    let eta = 0.5 * (a + b);
    Some(kind.stress(Mat2::new(strain, 0.0, 0.0, eta)).xx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::LANES;

    fn check<M: Material>(m: M) {
        let mut hs = [Mat2::ZERO; LANES];
        for (l, h) in hs.iter_mut().enumerate() {
            let t = l as f64 * 0.37 - 1.2;
            *h = Mat2::new(0.3 * t.sin(), -0.2 * t, 0.25 * t.cos(), 0.4 * t - 0.3);
        }
        // A collapsing cell (J < J_EXT) in one lane, an inverted one in another.
        hs[1] = Mat2::new(-0.7, 0.0, 0.0, -0.2);
        hs[LANES - 1] = Mat2::new(-1.3, 0.1, 0.0, 0.1);
        let h = M2::from_lanes(|l| hs[l]);
        let (e, p) = m.energy_stress_lanes(h);
        let s = m.stiffening_lanes(h);
        for l in 0..LANES {
            let (es, ps) = m.energy_stress(hs[l]);
            assert_eq!(e.lane(l).to_bits(), es.to_bits(), "{} e lane {l}", M::NAME);
            assert_eq!(p.lane(l), ps, "{} P lane {l}", M::NAME);
            assert_eq!(
                s.lane(l),
                m.stiffening(hs[l]),
                "{} stiffening lane {l}",
                M::NAME
            );
        }
    }

    #[test]
    fn lane_laws_give_the_bits_of_the_scalar_laws() {
        check(Linear);
        check(NeoHookean);
        check(SaintVenantKirchhoff::default());
        check(SaintVenantKirchhoff::with_barrier(0.0));
        check(TruncatedNeoHookean::default());
        check(TruncatedNeoHookean::with_inversion(TnhInversion::Mirror));
    }
}
