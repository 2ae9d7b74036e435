//! The solver's physics checks (issue 2): constitutive laws against their energies, wave speeds,
//! energy conservation and convergence order of the elastodynamic scheme, determinism across
//! thread counts, the failure modes of SPEC §9, and the propagation threshold in a small box.
//!
//! Over 800 lines because the checks share the helpers at its top (a scene, a stepped state, an
//! energy); splitting it by topic, as tests/sweep/ is, has not been done yet.

use pfrac_solver::model::discretisation::Element;
use pfrac_solver::model::material::{
    linear_energy, linear_stress, Linear, Material, MaterialKind, NeoHookean, SaintVenantKirchhoff,
    TruncatedNeoHookean, SVK_J_BARRIER,
};
use pfrac_solver::numerics::grid::Grid;
use pfrac_solver::numerics::state::State;
use pfrac_solver::numerics::stepper::Stepper;
use pfrac_solver::simulation::step_params;
use pfrac_solver::{run, Mat2, RunOptions, Scene, Setup, Status};
use proptest::prelude::*;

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
        // TNH: the unregularised stress is the gradient of Eq. 2; the regulariser only acts
        // where H:P < 0.
        let fd = fd_gradient(|x| TruncatedNeoHookean.energy(x), h);
        prop_assert!((fd - TruncatedNeoHookean.stress_raw(h)).norm() < 1e-6);
        if !TruncatedNeoHookean.is_regularised(h) {
            prop_assert_eq!(TruncatedNeoHookean.stress(h), TruncatedNeoHookean.stress_raw(h));
        } else {
            prop_assert_eq!(TruncatedNeoHookean.stress(h), linear_stress(h));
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

/// The two elements: every elastodynamic check below holds for both.
const ELEMENTS: [Element; 2] = [Element::Q1, Element::P1Alternating];

/// A bare elastodynamic problem: an intact box of the given size, linear law, φ frozen.
fn elastic_problem(lx: f64, ly: f64, h: f64, dt_factor: f64) -> (Stepper<Linear>, State) {
    elastic_problem_on(Element::Q1, lx, ly, h, dt_factor)
}

/// [`elastic_problem`] on the given element.
fn elastic_problem_on(
    element: Element,
    lx: f64,
    ly: f64,
    h: f64,
    dt_factor: f64,
) -> (Stepper<Linear>, State) {
    let scene = Scene {
        material: MaterialKind::Linear,
        lx,
        ly,
        h,
        dt_factor,
        freeze_phi: true,
        w_over_gamma0: 1e-6,
        element,
        ..Scene::default()
    };
    let setup = Setup::new(&scene).unwrap();
    let grid = Grid::new(setup.nx, setup.ny, h);
    let mut p = step_params(&scene, &setup);
    p.eps0 = 0.0;
    p.dt = dt_factor * h / 5.0f64.sqrt();
    p.dt_prev = 0.0;
    (Stepper::new(Linear, p, grid), State::intact(grid, 0.0))
}

/// Time of the peak of a sampled signal, refined by a parabola through the top three samples.
fn peak_time(ts: &[f64], vs: &[f64]) -> f64 {
    let k = (1..vs.len() - 1)
        .max_by(|&a, &b| vs[a].total_cmp(&vs[b]))
        .unwrap();
    let (a, b, c) = (vs[k - 1], vs[k], vs[k + 1]);
    let s = 0.5 * (a - c) / (a - 2.0 * b + c);
    ts[k] + s * (ts[k + 1] - ts[k])
}

#[test]
fn p_and_s_wave_speeds_are_2_and_1() {
    // P: u_x = f(x) travels along x at c_d = 2. S: u_x = f(y) travels along y at c_s = 1.
    for (el, kind, speed) in ELEMENTS
        .into_iter()
        .flat_map(|el| [(el, "p", 2.0), (el, "s", 1.0)])
    {
        let (mut st, mut s) = elastic_problem_on(el, 60.0, 60.0, 0.25, 0.5);
        let g = s.grid;
        let (c, w, a) = (30.0, 1.5, 1e-3);
        for i in 0..g.nx {
            for j in 0..g.ny {
                let r = if kind == "p" { g.x(i) - c } else { g.y(j) };
                s.f.ux[g.idx(i, j)] = a * (-(r * r) / (w * w)).exp();
            }
        }
        // Probe at distance 12 from the centre along the travel direction.
        let d = 12.0;
        let probe = if kind == "p" {
            g.idx(((c + d) / g.h).round() as usize, g.ny / 2)
        } else {
            g.idx(g.nx / 2, ((d + 30.0) / g.h).round() as usize)
        };
        let (mut ts, mut vs) = (vec![], vec![]);
        while s.t < 1.6 * d / speed {
            st.step(&mut s);
            ts.push(s.t);
            vs.push(s.f.ux[probe]);
        }
        // Half the pulse goes each way: its peak arrives at d/c.
        let measured = d / peak_time(&ts, &vs);
        eprintln!("{el:?} {kind}-wave speed {measured:.5} (expected {speed})");
        assert!(
            (measured / speed - 1.0).abs() < 0.01,
            "{el:?} {kind}: {measured} vs {speed}"
        );
    }
}

/// Total energy of a frozen-φ run sampled every step: (max − min)/mean.
fn energy_spread(element: Element, dt_factor: f64) -> f64 {
    let (mut st, mut s) = elastic_problem_on(element, 20.0, 20.0, 0.25, dt_factor);
    let g = s.grid;
    for i in 0..g.nx {
        for j in 0..g.ny {
            let (x, y) = (g.x(i) - 10.0, g.y(j));
            let a = g.idx(i, j);
            let b = 2e-3 * (-(x * x + y * y) / 4.0).exp();
            s.f.ux[a] = b;
            s.f.uy[a] = 0.5 * b;
        }
    }
    let (mut lo, mut hi, mut sum, mut n) = (f64::MAX, f64::MIN, 0.0, 0.0);
    while s.t < 15.0 {
        let e = st.step(&mut s);
        let tot = e.elastic + e.kinetic;
        lo = lo.min(tot);
        hi = hi.max(tot);
        sum += tot;
        n += 1.0;
    }
    (hi - lo) / (sum / n)
}

#[test]
fn frozen_phi_energy_error_is_bounded_and_second_order_in_dt() {
    for el in ELEMENTS {
        let (a, b) = (energy_spread(el, 0.8), energy_spread(el, 0.4));
        assert!(a < 2e-2, "{el:?}: spread {a}");
        let order = (a / b).log2();
        eprintln!(
            "{el:?}: energy spread {a:.3e} at dt_factor 0.8, {b:.3e} at 0.4: order {order:.3}"
        );
        assert!(
            order > 1.8 && order < 2.3,
            "{el:?}: spread {a} → {b}: order {order}"
        );
    }
}

#[test]
fn checkerboard_displacement_has_positive_energy() {
    for (el, (ux, uy)) in ELEMENTS
        .into_iter()
        .flat_map(|el| [(1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, -1.0)].map(|d| (el, d)))
    {
        let (mut st, s) = elastic_problem_on(el, 10.0, 10.0, 0.25, 0.5);
        let g = s.grid;
        let mut c = s.clone();
        for i in 0..g.nx {
            for j in 0..g.ny {
                let sgn = if (i + j) % 2 == 0 { 1e-3 } else { -1e-3 };
                c.f.ux[g.idx(i, j)] = ux * sgn;
                c.f.uy[g.idx(i, j)] = uy * sgn;
            }
        }
        let e = st.step(&mut c).elastic;
        assert!(e > 1e-8, "{el:?}: checkerboard ({ux},{uy}) has energy {e}");
    }
}

/// u_x at the nodes shared by all resolutions (a 1ξ lattice) after t = 2 for grid spacing h. The
/// box is wide enough that no wave reaches an edge (whose corners would spoil the order).
fn smooth_solution(element: Element, h: f64) -> Vec<f64> {
    let (mut st, mut s) = elastic_problem_on(element, 40.0, 40.0, h, 0.4);
    let g = s.grid;
    for i in 0..g.nx {
        for j in 0..g.ny {
            let (x, y) = (g.x(i) - 20.0, g.y(j));
            let a = g.idx(i, j);
            s.f.ux[a] = 1e-3 * (-(x * x + y * y) / 8.0).exp();
            s.f.uy[a] = 1e-3 * (x * y / 8.0) * (-(x * x + y * y) / 8.0).exp();
        }
    }
    // The step is proportional to h; land exactly on t = 2.
    let n = (2.0 / st.p.dt).ceil();
    st.p.dt = 2.0 / n;
    for _ in 0..n as usize {
        st.step(&mut s);
    }
    let k = (1.0 / h).round() as usize;
    let mut out = vec![];
    for i in (0..g.nx).step_by(k) {
        for j in (0..g.ny).step_by(k) {
            out.push(s.f.ux[g.idx(i, j)]);
        }
    }
    out
}

#[test]
fn smooth_elastodynamics_converges_at_second_order_in_h() {
    for el in ELEMENTS {
        let (a, b, c) = (
            smooth_solution(el, 0.5),
            smooth_solution(el, 0.25),
            smooth_solution(el, 0.125),
        );
        let err = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - q).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let (e1, e2) = (err(&a, &c), err(&b, &c));
        // Richardson: with a second-order scheme e(h)/e(h/2) → 4 · (1 − 1/4)/(1 − 1/16)... ≈ 5
        // against h/4.
        let order = ((e1 / e2) * (3.0 / 4.0) / (15.0 / 16.0)).log2();
        eprintln!("{el:?} h-convergence: errors {e1:.3e} {e2:.3e}, order {order:.3}");
        assert!(
            order > 1.8 && order < 2.4,
            "{el:?}: errors {e1:e} {e2:e}: order {order}"
        );
    }
}

