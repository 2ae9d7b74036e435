//! The classifier's tests: split detection on φ fields and classes of synthetic traces.

use super::*;
use crate::model::error::SceneError;
use std::f64::consts::PI;

/// A trace sampled every dt to t_end: x(t) from `xf`, y_tip = `yf`(x).
fn trace(t_end: f64, dt: f64, xf: impl Fn(f64) -> f64, yf: impl Fn(f64) -> f64) -> Vec<TipSample> {
    let n = (t_end / dt).round() as usize;
    let mut out: Vec<TipSample> = Vec::new();
    for k in 0..=n {
        let t = k as f64 * dt;
        let x = xf(t);
        let v = out
            .iter()
            .rev()
            .find(|s| s.t <= t - 2.0)
            .map(|b| (x - b.x_tip) / (t - b.t))
            .unwrap_or(0.0);
        out.push(TipSample {
            t,
            x_tip: x,
            y_tip: yf(x),
            v,
            ..Default::default()
        });
    }
    out
}

/// A small deterministic "noise" in [−1, 1].
fn wiggle(x: f64) -> f64 {
    (x * 12.9898).sin() * (x * 4.1414).cos()
}

fn class(tips: &[TipSample]) -> Classification {
    classify(&ClassifyConfig::default(), tips, None)
}

#[test]
fn outcome_strings_are_stable_and_round_trip() {
    let names: Vec<&str> = Outcome::ALL.iter().map(|o| o.as_str()).collect();
    assert_eq!(
        names,
        [
            "arrested",
            "straight",
            "oscillatory",
            "tip-split",
            "inconclusive"
        ]
    );
    for o in Outcome::ALL {
        assert_eq!(Outcome::parse(o.as_str()), Some(o));
        assert_eq!(
            serde_json::to_string(&o).unwrap(),
            format!("\"{}\"", o.as_str())
        );
    }
    for k in [SplitKind::Symmetric, SplitKind::Asymmetric] {
        assert_eq!(SplitKind::parse(k.as_str()), Some(k));
    }
}

#[test]
fn straight_crack_with_grid_noise_is_straight() {
    let tips = trace(200.0, 1.0, |t| 20.0 + 0.7 * t, |x| 0.12 * wiggle(x));
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Straight, "{}", c.reason);
    assert!((c.trace.v_steady.unwrap() - 0.7).abs() < 1e-9);
    assert_eq!(c.trace.wavelength, None);
}

#[test]
fn slow_drift_of_y_tip_is_straight() {
    // 4 ξ of drift over 140 ξ, plus a slow bend: no oscillation.
    let tips = trace(
        200.0,
        1.0,
        |t| 20.0 + 0.7 * t,
        |x| 0.03 * (x - 20.0) + 1.5 * ((x - 20.0) / 300.0).powi(2) + 0.1 * wiggle(x),
    );
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Straight, "{}", c.reason);
}

#[test]
fn sustained_oscillation_is_oscillatory() {
    let tips = trace(
        300.0,
        1.0,
        |t| 20.0 + 0.9 * t,
        |x| {
            if x < 120.0 {
                0.1 * wiggle(x)
            } else {
                2.0 * (2.0 * PI * (x - 120.0) / 25.0).sin()
            }
        },
    );
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Oscillatory, "{}", c.reason);
    assert!(c.trace.periods.unwrap() >= 2.0);
    assert!((c.trace.wavelength.unwrap() - 25.0).abs() < 0.5);
    assert!((c.trace.onset_distance.unwrap() - 100.0).abs() < 0.25 * 25.0);
    assert!((c.trace.v_onset.unwrap() - 0.9).abs() < 1e-6);
}

#[test]
fn half_a_period_is_inconclusive_not_oscillatory() {
    // A single kink of 2 ξ at the very end of the run.
    let tips = trace(
        200.0,
        1.0,
        |t| 20.0 + 0.7 * t,
        |x| {
            if x > 135.0 {
                2.0 * (PI * (x - 135.0) / 30.0).sin().max(0.0)
            } else {
                0.0
            }
        },
    );
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Inconclusive, "{}", c.reason);
    assert_eq!(c.trace.wavelength, None);
    assert!(c.trace.periods.unwrap() < 1.0);
}

#[test]
fn crack_that_stops_is_arrested() {
    let tips = trace(120.0, 1.0, |t| 20.0 + 0.6 * t.min(60.0), |_| 0.0);
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Arrested, "{}", c.reason);
    assert!((c.trace.distance.unwrap() - 36.0).abs() < 1e-9);
}

