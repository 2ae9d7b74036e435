//! The constitutive laws: stresses as their energies' gradients, tangents within the stiffening
//! estimates, the small-strain limit, and the uniaxial and compressive curves.

use super::*;

fn mat2() -> impl Strategy<Value = Mat2> {
    (-0.3..0.3f64, -0.3..0.3f64, -0.3..0.3f64, -0.3..0.3f64)
        .prop_map(|(a, b, c, d)| Mat2::new(a, b, c, d))
}

/// Central finite-difference gradient of e at H.
fn fd_gradient(e: impl Fn(Mat2) -> f64, h: Mat2) -> Mat2 {
    let d = 1e-6;
    let comp = |k: usize| {
        let mut u = [0.0; 4];
        u[k] = d;
        let dh = Mat2::new(u[0], u[1], u[2], u[3]);
        (e(h + dh) - e(h - dh)) / (2.0 * d)
    };
    Mat2::new(comp(0), comp(1), comp(2), comp(3))
}

/// The largest |eigenvalue| of the symmetrised tangent ∂P/∂H (central differences of P; power
/// iteration on its square).
#[allow(clippy::needless_range_loop)] // the power iteration reads as the matrix formula
fn largest_tangent_eigenvalue<M: Material>(m: &M, h: Mat2) -> f64 {
    let comps = |x: Mat2| [x.xx, x.xy, x.yx, x.yy];
    let mut c = [[0.0; 4]; 4];
    let e = 1e-6;
    for k in 0..4 {
        let mut u = [0.0; 4];
        u[k] = e;
        let dh = Mat2::new(u[0], u[1], u[2], u[3]);
        let (pa, pb) = (comps(m.stress(h + dh)), comps(m.stress(h - dh)));
        for r in 0..4 {
            c[r][k] = (pa[r] - pb[r]) / (2.0 * e);
        }
    }
    let sym = |r: usize, k: usize| 0.5 * (c[r][k] + c[k][r]);
    let mut x = [1.0, 0.31, -0.23, 0.67];
    let mut lam2 = 0.0;
    for _ in 0..400 {
        let mut y = [0.0; 4];
        for r in 0..4 {
            for k in 0..4 {
                for l in 0..4 {
                    y[r] += sym(r, l) * sym(l, k) * x[k];
                }
            }
        }
        lam2 = y.iter().map(|z| z * z).sum::<f64>().sqrt();
        x = y.map(|z| z / lam2);
    }
    lam2.sqrt()
}

/// The stress is the energy's gradient at H, and the tangent's largest |eigenvalue| is within
/// `scale` × the law's stiffening estimate (what sizes Δt and the mass scaling); that eigenvalue.
fn gradient_and_estimated_tangent<M: Material>(
    m: &M,
    h: Mat2,
    scale: f64,
) -> Result<f64, TestCaseError> {
    let fd = fd_gradient(|x| m.energy(x), h);
    prop_assert!((fd - m.stress(h)).norm() < 1e-5 * (1.0 + m.stress(h).norm()));
    let lam = largest_tangent_eigenvalue(m, h);
    let est = m.stiffening(h);
    prop_assert!(
        lam <= scale * est * (1.0 + 1e-6) + 1e-6,
        "{}: |C| {lam} at J = {}, estimate {scale}·{est}",
        M::NAME,
        (h + Mat2::IDENTITY).det()
    );
    Ok(lam)
}

fn assert_stress_is_gradient<M: Material>(m: M, h: Mat2) {
    let fd = fd_gradient(|x| m.energy(x), h);
    let p = m.stress(h);
    assert!(
        (fd - p).norm() < 1e-6 * (1.0 + p.norm()),
        "{}: P = {p:?}, FD = {fd:?} at {h:?}",
        M::NAME
    );
}

