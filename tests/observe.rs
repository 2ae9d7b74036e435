//! Observables and the classifier on real short runs in small boxes (SPEC §6–§7): an arrested
//! seed, a straight crack, and Γ(v) = W on the straight one. Physics is asserted with tolerances,
//! not pinned bits, since the numerics may still change.

use pfrac_solver::{run, Outcome, RunOptions, Scene};

fn small(w_over_gamma0: f64, t_end: f64) -> Scene {
    let mut s = Scene::from_toml_with_sets(
        "lx = 40\nly = 20\nh = 0.25\nrelax_time = 20\n",
        &[
            format!("w_over_gamma0={w_over_gamma0}"),
            format!("t_end={t_end}"),
            // The final window of these short runs holds ~15 ξ of propagation: enough to see
            // that the tip stays on its line, not the 2 λ the default asks for.
            "classify.min_window_distance=5".into(),
        ],
    )
    .unwrap();
    s.observe.ell_every = 5.0;
    s
}

fn go(scene: &Scene) -> pfrac_solver::RunOutput {
    run(
        scene,
        RunOptions {
            threads: Some(2),
            ..Default::default()
        },
        Vec::new(),
    )
    .unwrap()
}

#[test]
fn subcritical_seed_is_classified_arrested() {
    let out = go(&small(0.8, 30.0));
    let r = &out.result;
    assert_eq!(r.status, pfrac_solver::Status::Completed, "{:?}", r.reason);
    assert_eq!(r.observables.outcome, Some(Outcome::Arrested), "{r:?}");
    assert_eq!(r.observables.split_kind, None);
    assert!(r.observables.v_steady.unwrap() < 0.05);
    assert!(r.observables.distance.unwrap() < 5.0);
    // Without propagation there is no Γ to measure.
    assert_eq!(r.observables.gamma_measured, None);
}

/// Γ(v) = W on a straight crack. With the clamped grips (the default) Γ/W = 0.709 here at
/// t = 100; with SPEC §4's sliding grips it was 0.63, the strip holding only ≈ 0.77 W. The
/// bounds sit just outside what the scheme gives (the run is deterministic): a broken budget fails them, and so does a
/// return to the sliding strip's share.
#[test]
fn straight_crack_is_straight_and_its_gamma_is_w() {
    let scene = small(2.0, 100.0);
    let out = go(&scene);
    let r = &out.result;
    let o = &r.observables;
    assert_eq!(r.status, pfrac_solver::Status::Completed, "{:?}", r.reason);
    assert_eq!(o.outcome, Some(Outcome::Straight), "{:?}", o.outcome_reason);
    let v = o.v_steady.unwrap();
    assert!(v > 0.4 && v < 0.99, "v_steady = {v}");
    assert!(o.amplitude.unwrap() < 0.25, "{:?}", o.amplitude);
    assert_eq!(o.wavelength, None);
    assert!(o.distance.unwrap() > 40.0);
    let w = scene.w_over_gamma0 * r.gamma0;
    let gamma = o.gamma_measured.unwrap();
    // Γ/W = 0.709 here: at t = 100 the 40 ξ strip is still filling the wake behind the tip.
    assert!(
        gamma / w > 0.65 && gamma / w < 1.1,
        "Γ = {gamma:.4}, W = {w:.4}, Γ/W = {:.3}",
        gamma / w
    );
    // Γ is at least the surface energy the wake keeps, Γ0.
    assert!(gamma > r.gamma0, "Γ = {gamma}, Γ0 = {}", r.gamma0);
    // ℓ: NH has a nonlinear zone at the tip; the 0.3 contour encloses the 0.5 one.
    let (l5, l3) = (o.ell_05.unwrap(), o.ell_03.unwrap());
    assert!(
        l5 > 0.2 && l5 < 10.0 && l3 >= l5,
        "ℓ0.5 = {l5}, ℓ0.3 = {l3}"
    );
    // The thresholds travel with the result.
    let json = serde_json::to_value(r).unwrap();
    for key in [
        "outcome",
        "split_kind",
        "v_steady",
        "v_onset",
        "wavelength",
        "amplitude",
        "periods",
        "ell_05",
        "ell_03",
        "gamma_measured",
        "distance",
    ] {
        assert!(json.get(key).is_some(), "result.json lacks {key}");
    }
    assert_eq!(json["classify"]["amp_threshold"], 0.5);
}

