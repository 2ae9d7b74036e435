//! The phase-field pieces that do not depend on the grid: the degradation g(φ) = 4φ³ − 3φ⁴ and its
//! derivatives, the fracture energy Γ0 = 4 e_c ξ ∫₀¹ √(1 − g) dφ, and the 1D broken-band profile used
//! for the seed crack (SPEC §1, §2).

/// g(φ) = 4φ³ − 3φ⁴.
#[inline]
pub fn g(phi: f64) -> f64 {
    phi * phi * phi * (4.0 - 3.0 * phi)
}

/// g′(φ) = 12φ²(1 − φ).
#[inline]
pub fn dg(phi: f64) -> f64 {
    12.0 * phi * phi * (1.0 - phi)
}

/// g″(φ) = 24φ − 36φ².
#[inline]
pub fn d2g(phi: f64) -> f64 {
    phi * (24.0 - 36.0 * phi)
}

/// I = ∫₀¹ √(1 − g(φ)) dφ by composite Gauss–Legendre (5 points on 400 panels); I = 0.7165753…
pub fn gamma0_integral() -> f64 {
    const X: [f64; 5] = [
        -0.906_179_845_938_664,
        -0.538_469_310_105_683,
        0.0,
        0.538_469_310_105_683,
        0.906_179_845_938_664,
    ];
    const W: [f64; 5] = [
        0.236_926_885_056_189,
        0.478_628_670_499_366,
        0.568_888_888_888_889,
        0.478_628_670_499_366,
        0.236_926_885_056_189,
    ];
    let n = 400;
    let dx = 1.0 / n as f64;
    let mut s = 0.0;
    for k in 0..n {
        let c = (k as f64 + 0.5) * dx;
        for (x, w) in X.iter().zip(W) {
            let p = c + 0.5 * dx * x;
            s += 0.5 * dx * w * (1.0 - g(p)).max(0.0).sqrt();
        }
    }
    s
}

/// Γ0/(μξ) = 4 e_c ∫₀¹ √(1 − g) dφ = 2.86630 e_c.
pub fn gamma0(e_c: f64) -> f64 {
    4.0 * e_c * gamma0_integral()
}

/// The static broken-band profile φ(d) at distance d (in ξ) from the centre of a crack at rest:
/// dφ/dd = √(1 − g(φ)), φ(0) = 0 (equipartition of ½κφ′² and e_c(1 − g)). Tabulated once.
#[derive(Clone, Debug)]
pub struct BandProfile {
    step: f64,
    table: Vec<f64>,
}

impl BandProfile {
    pub fn new() -> Self {
        let step = 1e-3;
        let n = 20_000; // out to d = 20ξ, where 1 − φ < 1e-8
        let mut table = Vec::with_capacity(n + 1);
        let mut phi = 0.0f64;
        table.push(phi);
        let f = |p: f64| (1.0 - g(p.min(1.0))).max(0.0).sqrt();
        for _ in 0..n {
            // RK4
            let k1 = f(phi);
            let k2 = f(phi + 0.5 * step * k1);
            let k3 = f(phi + 0.5 * step * k2);
            let k4 = f(phi + step * k3);
            phi = (phi + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).min(1.0);
            table.push(phi);
        }
        BandProfile { step, table }
    }

    pub fn at(&self, d: f64) -> f64 {
        let x = d.abs() / self.step;
        let i = x.floor() as usize;
        if i + 1 >= self.table.len() {
            return 1.0;
        }
        let t = x - i as f64;
        self.table[i] * (1.0 - t) + self.table[i + 1] * t
    }
}

impl Default for BandProfile {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma0_quadrature_matches_paper() {
        assert!((gamma0_integral() - 0.716_575_301_6).abs() < 1e-9);
        assert!((gamma0(1.0) - 2.86630).abs() < 1e-5);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for k in 1..20 {
            let p = k as f64 / 20.0;
            let e = 1e-6;
            assert!(((g(p + e) - g(p - e)) / (2.0 * e) - dg(p)).abs() < 1e-8);
            assert!(((dg(p + e) - dg(p - e)) / (2.0 * e) - d2g(p)).abs() < 1e-6);
        }
    }

    #[test]
    fn band_profile_carries_half_of_gamma0_per_side() {
        // ∫ [½φ′² + ½(1 − g)] dd over one side = ∫₀¹ √(1−g) dφ, in units of κ = 2e_c: Γ0/(4e_c).
        let p = BandProfile::new();
        let dd = 1e-3;
        let mut s = 0.0;
        let mut d = 0.0;
        while d < 20.0 {
            let dphi = (p.at(d + dd) - p.at(d)) / dd;
            let ph = p.at(d + 0.5 * dd);
            s += (0.5 * dphi * dphi + 0.5 * (1.0 - g(ph))) * dd;
            d += dd;
        }
        assert!((s - gamma0_integral()).abs() < 1e-3, "{s}");
    }
}