proptest! {
    #[test]
    fn every_law_stress_is_energy_gradient(h in mat2()) {
        assert_stress_is_gradient(Linear, h);
        assert_stress_is_gradient(NeoHookean, h);
        assert_stress_is_gradient(SaintVenantKirchhoff::default(), h);
        assert_stress_is_gradient(SaintVenantKirchhoff::with_barrier(0.0), h);
        assert_stress_is_gradient(TruncatedNeoHookean::default(), h);
        assert_stress_is_gradient(TruncatedNeoHookean::with_inversion(TnhInversion::Mirror), h);
    }

    #[test]
    fn truncated_neo_hookean_stress_and_tangent_hold_however_far_a_cell_deforms(
        (a, b, c, d) in (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64)
    ) {
        // Broken cells stretch, turn and invert far. TNH's stress is its energy's gradient
        // there too, and its stiffening (which sizes Δt and the mass scaling) is the tangent's
        // largest |eigenvalue| over 6: the old estimate 1 + 1.5|H| + 2.5|H|² fell short of it by
        // 1.2× at |H| = 0.1 and 2.6× at |H| = 1.
        let h = Mat2::new(a, b, c, d);
        let f = h + Mat2::IDENTITY;
        let j = f.det();
        for inversion in [TnhInversion::Signed, TnhInversion::Mirror] {
            // Away from the kinks where the principal stretches read meet (σ₁ = ±σ₂, tr U = 0)
            // and, for the mirror, of |J| at J = 0.
            let jr = if inversion == TnhInversion::Mirror { j.abs() } else { j };
            if (inversion == TnhInversion::Mirror && j.abs() < 1e-2)
                || f.ddot(f) - 2.0 * jr < 1e-2
                || f.ddot(f) + 2.0 * jr < 1e-2
            {
                continue;
            }
            gradient_and_estimated_tangent(&TruncatedNeoHookean::with_inversion(inversion), h, 6.0)?;
        }
    }

    #[test]
    fn truncated_neo_hookean_is_frame_indifferent_and_agrees_with_the_seed_form(
        h in mat2(), theta in -3.1..3.1f64
    ) {
        // e(RF) = e(F): the law is taken in the stretch. The seed's form in H (Eq. 2) is NH's
        // expansion to the same order, so the two differ at O(|H|⁵) only.
        let m = TruncatedNeoHookean::default();
        let (c, s) = (theta.cos(), theta.sin());
        let r = Mat2::new(c, -s, s, c);
        let turned = r.matmul(h + Mat2::IDENTITY) - Mat2::IDENTITY;
        let e = m.energy(h);
        prop_assert!((m.energy(turned) - e).abs() <= 1e-12 * (1.0 + e.abs()), "{} vs {e}", m.energy(turned));
        for k in [0.1, 0.01] {
            let x = h * k;
            let d = m.energy(x) - TruncatedNeoHookean::seed_energy(x);
            prop_assert!(d.abs() <= 10.0 * x.norm().powi(5) + 1e-15, "{d:e} at |H| = {}", x.norm());
        }
    }

    #[test]
    fn neo_hookean_tangent_stays_bounded_however_far_a_cell_inverts(
        (a, b, c, d) in (-40.0..40.0f64, -40.0..40.0f64, -40.0..40.0f64, -40.0..40.0f64)
    ) {
        // Broken cells of a wide-open crack invert far (the e_c 0.2 run's tip log: det F down
        // to −16000; docs/validation.md). Below J_EXT the J⁻² term is continued by its tangent
        // line, so the tangent ∂P/∂F stays bounded by 1 + ½|f′(J_EXT)| = 9 and the step's
        // stiffening estimate (which sizes Δt and the mass scaling) bounds it everywhere; the
        // stress is still the energy's gradient there.
        let m = NeoHookean;
        let h = Mat2::new(a, b, c, d);
        let j = (h + Mat2::IDENTITY).det();
        prop_assume!((j - NeoHookean::J_EXT).abs() > 1e-3);
        let lam = gradient_and_estimated_tangent(&m, h, 8.0)?;
        if j < NeoHookean::J_EXT {
            prop_assert!(lam <= 9.0 + 1e-6, "|C| {lam} at J = {j}");
        }
    }

    #[test]
    fn saint_venant_kirchhoff_resists_crushing_and_its_tangent_stays_estimated(
        (a, b, c, d) in (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64)
    ) {
        // Below J_b the barrier ½k(J_b − J)² is added; the stress is still the energy's gradient,
        // and the step's stiffening estimate (6·stiffening bounds |∂P/∂H|) covers the barrier's
        // tangent too, so Δt shrinks where a cell is crushed instead of the step blowing up.
        let m = SaintVenantKirchhoff::default();
        let h = Mat2::new(a, b, c, d);
        let j = (h + Mat2::IDENTITY).det();
        prop_assume!((j - SVK_J_BARRIER).abs() > 1e-3);
        gradient_and_estimated_tangent(&m, h, 6.0)?;
    }

    #[test]
    fn linear_parts_agree_and_nonlinear_parts_are_higher_order(h in mat2()) {
        // e = e_le + e_nl with the same e_le for every law: e_nl(sH)/s² → 0 as s → 0.
        for kind in MaterialKind::ALL {
            let s = 1e-3;
            let small = h * s;
            let enl = kind.energy(small) - linear_energy(small);
            prop_assert!(enl.abs() <= 50.0 * s * s * s * (1.0 + h.norm().powi(3)), "{kind}: {enl}");
        }
    }

    #[test]
    fn truncated_neo_hookean_agrees_with_neo_hookean_to_fourth_order(h in mat2()) {
        // |e_NH − e_TNH| = O(|H|⁵): a fourth-order mismatch c|H|⁴ would break the bound at small H.
        let d = |x: Mat2| NeoHookean.energy(x) - TruncatedNeoHookean::default().energy(x);
        for s in [0.1, 0.01] {
            let x = h * s;
            prop_assert!(d(x).abs() <= 10.0 * x.norm().powi(5) + 1e-15, "{:e} at |H| = {}", d(x), x.norm());
        }
    }
}

