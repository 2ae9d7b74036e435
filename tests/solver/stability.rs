//! The failure modes of SPEC §9, each with the mechanism that handles it, and the refusal of a
//! fixed Δt above the stability limit.

use super::*;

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