/// A split run ends `observe.stop_after_split` after its split check first saw the split, and
/// reports what the same run taken on to t_end reports of the crack before the split: the class,
/// the split, v_steady and the amplitude, bit for bit (the two are the same run up to the stop).
/// Only the distance, the final time and the reason differ. 40 × 20 at W/Γ0 3.5 splits
/// symmetrically at t ≈ 40 of 120 (measured).
#[test]
fn a_split_run_stops_after_the_split_and_keeps_its_class() {
    let scene = |stop: f64| {
        let mut s = Scene::from_toml_with_sets(
            "lx = 40\nly = 20\nh = 0.25\nt_end = 120\nw_over_gamma0 = 3.5\n",
            &[],
        )
        .unwrap();
        s.observe.stop_after_split = stop;
        // The branches of the run that goes on reach the grips: this test is of the split's stop.
        s.observe.stop_at_grip = 0.0;
        s
    };
    assert_eq!(
        scene(20.0),
        Scene::from_toml_with_sets(
            "lx = 40\nly = 20\nh = 0.25\nt_end = 120\nw_over_gamma0 = 3.5\n",
            &["observe.stop_at_grip=0".into()]
        )
        .unwrap(),
        "20 is the default"
    );
    let (stopped, ran_on) = (go(&scene(20.0)).result, go(&scene(0.0)).result);
    let (a, b) = (&stopped.observables, &ran_on.observables);
    assert_eq!(b.outcome, Some(Outcome::TipSplit), "{b:?}");
    let split = b.split.expect("a split event");
    assert!(
        split.t < 60.0,
        "the split at t = {} leaves room to stop",
        split.t
    );
    assert_eq!(ran_on.reason, None);
    assert!(ran_on.t_final > 119.0);
    // Stopped within a step of t_split + 20 (the check runs with the tip log, every 10 steps).
    assert_eq!(stopped.status, pfrac_solver::Status::Completed);
    let t_stop = split.t + 20.0;
    assert!(
        stopped.t_final >= t_stop && stopped.t_final < t_stop + 1.0,
        "t_final {} for a split seen at {}",
        stopped.t_final,
        split.t
    );
    let why = stopped.reason.as_deref().unwrap_or("");
    assert!(
        why.contains("stopped observe.stop_after_split = 20 later"),
        "{why}"
    );
    assert_eq!(a.split, b.split);
    assert_eq!((&a.outcome, &a.split_kind), (&b.outcome, &b.split_kind));
    assert_eq!(
        (a.v_steady, a.amplitude, a.periods),
        (b.v_steady, b.amplitude, b.periods)
    );
    assert!(a.distance.unwrap() < b.distance.unwrap() - 30.0);
    assert!(
        stopped.steps < ran_on.steps * 3 / 4,
        "{} of {} steps",
        stopped.steps,
        ran_on.steps
    );
}

/// A crack that runs into a grip ends the run there (completed, with the reason and a class),
/// where without the check it runs on along the clamped edge and the run fails. 40 × 12 ξ², the
/// seed 2.5 ξ above the axis with its last 3 ξ turned 30° up, W/Γ0 3 (measured:
/// broken material 1 ξ from the top edge at t ≈ 20.5; without the check the crack runs along the
/// grip and the total energy blows up at t ≈ 27).
#[test]
fn a_crack_that_reaches_a_grip_ends_the_run_there() {
    let text = "lx = 40\nly = 12\nh = 0.25\nt_end = 40\nw_over_gamma0 = 3.0\nseed_offset = 2.5\n\
                seed_kink_angle = 30.0\nseed_kink_length = 3.0\n";
    let scene = |reach: f64| {
        let mut s = Scene::from_toml_with_sets(text, &[]).unwrap();
        s.observe.stop_at_grip = reach;
        s
    };
    assert_eq!(
        scene(1.0),
        Scene::from_toml_with_sets(text, &[]).unwrap(),
        "1 is the default"
    );
    let (stopped, ran_on) = (go(&scene(1.0)).result, go(&scene(0.0)).result);
    assert_eq!(stopped.status, pfrac_solver::Status::Completed);
    let why = stopped.reason.as_deref().unwrap_or("");
    assert!(why.contains("a crack reached the top grip"), "{why}");
    assert!(why.contains("1.00 ξ from the edge"), "{why}");
    assert!(
        stopped.t_final > 10.0 && stopped.t_final < 25.0,
        "{}",
        stopped.t_final
    );
    assert!(stopped.observables.outcome.is_some(), "{stopped:?}");
    assert_eq!(
        ran_on.status,
        pfrac_solver::Status::Diverged,
        "{:?}",
        ran_on.reason
    );
    assert!(ran_on.t_final > stopped.t_final + 2.0);
    assert!(ran_on.observables.outcome.is_none());
}