#[test]
fn seed_form_of_truncated_neo_hookean_gains_energy_by_turning() {
    // Why TNH is taken in the stretch: Eq. 2 in H gives a rigid rotation a negative energy that
    // falls along the ray (H:P < 0), where the Supplemental Material's regulariser would put
    // P_le(R − I) = −6(1 − cos θ)I on a body that is only turned. The law in the stretch gives
    // the turned body neither energy nor stress.
    for theta in [0.3f64, 0.5, 1.0] {
        let (c, s) = (theta.cos(), theta.sin());
        let h = Mat2::new(c - 1.0, -s, s, c - 1.0);
        let seed = TruncatedNeoHookean::seed_energy;
        let d = 1e-6;
        let along_ray = (seed(h * (1.0 + d)) - seed(h * (1.0 - d))) / (2.0 * d);
        assert!(
            seed(h) < 0.0 && along_ray < 0.0,
            "θ {theta}: e {} de {along_ray}",
            seed(h)
        );
        assert!(
            TruncatedNeoHookean::default().energy(h).abs() < 1e-12,
            "θ {theta}"
        );
        assert!(
            TruncatedNeoHookean::default().stress(h).norm() < 1e-12,
            "θ {theta}"
        );
    }
}

#[test]
fn truncated_neo_hookean_never_needs_the_regulariser() {
    // On principal stretches 0 < λᵢ ≤ 20 (F = U = I + X diagonal, so H = X): e ≥ 0, zero only at
    // X = 0, and X:P ≥ 0, i.e. e((1 + δ)X) does not decrease with δ. The Supplemental Material's
    // condition holds everywhere, so the law carries no switch.
    let m = TruncatedNeoHookean::default();
    let n = 200;
    for i in 1..=n {
        for k in 1..=n {
            let l1 = 20.0 * (i as f64 / n as f64).powi(2);
            let l2 = 20.0 * (k as f64 / n as f64).powi(2);
            let x = Mat2::new(l1 - 1.0, 0.0, 0.0, l2 - 1.0);
            let e = m.energy(x);
            assert!(e > 0.0 || x.norm() < 1e-12, "e {e} at λ ({l1}, {l2})");
            let hp = x.ddot(m.stress(x));
            assert!(hp >= -1e-12 * (1.0 + e), "X:P {hp} at λ ({l1}, {l2})");
        }
    }
}

