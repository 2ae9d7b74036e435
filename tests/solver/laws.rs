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
        assert_stress_is_gradient(TruncatedNeoHookean, h);
    }

    #[test]
    fn truncated_neo_hookean_stress_and_tangent_hold_however_far_a_cell_deforms(
        (a, b, c, d) in (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64)
    ) {
        // Broken cells stretch, turn and invert far. TNH's stress is its energy's gradient
        // there too, and its stiffening (which sizes Δt and the mass scaling) is the tangent's
        // largest |eigenvalue| over 6: the old estimate 1 + 1.5|H| + 2.5|H|² fell short of it by
        // 1.2× at |H| = 0.1 and 2.6× at |H| = 1.
        let m = TruncatedNeoHookean;
        let h = Mat2::new(a, b, c, d);
        let f = h + Mat2::IDENTITY;
        let j = f.det();
        // Away from the kinks of |J| at J = 0 and of the principal stretches where they meet.
        prop_assume!(j.abs() > 1e-2 && f.ddot(f) - 2.0 * j.abs() > 1e-2);
        prop_assume!(f.ddot(f) + 2.0 * j.abs() > 1e-2);
        gradient_and_estimated_tangent(&m, h, 6.0)?;
    }

    #[test]
    fn truncated_neo_hookean_is_frame_indifferent_and_agrees_with_the_seed_form(
        h in mat2(), theta in -3.1..3.1f64
    ) {
        // e(RF) = e(F): the law is taken in the stretch. The seed's form in H (Eq. 2) is NH's
        // expansion to the same order, so the two differ at O(|H|⁵) only.
        let m = TruncatedNeoHookean;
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
        let d = |x: Mat2| NeoHookean.energy(x) - TruncatedNeoHookean.energy(x);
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
        assert!(TruncatedNeoHookean.energy(h).abs() < 1e-12, "θ {theta}");
        assert!(TruncatedNeoHookean.stress(h).norm() < 1e-12, "θ {theta}");
    }
}

#[test]
fn truncated_neo_hookean_never_needs_the_regulariser() {
    // On principal stretches 0 < λᵢ ≤ 20 (F = U = I + X diagonal, so H = X): e ≥ 0, zero only at
    // X = 0, and X:P ≥ 0, i.e. e((1 + δ)X) does not decrease with δ. The Supplemental Material's
    // condition holds everywhere, so the law carries no switch.
    let m = TruncatedNeoHookean;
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