fn small_scene(sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scene::from_toml_with_sets("lx = 40\nly = 20\nt_end = 20\n", &sets).unwrap()
}

#[test]
fn output_is_bit_identical_with_one_and_two_threads() {
    for el in ["q1", "p1-alternating"] {
        let element = format!("element={el}");
        let scene = small_scene(&["t_end=6", "w_over_gamma0=2.5", &element]);
        let go = |n| {
            run(
                &scene,
                RunOptions {
                    threads: Some(n),
                    ..Default::default()
                },
                vec![],
            )
            .unwrap()
        };
        let (a, b) = (go(1), go(2));
        assert_eq!(a.state.f, b.state.f, "{el}");
        assert_eq!(a.tips, b.tips, "{el}");
        assert!(a.state.t > 5.9);
    }
}

/// A Slurm worker writes its result as JSON and `collect` reads it back: a run shorter than
/// `tip_every` steps (no tip sample at all) must still have measured its cells, so that no
/// field is left non-finite (JSON null), and the result must read back equal.
#[test]
fn a_run_shorter_than_one_tip_interval_measures_and_round_trips_through_json() {
    let scene = Scene::from_toml_with_sets(
        "lx = 16\nly = 8\nh = 0.5\nfreeze_phi = true\nt_end = 2\n",
        &["observe.tip_every=100".to_string()],
    )
    .unwrap();
    let out = run(&scene, RunOptions::default(), vec![]).unwrap();
    assert!(out.tips.is_empty(), "{} tip samples", out.tips.len());
    assert!(out.result.steps < 100);
    let j = out.result.min_j;
    assert!(j.is_finite() && j > 0.5, "min J = {j}");
    let text = serde_json::to_string(&out.result).unwrap();
    let back: pfrac_solver::RunResult =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
    assert_eq!(serde_json::to_string(&back).unwrap(), text);
}

