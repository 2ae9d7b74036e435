//! The driver's tests: checkpoints refused across scenes, a checkpoint's clock read from its
//! head, and the blow-up guard's drift rule.

use super::*;

#[test]
fn a_checkpoints_clock_reads_from_the_first_kilobytes_of_its_file() {
    use crate::model::material::NeoHookean;
    let scene =
        Scene::from_toml_with_sets("", &["lx=16.0", "ly=8.0", "h=0.5"].map(String::from)).unwrap();
    let setup = Setup::new(&scene).unwrap();
    let mut sim = Simulation::new(NeoHookean, scene, setup, Vec::new());
    for _ in 0..7 {
        sim.step();
    }
    let bytes = sim.checkpoint();
    let want = (sim.state.t, 7);
    assert!(want.0 > 0.0);
    assert_eq!(checkpoint_clock(&bytes), Ok(want));
    assert_eq!(checkpoint_clock(&bytes[..16 << 10]), Ok(want));
    assert!(
        checkpoint_clock(&bytes[..100]).is_err(),
        "the identity is cut"
    );
    assert_eq!(
        checkpoint_clock(b"not a checkpoint at all"),
        Err(CheckpointError::NotACheckpoint)
    );
}

#[test]
fn a_checkpoint_of_other_grips_is_refused_by_name() {
    use crate::model::material::NeoHookean;
    let scene = |grips: &str| {
        let sets = ["lx=16.0", "ly=8.0", "h=0.5", &format!("grips=\"{grips}\"")].map(String::from);
        Scene::from_toml_with_sets("", &sets).unwrap()
    };
    let (sliding, clamped) = (scene("sliding"), scene("clamped"));
    let sliding_again = || scene("sliding");
    let setup = Setup::new(&sliding).unwrap();
    let mut sim = Simulation::new(NeoHookean, sliding.clone(), setup.clone(), Vec::new());
    sim.step();
    let bytes = sim.checkpoint();
    assert!(Simulation::restore(NeoHookean, sliding, setup.clone(), &bytes).is_ok());
    let e = Simulation::restore(NeoHookean, clamped, setup, &bytes)
        .err()
        .expect("another scene is refused");
    assert_eq!(
        e,
        CheckpointError::OtherScene("grips: \"sliding\" → \"clamped\"".into())
    );
    // A table's key is named in full; `checkpoint_fits` says the same without a restore.
    assert_eq!(checkpoint_fits(&sliding_again(), &bytes), Ok(()));
    let mut ran_on = sliding_again();
    ran_on.observe.stop_after_split = 0.0;
    assert_eq!(
        checkpoint_fits(&ran_on, &bytes),
        Err(CheckpointError::OtherScene(
            "observe.stop_after_split: 20.0 → 0.0".into()
        ))
    );
    assert_eq!(
        checkpoint_fits(&ran_on, b"not a checkpoint at all"),
        Err(CheckpointError::NotACheckpoint)
    );
}

#[test]
fn slow_drift_is_not_a_blow_up_but_fast_growth_is() {
    // A total that drifts up by 0.5% of its start per 10 time units, sampled every time unit.
    let tips: Vec<TipSample> = (0..1500)
        .map(|i| TipSample {
            t: i as f64,
            total: 100.0 + 0.05 * i as f64,
            ..Default::default()
        })
        .collect();
    // 75% above the start after 1500 time units, 2.5 (of 100) within the last 50: not a
    // blow-up, though measured from the start it would have been one.
    assert!(!energy_blew_up(&tips, 1500.0, 175.0, 100.0, 0.2));
    // 25 within the window is (the sample at t = 1450 holds 172.5).
    assert!(energy_blew_up(&tips, 1500.0, 172.5 + 25.0, 100.0, 0.2));
    assert!(!energy_blew_up(&tips, 1500.0, 172.5 + 19.0, 100.0, 0.2));
    // Early on the reference is the start.
    assert!(energy_blew_up(&tips[..10], 10.0, 121.0, 100.0, 0.2));
    assert!(!energy_blew_up(&tips[..10], 10.0, 119.0, 100.0, 0.2));
    assert!(energy_blew_up(&tips, 1500.0, f64::NAN, 100.0, 0.2));
}

/// A crack turned 45° off the axis in a box with a narrow fine band stops when its broken material
/// comes within observe.band_margin of the band's edge, with a reason that names the band, and
/// completed; on the uniform grid the same crack runs on.
#[test]
fn a_crack_that_reaches_the_fine_band_edge_stops_there_by_name() {
    let scene = |graded: bool| {
        let mut sets: Vec<String> = [
            "lx=40",
            "ly=20",
            "h=0.25",
            "t_end=40",
            "w_over_gamma0=2.5",
            "seed_kink_angle=45",
            "seed_kink_length=4",
            "observe.band_margin=1.5",
        ]
        .map(String::from)
        .to_vec();
        if graded {
            sets.extend(["h_far=1", "fine_band=5", "grading=1.25"].map(String::from));
        }
        Scene::from_toml_with_sets("", &sets).unwrap()
    };
    let go = |s: &Scene| crate::run(s, RunOptions::default(), vec![]).unwrap();
    let graded = go(&scene(true));
    let reason = graded.result.reason.clone().unwrap_or_default();
    let ymax = graded.tips.iter().fold(0.0f64, |m, t| m.max(t.y_tip.abs()));
    eprintln!(
        "graded: t {:.1}, |y_tip| ≤ {ymax:.2}, {reason}",
        graded.state.t
    );
    assert_eq!(graded.result.status, Status::Completed);
    assert!(
        reason.contains("broken material within 1.5 ξ of the fine band's edge |y| = 5"),
        "{reason}"
    );
    // The seed ends at y = 2.83 (its broken core within ½ ξ of that), so the crack ran first.
    assert!(
        graded.state.t > 2.0 && graded.state.t < 39.0,
        "stopped at {}",
        graded.state.t
    );
    let uniform = go(&scene(false));
    let r = uniform.result.reason.unwrap_or_default();
    assert!(!r.contains("fine band"), "{r}");
}
