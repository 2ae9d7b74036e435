//! The elastodynamic scheme with φ frozen, on both elements: wave speeds, energy conservation and
//! its order in Δt, positive energy, second-order convergence in h, and the mass mix.

use super::*;

#[path = "../../crates/solver/src/numerics/wave_checks.rs"]
mod wave_checks;
use wave_checks::{peak_time, pulse, spread};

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
            let a = g.idx(i, j);
            (s.f.ux[a], s.f.uy[a]) = pulse(g.x(i) - 10.0, g.y(j));
        }
    }
    spread(std::iter::from_fn(|| {
        (s.t < 15.0).then(|| {
            let e = st.step(&mut s);
            e.elastic + e.kinetic
        })
    }))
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