/// The kinked seed: its last `seed_kink_length` ξ turn by `seed_kink_angle`, its tip stays at
/// x = seed_length·lx, and the part before the kink lies on the axis as a straight seed's does.
#[test]
fn kinked_seed_turns_its_last_part_and_keeps_the_rest_on_the_axis() {
    let sets = |kink: &str| -> Vec<String> {
        ["lx=30", "ly=20", "h=0.25", "noise=0", "seed_kink_length=8"]
            .iter()
            .map(|s| s.to_string())
            .chain([format!("seed_kink_angle={kink}")])
            .collect()
    };
    let state = |kink: &str| {
        let scene = Scene::from_toml_with_sets("", &sets(kink)).unwrap();
        let setup = Setup::new(&scene).unwrap();
        let grid = Grid::new((30.0 / 0.25) as usize + 1, (20.0 / 0.25) as usize + 1, 0.25);
        State::initial(&scene, grid, setup.eps0)
    };
    let (kinked, straight) = (state("30"), state("0"));
    let g = kinked.grid;
    let phi = |s: &State, x: f64, y: f64| {
        s.f.phi[g.idx(
            (x / g.h).round() as usize,
            ((y - g.y(0)) / g.h).round() as usize,
        )]
    };
    let x_seed = 10.0; // lx / 3
    let (sin, cos) = 30f64.to_radians().sin_cos();
    // Half way along the kink: broken above the axis, intact at its mirror image.
    let (xm, ym) = (x_seed - 4.0 * cos, 4.0 * sin);
    assert!(phi(&kinked, xm, ym) < 0.05, "{}", phi(&kinked, xm, ym));
    assert!(phi(&kinked, xm, -ym) > 0.95, "{}", phi(&kinked, xm, -ym));
    // The tip is at x_seed, y = 8 sin 30° = 4: broken there, intact 3 ξ beyond it.
    assert!(phi(&kinked, x_seed, 4.0) < 0.05);
    assert!(phi(&kinked, x_seed + 3.0, 4.0) > 0.95);
    assert!(phi(&straight, x_seed, 4.0) > 0.95);
    // Well before the kink the two seeds are the same band (within 1.8 ξ of the axis; farther
    // out the kink is the nearer part of the seed).
    for j in (0..g.ny).filter(|&j| g.y(j).abs() < 1.8) {
        let a = g.idx(8, j);
        assert!(
            (kinked.f.phi[a] - straight.f.phi[a]).abs() < 1e-12,
            "row {j}"
        );
    }
}

