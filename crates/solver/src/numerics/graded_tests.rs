//! Tests of the numerics on graded rows: the kernel's forces against the discrete energy's
//! gradient on stretched cells, wave speeds and energy conservation across the grading, and the
//! fraction of a pulse's energy the grading reflects.

use crate::model::grading::graded_rows;
use crate::model::material::{Linear, Material, NeoHookean};
use crate::numerics::grid::Grid;
use crate::numerics::state::State;
use crate::numerics::stepper::{StepParams, Stepper};
use crate::numerics::wave_checks::{peak_time, pulse, spread};
use crate::tensor::Mat2;

/// The unit-test patches' step parameters ([`crate::numerics::stepper::tests::params`]) with φ
/// frozen, without the drag and the mass scaling.
fn params(dt: f64) -> StepParams {
    StepParams {
        freeze_phi: true,
        drag_gamma: 0.0,
        mass_scaling: false,
        ..crate::numerics::stepper::tests::params(dt)
    }
}

/// The kernel's forces are −∂U/∂u of the energy it measures, on a grid whose rows grow by 1.25
/// per row out of the band: from p = 0 one step gives p = Δt f(uⁿ) and measures U(uⁿ), so the
/// forces are checked against central differences of U at nodes in the band, in the grading
/// and in the coarse rows, for NH with φ varying (so g(φ) weights the points) and on cells
/// where the law is strongly nonlinear.
#[test]
fn forces_are_the_energy_gradient_on_stretched_cells() {
    let y = graded_rows(0.25, 16.0, 2.0, 1.0, 1.25);
    let grid = Grid::with_rows(13, 0.25, y);
    assert!(grid.graded() && grid.ny > 20);
    let dt = 1e-3;
    let mut s = State::intact(grid, 0.0);
    for i in 0..grid.nx {
        for j in 0..grid.ny {
            let (x, y) = (grid.x(i), grid.y(j));
            let a = grid.idx(i, j);
            s.f.ux[a] = 0.08 * (0.9 * x + 0.3 * y).sin() + 0.02 * y;
            s.f.uy[a] = 0.06 * (0.5 * x - 0.7 * y).cos() + 0.05 * y;
            s.f.phi[a] = 0.55 + 0.45 * (0.4 * x + 0.25 * y).cos();
        }
    }
    let energy_and_forces = |s: &State| {
        let mut st = Stepper::new(NeoHookean, params(dt), grid);
        let mut s2 = s.clone();
        let stats = st.step(&mut s2);
        let fx: Vec<f64> = s2.f.px.iter().map(|p| p / dt).collect();
        let fy: Vec<f64> = s2.f.py.iter().map(|p| p / dt).collect();
        (stats.elastic, fx, fy)
    };
    let (_, fx, fy) = energy_and_forces(&s);
    let fmax = fx.iter().chain(&fy).fold(0.0f64, |m, f| m.max(f.abs()));
    let eps = 1e-6;
    let mut checked = 0;
    // Interior nodes (the edges' components are held): band rows, the grading, coarse rows.
    for j in [
        grid.ny / 2,
        grid.ny / 2 + 8,
        grid.ny / 2 + 10,
        grid.ny / 2 + 12,
        grid.ny - 3,
        2,
        5,
    ] {
        for i in [3, 6] {
            let a = grid.idx(i, j);
            for comp in 0..2 {
                let du = |d: f64| {
                    let mut t = s.clone();
                    if comp == 0 {
                        t.f.ux[a] += d;
                    } else {
                        t.f.uy[a] += d;
                    }
                    energy_and_forces(&t).0
                };
                let fd = -(du(eps) - du(-eps)) / (2.0 * eps);
                let f = if comp == 0 { fx[a] } else { fy[a] };
                assert!(
                    (fd - f).abs() < 1e-6 * fmax,
                    "node ({i}, {j}) dy {:.3}/{:.3}, component {comp}: −∂U/∂u {fd:.9e}, force {f:.9e}",
                    grid.dy(j - 1),
                    grid.dy(j)
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 28);
}

/// A box of linear material on graded rows, φ frozen, at rest and unstrained.
fn elastic_box(lx: f64, y: Vec<f64>, h: f64, dt_factor: f64) -> (Stepper<Linear>, State) {
    let grid = Grid::with_rows((lx / h).round() as usize + 1, h, y);
    let dt = dt_factor * grid.h_min() / 5.0f64.sqrt();
    let mut p = params(dt);
    p.dt_prev = 0.0;
    (Stepper::new(Linear, p, grid), State::intact(grid, 0.0))
}

/// P waves along x keep c_d = 2 in the coarse rows (columns stay at h), and S waves along y
/// cross the grading at c_s = 1: a pulse from the band's centre reaches a probe beyond the
/// grading, in rows of spacing h_far, at the time c_s = 1 gives.
#[test]
fn wave_speeds_hold_on_graded_rows() {
    let h = 0.25;
    let y = graded_rows(h, 80.0, 6.0, 1.0, 1.1);
    // P along x, on a coarse row.
    let (mut st, mut s) = elastic_box(60.0, y.clone(), h, 0.5);
    let g = s.grid;
    let jc = (0..g.ny).find(|&j| g.y(j) >= 25.0).unwrap();
    assert!(g.dy(jc) > 0.9, "{}", g.dy(jc));
    let (c, w, a) = (30.0, 1.5, 1e-3);
    for i in 0..g.nx {
        for j in 0..g.ny {
            s.f.ux[g.idx(i, j)] = a * (-((g.x(i) - c) / w).powi(2)).exp();
        }
    }
    let d = 12.0;
    let probe = g.idx(((c + d) / h).round() as usize, jc);
    let (mut ts, mut vs) = (vec![], vec![]);
    while s.t < 1.6 * d / 2.0 {
        st.step(&mut s);
        ts.push(s.t);
        vs.push(s.f.ux[probe]);
    }
    let cp = d / peak_time(&ts, &vs);
    eprintln!(
        "graded: P speed along x on a row of spacing {:.3}: {cp:.5}",
        g.dy(jc)
    );
    assert!((cp / 2.0 - 1.0).abs() < 0.01, "{cp}");
    // S along y, from the band across the grading (band edge 6, h_far from y ≈ 14.5), a pulse
    // wide enough that the coarse rows' own dispersion (group velocity 1 − (k h_far)²/8) stays
    // well below the tolerance.
    let (mut st, mut s) = elastic_box(60.0, y, h, 0.5);
    let g = s.grid;
    let w = 6.0;
    for i in 0..g.nx {
        for j in 0..g.ny {
            s.f.ux[g.idx(i, j)] = a * (-(g.y(j) / w).powi(2)).exp();
        }
    }
    let jp = (0..g.ny).min_by(|&p, &q| (g.y(p) - 24.0).abs().total_cmp(&(g.y(q) - 24.0).abs()));
    let jp = jp.unwrap();
    let d = g.y(jp);
    let probe = g.idx(g.nx / 2, jp);
    let (mut ts, mut vs) = (vec![], vec![]);
    while s.t < 1.4 * d {
        st.step(&mut s);
        ts.push(s.t);
        vs.push(s.f.ux[probe]);
    }
    let cs = d / peak_time(&ts, &vs);
    eprintln!("graded: S speed along y from the band to y = {d:.2}: {cs:.5}");
    assert!((cs - 1.0).abs() < 0.01, "{cs}");
}

/// Σ_q w_q e(H_q) of the linear law over cell rows `rows` of cell columns `cols`, plus
/// ½|p|²/m of the nodes of the same node rows and columns: the energy held there.
fn energy_in(s: &State, cols: std::ops::Range<usize>, rows: std::ops::Range<usize>) -> f64 {
    let g = s.grid;
    let qs = g.row_quadratures();
    let f = &s.f;
    let mut e = 0.0;
    for c in cols.clone() {
        for r in rows.clone() {
            let q = Grid::quad_row(&qs, r);
            let a0 = g.idx(c, r);
            let ids = [a0, a0 + g.ny, a0 + 1, a0 + g.ny + 1];
            for k in 0..4 {
                let mut hm = Mat2::ZERO;
                for (a, &id) in ids.iter().enumerate() {
                    hm.xx += q.gx[k][a] * f.ux[id];
                    hm.xy += q.gy[k][a] * f.ux[id];
                    hm.yx += q.gx[k][a] * f.uy[id];
                    hm.yy += q.gy[k][a] * f.uy[id];
                }
                e += q.w * Linear.energy(hm);
            }
            let a = g.idx(c, r);
            e += 0.5 * (f.px[a] * f.px[a] + f.py[a] * f.py[a]) / f.mass[a];
        }
    }
    e
}

/// A one-way pulse travelling up from the band's centre, u = f(y − ct), v = −c f′: the
/// fraction of its energy found back in the band once everything the grading returns has
/// come back, in the middle columns (the free left and held right edges send their own waves,
/// which do not reach them in time). `kind` "s": u_x (c = 1); "p": u_y (c = 2). `grading`
/// None: the uniform grid, whose figure is the measurement's floor (the launch is one-way to
/// second order only).
fn reflected_fraction(kind: &str, grading: Option<f64>, sigma: f64) -> f64 {
    let (h, band, far, ly) = (0.25, 10.0, 1.0, 160.0);
    let y = match grading {
        Some(gr) => graded_rows(h, ly, band, far, gr),
        None => (0..=(ly / h) as usize)
            .map(|j| j as f64 * h - 0.5 * ly)
            .collect(),
    };
    let lx = 300.0;
    let (mut st, mut s) = elastic_box(lx, y, h, 0.5);
    let g = s.grid;
    let c = if kind == "s" { 1.0 } else { 2.0 };
    let (y0, a) = (2.0, 1e-3);
    // The grading ends where the spacing reaches h_far.
    let y_far = (0..g.ny - 1)
        .find(|&r| g.y(r) > 0.0 && g.dy(r) >= 0.999 * far)
        .map_or(band, |r| g.y(r));
    let y_cut = band - 2.0;
    for i in 0..g.nx {
        for j in 0..g.ny {
            let z = (g.y(j) - y0) / sigma;
            let u = a * (-z * z).exp();
            // v = −c f′(y − y0), f′ = −2z/σ f.
            let v = c * 2.0 * z / sigma * u;
            let k = g.idx(i, j);
            let m = g.area(i, j);
            if kind == "s" {
                s.f.ux[k] = u;
                s.f.px[k] = m * v;
            } else {
                s.f.uy[k] = u;
                s.f.py[k] = m * v;
            }
        }
    }
    let cols = (g.nx / 2 - 20)..(g.nx / 2 + 20);
    let below = |s: &State| {
        let rows_lo = 0..(0..g.ny).find(|&j| g.y(j) >= y_cut).unwrap();
        energy_in(s, cols.clone(), rows_lo)
    };
    let all = |s: &State| energy_in(s, cols.clone(), 0..g.ny - 1);
    let e0 = all(&s);
    // Back below y_cut: the front (3σ ahead) to y_far and back, plus the pulse's length.
    let t_end = ((y_far - y0) + (y_far - y_cut) + 6.0 * sigma) / c;
    assert!(
        t_end < (0.5 * lx - 20.0 * h) / 2.0 - 5.0,
        "the edges' waves arrive first"
    );
    assert!(
        c * t_end < 0.5 * ly - y0 + 0.5 * ly - y_cut,
        "the grip's echo arrives first"
    );
    while s.t < t_end {
        st.step(&mut s);
    }
    below(&s) / e0
}

/// The reflection at the grading, printed against the grading for S and P pulses of width
/// σ = 2 and 4 ξ, and bounded: under 10⁻³ of the energy at 1.1 for σ = 2 ξ (S), and growing
/// with the grading.
#[test]
fn the_grading_reflects_a_small_fraction_of_a_pulse() {
    let mut at = std::collections::HashMap::new();
    for kind in ["s", "p"] {
        for sigma in [2.0, 4.0] {
            let floor = reflected_fraction(kind, None, sigma);
            let mut line = format!("{kind} σ {sigma}: uniform {floor:.2e}");
            for gr in [1.05, 1.1, 1.25] {
                let r = reflected_fraction(kind, Some(gr), sigma);
                line += &format!(", {gr} {r:.2e}");
                at.insert((kind, sigma as u32, (gr * 100.0) as u32), r);
            }
            eprintln!("reflected energy fraction, {line}");
        }
    }
    let s2 = |g| at[&("s", 2, g)];
    assert!(s2(110) < 1e-3, "{}", s2(110));
    assert!(s2(125) > s2(105), "{} vs {}", s2(125), s2(105));
}

/// Energy is conserved on graded rows with φ frozen: a pulse that crosses the grading keeps
/// the total (elastic + kinetic) within a small spread, second order in Δt.
#[test]
fn energy_is_conserved_across_the_grading() {
    let spread = |dt_factor: f64| {
        let y = graded_rows(0.25, 40.0, 4.0, 1.0, 1.25);
        let (mut st, mut s) = elastic_box(20.0, y, 0.25, dt_factor);
        let g = s.grid;
        for i in 0..g.nx {
            for j in 0..g.ny {
                let a = g.idx(i, j);
                (s.f.ux[a], s.f.uy[a]) = pulse(g.x(i) - 10.0, g.y(j) - 2.0);
            }
        }
        spread(std::iter::from_fn(|| {
            (s.t < 15.0).then(|| {
                let e = st.step(&mut s);
                e.elastic + e.kinetic
            })
        }))
    };
    let (a, b) = (spread(0.8), spread(0.4));
    let order = (a / b).log2();
    eprintln!("graded: energy spread {a:.3e} at dt_factor 0.8, {b:.3e} at 0.4: order {order:.3}");
    assert!(a < 2e-2, "spread {a}");
    assert!(
        order > 1.8 && order < 2.3,
        "spread {a} → {b}: order {order}"
    );
}

/// The graded kernel on rows that happen to be uniform steps to the uniform kernel's bits: the
/// band of a graded grid computes as a uniform grid does (its spacings are exactly h), with the
/// φ sub-steps, the quiet blocks and the expanded quadrature all acting on a running crack.
#[test]
fn graded_rows_at_spacing_h_step_to_the_uniform_bits() {
    use crate::model::scene::Scene;
    use crate::model::setup::Setup;
    let sets = [
        "lx=16",
        "ly=8",
        "h=0.25",
        "quadrature=\"expanded\"",
        "w_over_gamma0=2.5",
    ]
    .map(String::from);
    let scene = Scene::from_toml_with_sets("", &sets).unwrap();
    let setup = Setup::new(&scene).unwrap();
    let uniform = Grid::new(setup.nx, setup.ny, scene.h);
    let graded = Grid::with_rows(
        setup.nx,
        scene.h,
        (0..setup.ny).map(|j| uniform.y(j)).collect(),
    );
    assert!(graded.graded() && !uniform.graded() && graded != uniform);
    let go = |grid: Grid| {
        let mut st = Stepper::new(
            NeoHookean,
            crate::simulation::step_params(&scene, &setup),
            grid,
        );
        let mut s = State::initial(&scene, grid, setup.eps0);
        let mut elastic = Vec::new();
        for _ in 0..300 {
            elastic.push(st.step(&mut s).elastic);
        }
        (s.f, elastic)
    };
    let (a, b) = (go(uniform), go(graded));
    assert!(a.0.phi.iter().any(|&p| p < 0.5));
    assert!(a.0 == b.0, "the fields differ");
    assert_eq!(a.1, b.1);
}

/// A graded run and its uniform twin start from the same seed and noise: every node of the
/// fine band has the φ of the uniform grid's node at its place.
#[test]
fn graded_rows_start_from_the_uniform_grids_noise() {
    use crate::model::scene::Scene;
    use crate::model::setup::Setup;
    let initial = |extra: &[&str]| {
        let sets: Vec<String> = ["lx=20", "ly=24", "h=0.25", "noise=0.01"]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect();
        let scene = Scene::from_toml_with_sets("", &sets).unwrap();
        let setup = Setup::new(&scene).unwrap();
        let grid = match &setup.rows {
            None => Grid::new(setup.nx, setup.ny, scene.h),
            Some(y) => Grid::with_rows(setup.nx, scene.h, y.clone()),
        };
        (State::initial(&scene, grid, setup.eps0), scene)
    };
    let (u, scene) = initial(&[]);
    let (g, _) = initial(&["h_far=1.0", "fine_band=4.0"]);
    assert!(g.grid.graded() && g.grid.ny < u.grid.ny);
    let mut noisy = 0;
    for jg in 0..g.grid.ny {
        let y = g.grid.y(jg);
        if y.abs() > 4.0 {
            continue;
        }
        let ju = (0..u.grid.ny)
            .find(|&j| u.grid.y(j) == y)
            .expect("a band row is a uniform row");
        for i in 0..u.grid.nx {
            let (a, b) = (u.f.phi[u.grid.idx(i, ju)], g.f.phi[g.grid.idx(i, jg)]);
            assert_eq!(a, b, "node ({i}, y {y})");
            noisy += (y.abs() <= scene.noise_band && a > 0.0 && a < 1.0) as usize;
        }
    }
    assert!(noisy > 100, "the band's noise was compared: {noisy} nodes");
}