#[test]
fn seed_that_heals_is_arrested() {
    let mut tips = trace(50.0, 1.0, |t| 20.0 - 0.05 * t, |_| 0.0);
    for s in tips.iter_mut().skip(40) {
        s.x_tip = f64::NAN;
        s.y_tip = f64::NAN;
    }
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Arrested, "{}", c.reason);
    assert!(c.trace.tip_lost);
    // A retracting seed is arrested too.
    let back = trace(50.0, 1.0, |t| 20.0 - 0.05 * t, |_| 0.0);
    assert_eq!(class(&back).outcome, Outcome::Arrested);
}

#[test]
fn too_short_a_run_is_inconclusive() {
    let tips = trace(40.0, 1.0, |t| 20.0 + 0.5 * t, |_| 0.0);
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Inconclusive, "{}", c.reason);
}

/// A segment from one (x, y) to another, in ξ.
type Segment = ((f64, f64), (f64, f64));

/// A φ field of broken segments (φ = 0 within `w` of each segment), on a 60 × 20 ξ² grid.
fn field(segments: &[Segment], w: f64) -> (Grid, Vec<f64>) {
    let grid = Grid::new(241, 81, 0.25);
    let mut phi = vec![1.0; grid.nodes()];
    for i in 0..grid.nx {
        for j in 0..grid.ny {
            let p = (grid.x(i), grid.y(j));
            for &(a, b) in segments {
                let (dx, dy) = (b.0 - a.0, b.1 - a.1);
                let t =
                    (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
                let (ex, ey) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
                if ex * ex + ey * ey <= w * w {
                    phi[grid.idx(i, j)] = 0.0;
                }
            }
        }
    }
    (grid, phi)
}

#[test]
fn y_shaped_crack_is_a_split_symmetric_after_a_straight_run() {
    let (grid, phi) = field(
        &[
            ((0.0, 0.0), (30.0, 0.0)),
            ((30.0, 0.0), (45.0, 7.0)),
            ((30.0, 0.0), (45.0, -7.0)),
        ],
        0.6,
    );
    let s = find_split(&grid, &phi, 8, 5.0).expect("a split");
    assert_eq!(s.branches, 2);
    // The split point is where the two bands separate, a little ahead of x = 30 (+ 8 h).
    assert!(s.x > 32.0 && s.x < 35.0, "{s:?}");
    assert!(s.branch_length > 10.0, "{s:?}");
    let tips = trace(200.0, 1.0, |t| 20.0 + 0.9 * t, |x| 0.1 * wiggle(x));
    // The trace's split point, where its crack reaches at t = 150.
    let s = Split { x: 155.0, ..s };
    let c = classify(&ClassifyConfig::default(), &tips, Some((150.0, s)));
    assert_eq!(c.outcome, Outcome::TipSplit);
    assert_eq!(c.split_kind, Some(SplitKind::Symmetric), "{}", c.reason);
}

/// An asymmetric Y: the crack to x = 30, then branches to (45, 7) and (50, −2).
fn y_split() -> Split {
    let (grid, phi) = field(
        &[
            ((0.0, 0.0), (30.0, 0.0)),
            ((30.0, 0.0), (45.0, 7.0)),
            ((30.0, 0.0), (50.0, -2.0)),
        ],
        0.6,
    );
    find_split(&grid, &phi, 0, 5.0).expect("a split")
}

/// A split point at `x` (the field's own is at x ≈ 30; the traces below reach `x` later).
fn split_at(x: f64) -> Split {
    Split { x, ..y_split() }
}

#[test]
fn split_after_oscillations_is_asymmetric() {
    let s = split_at(20.0 + 0.9 * 250.0);
    let tips = trace(
        300.0,
        1.0,
        |t| 20.0 + 0.9 * t,
        |x| 2.0 * (2.0 * PI * x / 25.0).sin(),
    );
    let c = classify(&ClassifyConfig::default(), &tips, Some((250.0, s)));
    assert_eq!(c.outcome, Outcome::TipSplit);
    assert_eq!(c.split_kind, Some(SplitKind::Asymmetric), "{}", c.reason);
}

#[test]
fn a_split_run_reports_the_oscillation_before_the_split_not_the_branch() {
    // λ = 25 ξ, A = 2 ξ up to the split at t = 250 (x = 245); after it the tracked tip runs
    // off along a branch at 17° (what the W/Γ0 4.5 run at h = 0.125 did): the whole run's
    // final window sees the branch's turn, not the oscillation.
    let xs = 20.0 + 0.9 * 250.0;
    let s = split_at(xs);
    let osc = |x: f64| 2.0 * (2.0 * PI * x / 25.0).sin();
    let tips = trace(
        330.0,
        1.0,
        |t| 20.0 + 0.9 * t,
        |x| {
            if x < xs {
                osc(x)
            } else {
                osc(xs) - 0.3 * (x - xs)
            }
        },
    );
    let whole = analyze_trace(&tips, &ClassifyConfig::default());
    assert!(
        whole
            .window_amplitude
            .is_some_and(|a| (a - 2.0).abs() > 0.5),
        "the test needs a branch that fills the final window: {whole:?}"
    );
    let c = classify(&ClassifyConfig::default(), &tips, Some((250.0, s)));
    assert_eq!(c.outcome, Outcome::TipSplit);
    assert_eq!(c.split_kind, Some(SplitKind::Asymmetric), "{}", c.reason);
    let l = c.trace.wavelength.expect("a wavelength before the split");
    assert!((l - 25.0).abs() < 1.5, "λ = {l}");
    let a = c.trace.amplitude.unwrap();
    assert!((a - 2.0).abs() < 0.3, "A = {a}");
    assert!((c.trace.v_steady.unwrap() - 0.9).abs() < 1e-6);
    // The distance is still the whole run's.
    assert_eq!(c.trace.distance, whole.distance);
}

#[test]
fn the_branch_followed_before_the_split_is_seen_is_not_a_swing() {
    // A straight crack (grid-scale wiggle of 0.1 ξ) whose band widens into two branches 3 ξ
    // before the split point x_s: from there the tracked tip follows the lower branch at
    // 17°, and the split is first seen 15 ξ past x_s (the 300² W/Γ0 3.5 run: split point
    // x 865.9, the tip at y = −1.06 by x 864, first seen at t 930).
    let xs = 20.0 + 0.9 * 250.0;
    let turn = xs - 3.0;
    let tips = trace(
        300.0,
        1.0,
        |t| 20.0 + 0.9 * t,
        |x| 0.1 * wiggle(x) - 0.3 * (x - turn).max(0.0),
    );
    let t_seen = (xs + 15.0 - 20.0) / 0.9;
    let cfg = ClassifyConfig::default();
    // Cut at the time it was seen, the branch's 5 ξ of descent read as a swing.
    let seen: Vec<TipSample> = tips.iter().copied().filter(|p| p.t < t_seen).collect();
    let a_seen = analyze_trace(&seen, &cfg).amplitude.unwrap();
    assert!(
        a_seen >= cfg.amp_threshold,
        "the test needs a misleading cut: A = {a_seen}"
    );
    let c = classify(&cfg, &tips, Some((t_seen, split_at(xs))));
    assert_eq!(c.outcome, Outcome::TipSplit);
    assert_eq!(c.split_kind, Some(SplitKind::Symmetric), "{}", c.reason);
    let a = c.trace.amplitude.unwrap();
    assert!(a < 0.2, "A = {a}");
}

#[test]
fn branch_that_dies_out_is_not_a_split() {
    // The main crack runs on; a side branch stops after 3 ξ (an attempted split).
    let (grid, phi) = field(
        &[((0.0, 0.0), (58.0, 0.0)), ((30.0, 0.0), (33.0, 3.0))],
        0.6,
    );
    assert_eq!(find_split(&grid, &phi, 0, 5.0), None);
    // It would count with a shorter minimum.
    assert!(find_split(&grid, &phi, 0, 1.0).is_some());
}

#[test]
fn intact_island_in_a_wide_band_is_not_a_split() {
    let (grid, mut phi) = field(&[((0.0, 0.0), (58.0, 0.0))], 2.0);
    for i in 0..grid.nx {
        for j in 0..grid.ny {
            let (x, y) = (grid.x(i), grid.y(j));
            if x > 25.0 && x < 40.0 && y.abs() < 0.6 {
                phi[grid.idx(i, j)] = 1.0;
            }
        }
    }
    assert_eq!(find_split(&grid, &phi, 0, 5.0), None);
    // A straight single crack has no split either.
    let (grid, phi) = field(&[((0.0, 0.0), (58.0, 0.0))], 0.6);
    assert_eq!(find_split(&grid, &phi, 0, 5.0), None);
}

#[test]
fn thresholds_are_validated_by_name() {
    let cfg = ClassifyConfig {
        amp_threshold: -1.0,
        ..Default::default()
    };
    match cfg.validate() {
        Err(SceneError::OutOfRange { key, .. }) => assert_eq!(key, "classify.amp_threshold"),
        other => panic!("{other:?}"),
    }
    assert!(ClassifyConfig::default().validate().is_ok());
}

/// x_tip of a crack that accelerates from 0.5 to 0.91 over t 0–100 and then runs at 0.91.
fn start_up(t: f64) -> f64 {
    if t < 100.0 {
        20.0 + 0.5 * t + 0.41 * t * t / 200.0
    } else {
        90.5 + 0.91 * (t - 100.0)
    }
}

#[test]
fn an_oscillation_before_the_final_window_then_a_side_branch_and_a_split_is_asymmetric() {
    // The case of the kicked 150² crack at h 0.125 on the uniform grid: five periods of λ 17,
    // A 0.6 that end before the trace's final window, then a side branch that the tracked tip
    // follows for a while (a 1.5 ξ bump), then the split at x 400, seen 20 later. Read from the
    // final window alone this is half a period and a kink: a split "from a straight crack".
    let (xs, lambda, amp) = (400.0, 17.0, 0.6);
    let y = |x: f64| {
        let drift = 5.0 - 0.01 * (x - 20.0);
        let osc = if (230.0..230.0 + 5.0 * lambda).contains(&x) {
            amp * (2.0 * PI * (x - 230.0) / lambda).sin()
        } else {
            0.0
        };
        let bump = if (350.0..362.0).contains(&x) {
            1.5 * (PI * (x - 350.0) / 12.0).sin()
        } else {
            0.0
        };
        drift + osc + bump + 0.05 * wiggle(x)
    };
    let t_seen = 100.0 + (xs + 20.0 - 90.5) / 0.91;
    let tips = trace(t_seen + 20.0, 0.5, start_up, y);
    let cfg = ClassifyConfig::default();
    let split = Split { x: xs, ..y_split() };
    // The final window of the trace before the split holds less than a period.
    let before: Vec<TipSample> = tips
        .iter()
        .copied()
        .filter(|p| p.x_tip < xs - cfg.min_branch_length)
        .collect();
    let t0 = crate::observers::analysis::window_start(&before, cfg.window_fraction);
    let window: Vec<TipSample> = before.iter().copied().filter(|p| p.t >= t0).collect();
    let w = analyze_trace(&window, &cfg);
    assert!(
        w.oscillation.is_none(),
        "the test needs a late window: {w:?}"
    );
    let c = classify(&cfg, &tips, Some((t_seen, split)));
    assert_eq!(c.outcome, Outcome::TipSplit);
    assert_eq!(c.split_kind, Some(SplitKind::Asymmetric), "{}", c.reason);
    assert!(c.reason.starts_with("oscillations from x"), "{}", c.reason);
    let t = &c.trace;
    let l = t.wavelength.expect("a wavelength");
    assert!((l - lambda).abs() < 0.05 * lambda, "λ = {l}");
    let a = t.amplitude.unwrap();
    assert!((a - amp).abs() < 0.1 * amp, "A = {a}");
    let p = t.periods.unwrap();
    assert!((4.0..=5.0).contains(&p), "periods = {p}");
    let onset = t.onset_distance.unwrap() + tips[0].x_tip;
    assert!((onset - 230.0).abs() < 0.25 * lambda, "onset at x {onset}");
    let s = c.stretch.expect("the oscillation's stretch");
    assert!(s.x_from > 225.0 && s.x_to < 320.0, "{s:?}");
    // The transient (the acceleration to t 100) is over before the oscillation.
    let settled = t.settled.unwrap();
    assert!(settled > 60.0 && settled < 130.0, "settled at t {settled}");
}

#[test]
fn an_oscillation_that_dies_out_leaves_a_straight_crack_and_says_so() {
    // Four periods of λ 20, A 1.5 from x 150, then 150 ξ straight to the end.
    let tips = trace(400.0, 0.5, start_up, |x| {
        let osc = if (150.0..230.0).contains(&x) {
            1.5 * (2.0 * PI * (x - 150.0) / 20.0).sin()
        } else {
            0.0
        };
        osc + 0.05 * wiggle(x)
    });
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Straight, "{}", c.reason);
    assert!(
        c.reason.starts_with("oscillations from x 15"),
        "{}",
        c.reason
    );
    assert!(c.reason.contains("then straight"), "{}", c.reason);
    // The numbers are those of the regime the class names: the final window's.
    assert!(c.trace.amplitude.unwrap() < 0.2);
    assert_eq!(c.trace.wavelength, None);
}

#[test]
fn an_oscillation_that_dies_out_into_a_wander_is_inconclusive_and_says_why() {
    // Four periods of λ 20, A 1.5 from x 150, then straight, then a kink of the path by 2 ξ in
    // the final window: above the threshold there, but no oscillation runs to the end. The
    // reason must not count the earlier oscillation's periods as the final window's.
    let tips = trace(400.0, 0.5, start_up, |x| {
        let osc = if (150.0..230.0).contains(&x) {
            1.5 * (2.0 * PI * (x - 150.0) / 20.0).sin()
        } else if x >= 230.0 {
            1.0 + ((x - 330.0) / 5.0).tanh()
        } else {
            0.0
        };
        osc + 0.05 * wiggle(x)
    });
    let c = class(&tips);
    assert_eq!(c.outcome, Outcome::Inconclusive, "{}", c.reason);
    assert!(
        c.reason.starts_with("oscillations from x 15"),
        "{}",
        c.reason
    );
    assert!(
        c.reason
            .contains("no oscillation of 2 periods running to the end"),
        "{}",
        c.reason
    );
}