#[test]
fn crack_does_not_advance_below_threshold_and_runs_above() {
    // A damped relaxation with φ frozen lets the seed open quasi-statically first; without it
    // the sudden release of the pre-strained seed pushes its tip on by about 2ξ, and the waves
    // left ringing in so small a box make it creep. Both elements: the threshold is the
    // continuum's, not the lattice's.
    for el in ["q1", "p1-alternating"] {
        let element = format!("element={el}");
        let below = run(
            &small_scene(&["w_over_gamma0=0.9", "relax_time=15", &element]),
            RunOptions::default(),
            vec![],
        )
        .unwrap();
        let above = run(
            &small_scene(&["w_over_gamma0=2.0", "relax_time=15", &element]),
            RunOptions::default(),
            vec![],
        )
        .unwrap();
        let advance = |o: &pfrac_solver::RunOutput| {
            o.tips.last().unwrap().x_tip - o.tips.first().unwrap().x_tip
        };
        assert_eq!(below.result.status, Status::Completed, "{el}");
        assert_eq!(above.result.status, Status::Completed, "{el}");
        let late = |o: &pfrac_solver::RunOutput| {
            let t = o.tips.last().unwrap();
            let k = o.tips.iter().position(|s| s.t >= 0.5 * t.t).unwrap();
            (t.x_tip - o.tips[k].x_tip) / (t.t - o.tips[k].t)
        };
        eprintln!(
            "{el}: advance {:.3} at W/Γ0 0.9 (late speed {:.4}), {:.2} at 2.0",
            advance(&below),
            late(&below),
            advance(&above)
        );
        assert!(
            advance(&below) < 0.25,
            "{el}: advanced {} at W/Γ0 = 0.9",
            advance(&below)
        );
        assert!(
            late(&below).abs() < 0.01,
            "{el}: still moving at {} at W/Γ0 = 0.9",
            late(&below)
        );
        assert!(
            advance(&above) > 8.0,
            "{el}: advanced only {} at W/Γ0 = 2.0",
            advance(&above)
        );
    }
}

// ---- The failure modes of SPEC §9, each with the mechanism that handles it. ----

/// Asserts that the run `name` completed with intact material's least det F above `min_j`.
fn assert_ran_through(name: &str, o: &pfrac_solver::RunOutput, min_j: f64) {
    assert_eq!(
        o.result.status,
        Status::Completed,
        "{name}: {:?}",
        o.result.reason
    );
    assert!(
        o.result.min_j > min_j,
        "{name}: intact min J {}",
        o.result.min_j
    );
}

#[test]
fn crack_face_nodes_get_quadrature_lumped_mass_and_the_open_seed_is_stable() {
    // The seed's centre nodes have φ = 0, so a nodal lumping g(φ_a)A_a gives them no mass at all;
    // the quadrature lumping gives them the mass of the partly intact material around them.
    // The floor is lowered to the prototype's 1e-4 so that it cannot be what gives the mass.
    let scene = small_scene(&[
        "freeze_phi=true",
        "w_over_gamma0=2.5",
        "t_end=30",
        "g_floor=1e-4",
        "drag_gamma=20",
    ]);
    let out = run(&scene, RunOptions::default(), vec![]).unwrap();
    assert_ran_through("open seed", &out, 0.5);
    let g = out.state.grid;
    let centre = g.idx(10, (g.ny - 1) / 2);
    assert_eq!(out.state.f.phi[centre], 0.0);
    assert!(
        out.state.f.mass[centre] > 10.0 * scene.g_floor * g.area(10, 0),
        "{}",
        out.state.f.mass[centre]
    );
}

