//! Runs of a crack in small boxes: bit identity across thread counts, a result's JSON round trip,
//! the kinked seed, the propagation threshold, the sponge, the grips, and the default scene's class.

use super::*;

#[test]
fn output_is_bit_identical_with_one_and_two_threads() {
    for el in ["element=q1", "element=p1-alternating", "phi_scheme=rkl1"] {
        let scene = small_scene(&["t_end=6", "w_over_gamma0=2.5", el]);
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
    let outcome = r.observables.outcome;
    assert!(
        matches!(
            outcome,
            Some(Outcome::Arrested | Outcome::Straight | Outcome::Oscillatory | Outcome::TipSplit)
        ),
        "{outcome:?}: {:?}",
        r.observables.outcome_reason
    );
}