#[test]
fn truncated_neo_hookean_makes_inversion_cost_energy_unless_mirrored() {
    // Uniaxial strain F = diag(1, λ) from λ = 1 through J = 0 to λ = −1. Signed: the energy
    // rises all the way (6.5 at J = 0, the polynomial 2x² − 2x³ + 2.5x⁴ at x = λ − 1 = −2 is
    // 64). Mirror: J = 0 is a ridge of 6.5, and past it the cell falls back to zero energy at
    // the mirror of the rest state. Where J > 0 the two give the same bits.
    let signed = TruncatedNeoHookean::default();
    let mirror = TruncatedNeoHookean::with_inversion(TnhInversion::Mirror);
    let at = |l: f64| Mat2::new(0.0, 0.0, 0.0, l - 1.0);
    let n = 400;
    let mut last = -1.0;
    for i in 0..=n {
        let l = 1.0 - 2.0 * i as f64 / n as f64;
        let e = signed.energy(at(l));
        assert!(e > last, "signed: e {e} at λ {l} after {last}");
        last = e;
        if l > 0.0 {
            assert_eq!(e.to_bits(), mirror.energy(at(l)).to_bits(), "λ {l}");
        }
    }
    assert!((signed.energy(at(0.0)) - 6.5).abs() < 1e-12);
    assert!(
        (signed.energy(at(-1.0)) - 64.0).abs() < 1e-9,
        "{}",
        signed.energy(at(-1.0))
    );
    assert!((mirror.energy(at(0.0)) - 6.5).abs() < 1e-12);
    assert!(mirror.energy(at(-1.0)).abs() < 1e-12);
    assert!(mirror.energy(at(-0.5)) < mirror.energy(at(-0.1)));
    // A turned, sheared, stretched cell with J > 0: the same energy and stress to the bit.
    let h = Mat2::new(0.31, -0.42, 0.17, -0.25);
    assert!((h + Mat2::IDENTITY).det() > 0.0);
    let (es, ps) = signed.energy_stress(h);
    let (em, pm) = mirror.energy_stress(h);
    assert_eq!(
        (es.to_bits(), ps.xy.to_bits()),
        (em.to_bits(), pm.xy.to_bits())
    );
}

/// The least eigenvalue of the acoustic tensor Q(n)ᵢₖ = ∂Pᵢⱼ/∂Fₖₗ nⱼnₗ over directions n (the
/// tangent by central differences of the stress): > 0 where the law is strongly elliptic at H,
/// so that every plane wave has a real speed.
fn least_acoustic_stiffness<M: Material>(m: &M, h: Mat2) -> f64 {
    let d = 1e-6;
    let dp = |k: usize, l: usize| {
        let mut u = [0.0; 4];
        u[2 * k + l] = d;
        let e = Mat2::new(u[0], u[1], u[2], u[3]);
        (m.stress(h + e) - m.stress(h - e)) * (0.5 / d)
    };
    let p = |m: Mat2, i: usize, j: usize| [m.xx, m.xy, m.yx, m.yy][2 * i + j];
    let tangent: Vec<Mat2> = (0..4).map(|kl| dp(kl / 2, kl % 2)).collect();
    let mut least = f64::INFINITY;
    for t in 0..360 {
        let th = std::f64::consts::PI * t as f64 / 360.0;
        let n = [th.cos(), th.sin()];
        let mut q = [[0.0; 2]; 2];
        for (i, row) in q.iter_mut().enumerate() {
            for (k, qik) in row.iter_mut().enumerate() {
                for (j, nj) in n.iter().enumerate() {
                    for (l, nl) in n.iter().enumerate() {
                        *qik += p(tangent[2 * k + l], i, j) * nj * nl;
                    }
                }
            }
        }
        let (a, b, c) = (q[0][0], 0.5 * (q[0][1] + q[1][0]), q[1][1]);
        let lo = 0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt();
        least = least.min(lo);
    }
    least
}