/// The smallest det F over all cells, broken ones included, that the run's tip log saw.
fn least_j_of_any_cell(out: &pfrac_solver::RunOutput) -> f64 {
    out.tips
        .iter()
        .map(|t| t.min_j)
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn inverted_broken_cells_stay_stable_with_any_regularisation_of_the_band() {
    // The broken band's cells invert (det F < 0) as the crack opens. NH's J⁻² continued below
    // j_ext by a quadratic, whose tangent grows as 48|F|², lets a light node run away under a bare
    // mass floor (1e-4, no drag) and crush a cell within a few time units here, which is why
    // SPEC §9 adds the drag and we the 5% floor. On the tangent line the law stays
    // as stiff as intact material at most (material.rs), and every choice runs through.
    let go = |extra: &[&str]| {
        let mut sets = vec!["t_end=20"];
        sets.extend_from_slice(extra);
        run(&small_scene(&sets), RunOptions::default(), vec![]).unwrap()
    };
    let bare = go(&["g_floor=1e-4", "drag_gamma=0"]);
    let drag = go(&["g_floor=1e-4", "drag_gamma=20"]);
    let floor = go(&[]);
    for (name, o) in [
        ("bare floor", &bare),
        ("drag", &drag),
        ("5% mass floor", &floor),
    ] {
        assert_ran_through(name, o, 0.5);
    }
    // The bare floor is the case that diverged: its broken cells do invert (the drag keeps them
    // from it), so the continuation is what is exercised.
    assert!(
        least_j_of_any_cell(&bare) < 0.0,
        "no broken cell inverted under the bare floor: the extension was not exercised"
    );
    assert_eq!(
        floor.result.observables.energy.as_ref().map(|e| e.drag),
        Some(0.0),
        "the default has no drag"
    );
}

#[test]
fn fine_grid_broken_band_is_stable_with_the_drag_and_the_mass_floor() {
    // At h = 0.125, with the quadratic continuation of J⁻², SPEC §9's drag cure failed at t ≈ 34
    // (a light tip node, m/A ≈ 0.03, flung at > 10 c_s crushed a cell) while the 5% mass floor
    // ran through. With the tangent-line continuation both hold.
    let sets = ["h=0.125", "t_end=40"];
    let drag = run(
        &small_scene(&[sets[0], sets[1], "g_floor=1e-4", "drag_gamma=20"]),
        RunOptions::default(),
        vec![],
    )
    .unwrap();
    let floor = run(&small_scene(&sets), RunOptions::default(), vec![]).unwrap();
    for (name, o) in [("drag", &drag), ("5% mass floor", &floor)] {
        assert_ran_through(name, o, 0.3);
    }
}

#[test]
fn irreversibility_keeps_the_seed_from_healing() {
    // Below threshold the seed would heal and vanish (φ recovers); with φ < ½ held it stays.
    let kept = run(
        &small_scene(&["w_over_gamma0=0.5", "t_end=10"]),
        RunOptions::default(),
        vec![],
    )
    .unwrap();
    let healed = run(
        &small_scene(&["w_over_gamma0=0.5", "t_end=10", "irreversible=false"]),
        RunOptions::default(),
        vec![],
    )
    .unwrap();
    assert!(kept.result.x_tip.is_some_and(|x| x > 12.0));
    assert!(
        healed.result.x_tip.is_none(),
        "seed still there: {:?}",
        healed.result.x_tip
    );
    // With a lower threshold only the broken core is held: the seed stays, its flanks heal
    // (measured: Σ(1 − φ) 329 against 341, held node-steps 68k against 113k).
    let core = run(
        &small_scene(&["w_over_gamma0=0.5", "t_end=10", "irreversible_below=0.05"]),
        RunOptions::default(),
        vec![],
    )
    .unwrap();
    let deficit = |o: &pfrac_solver::RunOutput| o.state.f.phi.iter().map(|p| 1.0 - p).sum::<f64>();
    assert!(core.result.x_tip.is_some_and(|x| x > 12.0));
    assert!(
        deficit(&core) < 0.98 * deficit(&kept) && 4 * core.result.healed < 3 * kept.result.healed,
        "Σ(1 − φ): {} with the core held, {} with φ < ½ held; held node-steps {} and {}",
        deficit(&core),
        deficit(&kept),
        core.result.healed,
        kept.result.healed
    );
}

#[test]
fn stiffening_laws_stay_stable_with_the_adaptive_step() {
    // SVK and TNH stiffen in the opened band; the adaptive Δt and mass scaling keep them stable.
    for m in ["saint-venant-kirchhoff", "truncated-neo-hookean"] {
        let scene = small_scene(&[
            &format!("material=\"{m}\""),
            "t_end=15",
            "w_over_gamma0=2.0",
        ]);
        let out = run(&scene, RunOptions::default(), vec![]).unwrap();
        assert_eq!(
            out.result.status,
            Status::Completed,
            "{m}: {:?}",
            out.result.reason
        );
        assert!(
            out.result.dt_min < out.result.dt,
            "{m}: the step never adapted"
        );
    }
}

#[test]
fn a_fixed_dt_above_the_limit_is_refused_by_name() {
    let scene = small_scene(&["dt=0.5"]);
    let e = Setup::new(&scene).unwrap_err();
    assert!(e.to_string().starts_with("dt = 0.5"), "{e}");
}

#[test]
fn committed_scene_files_parse_and_validate() {
    // The scene and campaign files under sweeps/ are run by hand from the docs: they must stay
    // valid as keys change. A file with `[axes]` is a campaign: every job of it must expand.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sweeps");
    let mut n = 0;
    for dir in ["convergence", "validation", "paper"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap().flatten() {
            let p = e.path();
            if p.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            if text.parse::<toml::Table>().unwrap().contains_key("axes") {
                let c = pfrac_sweep::Campaign::from_file(&p)
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                let jobs = pfrac_sweep::expand(&c)
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
                    .jobs;
                assert_eq!(jobs.len(), c.size(), "{}", p.display());
                continue;
            }
            let scene = Scene::from_toml_with_sets(&text, &[])
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            scene
                .validate()
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 9, "found only {n} scene files");
}

/// Kinetic energy of the node columns with x < `x1`.
fn kinetic_left_of(o: &pfrac_solver::RunOutput, x1: f64) -> f64 {
    let (f, g) = (&o.state.f, o.state.grid);
    let mut k = 0.0;
    for i in (0..g.nx).take_while(|&i| g.x(i) < x1) {
        for j in 0..g.ny {
            let a = g.idx(i, j);
            k += 0.5 * (f.px[a] * f.px[a] + f.py[a] * f.py[a]) / f.mass[a];
        }
    }
    k
}

#[test]
fn sponge_absorbs_the_wake_and_books_it_as_leaving_the_box() {
    // Sliding grips: their strip sheds P waves at every appended column (docs/validation.md),
    // a loud wake for the layer to absorb; clamped grips leave a quieter one.
    let base = ["w_over_gamma0=2.0", "t_end=60", "grips=\"sliding\""];
    let go = |extra: &[&str]| {
        let sets: Vec<&str> = base.iter().chain(extra).copied().collect();
        run(&small_scene(&sets), RunOptions::default(), vec![]).unwrap()
    };
    let (bare, sponged) = (go(&[]), go(&["sponge_left=8", "sponge_right=8"]));
    for o in [&bare, &sponged] {
        assert_eq!(o.result.status, Status::Completed);
    }
    // The ringing wake behind the tip is absorbed in the layer.
    let (kb, ks) = (kinetic_left_of(&bare, 6.0), kinetic_left_of(&sponged, 6.0));
    assert!(
        ks < 0.3 * kb,
        "kinetic energy in the left 6 ξ: {ks} with the sponge, {kb} without"
    );
    // The absorbed energy is in the ledger (as energy that left the box): the total stays put.
    let drift = |o: &pfrac_solver::RunOutput| {
        let (a, b) = (o.tips.first().unwrap(), o.tips.last().unwrap());
        (b.total - a.total).abs() / (b.injected - a.injected).max(a.total.abs())
    };
    assert!(
        drift(&sponged) < 0.05,
        "ledger drift {} with the sponge",
        drift(&sponged)
    );
    // Far from the tip, it does not change the crack: the layers stop 12 ξ short of it.
    let mean_v = |o: &pfrac_solver::RunOutput| {
        let b = o.tips.last().unwrap();
        let a = o.tips.iter().find(|s| s.t >= b.t - 20.0).unwrap();
        (b.x_tip - a.x_tip) / (b.t - a.t)
    };
    let (vb, vs) = (mean_v(&bare), mean_v(&sponged));
    eprintln!(
        "left 6 ξ kinetic {kb:.4} → {ks:.4}; ledger drift {:.4} → {:.4}; v {vb:.3} → {vs:.3}",
        drift(&bare),
        drift(&sponged)
    );
    assert!(
        (vb - vs).abs() < 0.05 * vb,
        "v {vb} without the sponge, {vs} with it"
    );
}

/// Quarter period of the zone-boundary mode u_x ∝ (−1)^i (uniform in y) with `mass_mix` = α:
/// the time of the first kinetic-energy peak.
fn zone_boundary_quarter_period(alpha: f64) -> (f64, f64) {
    let (mut st, mut s) = elastic_problem(10.0, 10.0, 0.25, 0.05);
    st.p.mass_mix = alpha;
    let g = s.grid;
    for i in 0..g.nx {
        for j in 0..g.ny {
            s.f.ux[g.idx(i, j)] = if i % 2 == 0 { 1e-4 } else { -1e-4 };
        }
    }
    let (mut ts, mut ks, mut es) = (vec![], vec![], vec![]);
    while s.t < 1.0 {
        let e = st.step(&mut s);
        ts.push(s.t);
        ks.push(e.kinetic);
        es.push(e.elastic);
    }
    let k = (1..ks.len() - 1)
        .find(|&k| ks[k] >= ks[k - 1] && ks[k] > ks[k + 1])
        .unwrap();
    let spread = es.iter().cloned().fold(f64::MIN, f64::max) / es[0];
    (peak_time(&ts[..k + 2], &ks[..k + 2]), spread)
}

#[test]
fn mass_mix_speeds_up_the_shortest_waves_as_a_consistent_mass_would() {
    // A step α towards the consistent mass multiplies ω² of the mode uniform in y and
    // alternating in x by 1 + 2α/3 (the stencil [1 4 1]/6 gives it 1/3 of its lumped mass).
    let (t0, e0) = zone_boundary_quarter_period(0.0);
    let (t1, e1) = zone_boundary_quarter_period(1.0);
    let ratio = t0 / t1;
    eprintln!("quarter periods {t0:.4} (lumped) {t1:.4} (mass_mix 1): ω ratio {ratio:.3}");
    // (Measured: 1.268, 2% below; the mode is not exactly an eigenmode next to the edges.)
    assert!(
        (ratio - (1.0f64 + 2.0 / 3.0).sqrt()).abs() < 0.03,
        "ω ratio {ratio}"
    );
    // The elastic energy never exceeds its start by more than the step's error: stable.
    assert!(e0 < 1.05 && e1 < 1.05, "elastic energy peaks {e0} {e1}");
}

/// Sliding grips and a traction-free left edge leave no cross-section a net force along x, so the
/// pre-strained strip u = (0, ε₀y) (σ_xx ≠ 0) is not in equilibrium: relaxed with φ frozen, it
/// contracts along x and holds about 3/4 of W (0.78 for NH at ε₀ 0.21), while clamped grips
/// (u_x = 0 on them) hold it where it is, with all of W. (A 0.8 ξ seed at the left edge, so the
/// strip is intact.)
#[test]
fn clamped_grips_hold_the_prestrained_strip_and_sliding_grips_let_it_contract() {
    let go = |grips: &str| {
        let scene = Scene::from_toml_with_sets(
            "lx = 32\nly = 8\nh = 0.5\nfreeze_phi = true\nseed_length = 0.025\nseed_kink_length = 0.5\nrelax_time = 600\n\
             t_end = 0.5\nw_over_gamma0 = 2.0\n",
            &[
                format!("grips = \"{grips}\""),
                "observe.tip_every = 1".to_string(),
            ],
        )
        .unwrap();
        let out = run(&scene, RunOptions::default(), vec![]).unwrap();
        let w_box = scene.w_over_gamma0 * scene.gamma0() * scene.lx;
        let held = out.tips.last().unwrap().elastic / w_box;
        let (f, g) = (&out.state.f, out.state.grid);
        let ux_mid = f.ux[g.idx(g.nx / 2, g.ny / 2)];
        eprintln!("{grips}: holds {held} of W, u_x(16, 0) = {ux_mid}");
        (held, ux_mid, out.setup.eps0)
    };
    let (held_s, ux_s, eps0) = go("sliding");
    let (held_c, ux_c, _) = go("clamped");
    // σ_xx = 0 contracts the strip by ≈ ε₀/2 towards the held right edge: u_x ≈ ε₀/2 · 16 ξ mid-box.
    assert!(
        ux_s > 0.3 * eps0 * 16.0,
        "sliding: u_x(16, 0) = {ux_s}, ε₀ = {eps0}"
    );
    assert!(
        (0.70..0.85).contains(&held_s),
        "sliding grips hold {held_s} of W"
    );
    // Only the free left edge relaxes, within a few L_y of it.
    assert!(
        ux_c.abs() < 0.02 * eps0 * 16.0,
        "clamped: u_x(16, 0) = {ux_c}"
    );
    assert!(held_c > 0.93, "clamped grips hold {held_c} of W");
}

/// `pfrac bench` (issue 6) prints one JSON line per material and thread count with the fields the
/// issue names, and refuses to report a run that stopped before its timed steps were done (each
/// step after the stop returns at once: the figure would be the speed of doing nothing).
#[test]
fn bench_prints_one_line_per_case_and_never_times_a_stopped_run() {
    let bench = |extra: &[&str]| {
        std::process::Command::new(crate::common::pfrac())
            .args(["bench", "--material", "nh", "--material", "linear"])
            .args(["--threads", "1", "--nx", "33", "--ny", "33"])
            .args([
                "--steps",
                "5",
                "--repeats",
                "2",
                "--warmup",
                "1",
                "--no-stream",
                "--no-peak",
            ])
            .args(extra)
            .output()
            .expect("pfrac runs")
    };
    let out = bench(&[]);
    assert!(out.status.success(), "{}", crate::common::text(&out.stderr));
    let lines: Vec<serde_json::Value> = crate::common::text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert_eq!(lines.len(), 2);
    // The default expansion is named where it acts (NH on Q1), and only there.
    for ((l, m), q) in lines
        .iter()
        .zip(["neo-hookean", "linear"])
        .zip(["expanded", "gauss"])
    {
        assert_eq!(l["material"], m);
        assert_eq!(l["quadrature"], q, "the default, {m}");
        assert_eq!(
            (l["threads"].as_u64(), l["nx"].as_u64()),
            (Some(1), Some(33))
        );
        assert_eq!((l["ny"].as_u64(), l["steps"].as_u64()), (Some(33), Some(5)));
        let (s, rate) = (
            l["seconds"].as_f64().unwrap(),
            l["mcells_per_s"].as_f64().unwrap(),
        );
        assert!(
            s > 0.0 && (rate - 32.0 * 32.0 * 5.0 / s / 1e6).abs() < 1e-9 * rate,
            "{l}"
        );
    }
    // The Gauss points on request, for every law.
    let out = bench(&["--set", "quadrature=gauss"]);
    assert!(out.status.success(), "{}", crate::common::text(&out.stderr));
    let q: Vec<String> = crate::common::text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["quadrature"].to_string())
        .collect();
    assert_eq!(q, ["\"gauss\"", "\"gauss\""]);
    // t_end inside the timed steps: refused, with when and why.
    let out = bench(&["--set", "t_end=1.2"]);
    let err = crate::common::text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("the run stopped at t = 1.2 (t_end)"), "{err}");
    assert!(out.stdout.is_empty(), "no figure for a stopped run");
}