#[test]
fn truncated_neo_hookean_loses_strong_ellipticity_below_half_volume() {
    // TNH's truncation drops NH's J⁻² stiffening: under strong compression a shear wave's
    // stiffness turns negative, in uniaxial strain below λ ≈ 0.495 and biaxially below λ ≈ 0.705
    // (J ≈ 0.5 on both), while NH stays elliptic there and TNH stays so in tension. The lost
    // mode is isochoric (cof F : m⊗n = 0), so a barrier in J alone cannot restore it.
    let tnh = TruncatedNeoHookean::default();
    let at = |l1: f64, l2: f64| Mat2::new(l1 - 1.0, 0.0, 0.0, l2 - 1.0);
    for (l1, l2, elliptic) in [
        (1.0, 0.52, true),
        (1.0, 0.47, false),
        (0.72, 0.72, true),
        (0.69, 0.69, false),
        (1.3, 0.36, true),
        (1.3, 0.32, false),
        (5.0, 0.8, true),
        (3.0, 3.0, true),
    ] {
        let q = least_acoustic_stiffness(&tnh, at(l1, l2));
        assert_eq!(q > 0.0, elliptic, "TNH at λ ({l1}, {l2}): least Q {q}");
        let qn = least_acoustic_stiffness(&NeoHookean, at(l1, l2));
        assert!(qn > 0.0, "NH at λ ({l1}, {l2}): least Q {qn}");
    }
    // Not a rounding-level zero: clearly negative just past the edge, and more so inside.
    assert!(least_acoustic_stiffness(&tnh, at(0.69, 0.69)) < -0.05);
    assert!(least_acoustic_stiffness(&tnh, at(0.5, 0.5)) < -5.0);
}

#[test]
fn neo_hookean_quadratic_part_is_linear_elasticity() {
    // The second derivative of e_NH at H = 0 equals that of e_le along every direction.
    for dir in [
        Mat2::new(1.0, 0.0, 0.0, 0.0),
        Mat2::new(0.3, -0.7, 0.2, 0.5),
        Mat2::new(0.0, 1.0, 1.0, 0.0),
    ] {
        let s = 1e-4;
        let nh = NeoHookean.energy(dir * s) / (s * s);
        let le = linear_energy(dir * s) / (s * s);
        assert!((nh - le).abs() < 1e-3, "{nh} vs {le}");
    }
}

#[test]
fn uniaxial_curves_soften_for_nh_and_stiffen_for_svk() {
    use pfrac_solver::model::material::uniaxial_stress;
    let e = 0.3;
    let lin = uniaxial_stress(MaterialKind::Linear, e).unwrap();
    let nh = uniaxial_stress(MaterialKind::NeoHookean, e).unwrap();
    let svk = uniaxial_stress(MaterialKind::SaintVenantKirchhoff, e).unwrap();
    // Linear plane-strain uniaxial modulus with λ = 2μ: E' = 4μ(λ+μ)/(λ+2μ) = 3μ.
    assert!((lin - 3.0 * e).abs() < 1e-9, "{lin}");
    assert!(nh < lin && svk > lin, "nh {nh} lin {lin} svk {svk}");
    let small = uniaxial_stress(MaterialKind::NeoHookean, 1e-4).unwrap();
    assert!((small / 1e-4 - 3.0).abs() < 1e-2);
}

#[test]
fn saint_venant_kirchhoff_compressive_stress_grows_all_the_way_through_inversion() {
    // Compressed along x with y held (F = diag(s, 1)), SVK's σ_xx = 2s(s² − 1) peaks at s = 1/√3
    // and falls back to 0 at s = 0: a crushed cell stops resisting (Table S1 1b's failure). With
    // the barrier below J_b the stress keeps growing in magnitude as s falls, through s = 0 and on
    // into inversion, and above J_b the law is untouched.
    let m = SaintVenantKirchhoff::default();
    let sxx = |s: f64| m.stress(Mat2::new(s - 1.0, 0.0, 0.0, 0.0)).xx;
    let mut prev = sxx(1.0);
    let mut s = 1.0;
    while s > -0.5 {
        s -= 0.01;
        let now = sxx(s);
        assert!(
            now < prev,
            "σ_xx({s:.2}) = {now} is not below σ_xx({:.2}) = {prev}",
            s + 0.01
        );
        prev = now;
        if s > SVK_J_BARRIER {
            let bare = 2.0 * s * (s * s - 1.0);
            assert!(
                (now - bare).abs() < 1e-12,
                "{now} ≠ {bare}: touched above J_b at s = {s}"
            );
        }
    }
    assert!(sxx(0.0) < -1.0, "σ_xx(0) = {}", sxx(0.0));
}