/// `pfrac bench --scene FILE --pair-uniform` steps a graded scene and the same on uniform rows,
/// one line each and their ratios, with the lane throughputs and each line's arithmetic bound;
/// the built-in box checks `--set` keys against the box it runs (a band wider than the default
/// 40 ξ box allows is fine in a taller one).
#[test]
fn bench_pairs_a_graded_scene_with_its_uniform_rows() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("graded.toml");
    std::fs::write(
        &file,
        "lx = 30.0\nly = 40.0\nh = 0.5\nh_far = 1.0\ngrading = 1.1\nfine_band = 10.0\n\
         w_over_gamma0 = 2.5\nt_end = 800.0\n",
    )
    .unwrap();
    let run = |args: &[&str]| {
        let out = std::process::Command::new(crate::common::pfrac())
            .arg("bench")
            .args(["--threads", "1", "--steps", "3", "--repeats", "2"])
            .args(["--warmup", "0.5", "--no-stream"])
            .args(args)
            .output()
            .expect("pfrac runs");
        assert!(out.status.success(), "{}", crate::common::text(&out.stderr));
        crate::common::text(&out.stdout)
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("a JSON line"))
            .collect::<Vec<_>>()
    };
    let lines = run(&["--scene", file.to_str().unwrap(), "--pair-uniform"]);
    assert_eq!(lines.len(), 4, "{lines:?}");
    let peak = &lines[0]["lane_ops_per_s"];
    for k in ["add", "mul", "add_mul", "div", "sqrt"] {
        assert!(peak[k].as_f64().unwrap() > 1e6, "{peak}");
    }
    let (g, u, r) = (&lines[1], &lines[2], &lines[3]);
    assert_eq!(
        (g["variant"].as_str(), u["variant"].as_str()),
        (Some("graded"), Some("uniform"))
    );
    let cells = |l: &serde_json::Value| l["cells"].as_f64().unwrap();
    assert_eq!(cells(u), 60.0 * 80.0);
    assert!(cells(g) < cells(u), "{g}");
    assert_eq!(r["cells"].as_f64(), Some(cells(u) / cells(g)));
    for l in [g, u] {
        let per_time = l["wall_s_per_time"].as_f64().unwrap();
        assert_eq!(l["wall_s_to_t_end"].as_f64(), Some(per_time * 800.0));
        let share = l["share_of_bound"].as_f64().unwrap();
        assert!(share > 0.0 && share < 1.5, "{l}");
    }
    // A 25 ξ band needs ly ≥ 58 at h_far 1 (ly/2 − 4 h_far ≥ 25): refused against the default box, not in this one.
    let lines = run(&[
        "--material",
        "nh",
        "--nx",
        "41",
        "--ny",
        "281",
        "--no-peak",
        "--set",
        "h_far=1",
        "--set",
        "grading=1.1",
        "--set",
        "fine_band=25",
    ]);
    assert_eq!(lines.len(), 1);
    assert!(cells(&lines[0]) < 40.0 * 280.0, "graded: {}", lines[0]);
}

#[test]
fn a_scene_with_every_default_ends_in_a_class() {
    // An empty scene file is the default scene. Its final window (window_fraction of t_end)
    // must hold min_window_distance of propagation at the speed the default crack runs, or the
    // classifier can only say inconclusive (t_end = 100 gave 22 ξ < 26).
    let scene = Scene::from_toml_with_sets("", &[]).unwrap();
    assert_eq!(scene, Scene::default());
    let out = run(&scene, RunOptions::default(), vec![]).unwrap();
    let r = &out.result;
    assert_eq!(r.status, Status::Completed, "{:?}", r.reason);
    let outcome = r.observables.outcome.as_deref();
    assert!(
        matches!(
            outcome,
            Some("arrested" | "straight" | "oscillatory" | "tip-split")
        ),
        "{outcome:?}: {:?}",
        r.observables.outcome_reason
    );
}
