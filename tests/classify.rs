//! The classifier on real traces: each fixture of tests/fixtures/traces/ (its README says which
//! run made it) gets the class, split kind and, for an oscillation, the λ, A and periods that were
//! checked by eye against its picture; the same class from the trace thinned to every other row;
//! and `pfrac sweep reclassify` bringing a result stored the old way up to date.

use pfrac_solver::model::observing::ClassifyConfig;
use pfrac_solver::observers::classify::{classify, Classification, Outcome, SplitKind};
use pfrac_solver::observers::observe::TipSample;
use pfrac_solver::observers::result::SplitEvent;
use pfrac_solver::output::parse_tip_csv;
use std::path::PathBuf;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/traces")
}

/// A fixture's trace and, for a run that split, the split its φ field showed.
fn fixture(name: &str) -> (Vec<TipSample>, Option<SplitEvent>) {
    let csv = std::fs::read_to_string(dir().join(format!("{name}.csv"))).unwrap();
    let split = std::fs::read_to_string(dir().join(format!("{name}.split.json")))
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    (parse_tip_csv(&csv).unwrap(), split)
}

fn class_of(tips: &[TipSample], split: Option<SplitEvent>) -> Classification {
    classify(&ClassifyConfig::default(), tips, split.map(|e| (e.t, e.at)))
}

/// What a fixture's picture shows of its oscillation: where it starts and ends (x), its λ and A,
/// and at least how many periods.
struct Seen {
    from: std::ops::Range<f64>,
    to: std::ops::Range<f64>,
    lambda: std::ops::Range<f64>,
    amplitude: std::ops::Range<f64>,
    periods: f64,
}

/// The classification of fixture `name` holds the oscillation its picture shows.
fn assert_oscillation(name: &str, c: &Classification, seen: Seen) {
    let o = c
        .trace
        .oscillation
        .unwrap_or_else(|| panic!("{name}: no oscillation"));
    assert!(
        seen.from.contains(&o.x_from) && seen.to.contains(&o.x_to),
        "{name}: oscillation from x {} to {}",
        o.x_from,
        o.x_to
    );
    let lambda = c.trace.wavelength.unwrap();
    assert!(seen.lambda.contains(&lambda), "{name}: λ {lambda}");
    let a = c.trace.amplitude.unwrap();
    assert!(seen.amplitude.contains(&a), "{name}: A {a}");
    let p = c.trace.periods.unwrap();
    assert!(p >= seen.periods, "{name}: {p} periods ({})", c.reason);
}

/// [`assert_oscillation`] on the class of fixture `name`.
fn fixture_oscillates(name: &str, seen: Seen) {
    let (tips, split) = fixture(name);
    assert_oscillation(name, &class_of(&tips, split), seen);
}

/// Every fixture, with its class and split kind.
const FIXTURES: &[(&str, Outcome, Option<SplitKind>)] = &[
    ("nh-40x20-w2.0-straight", Outcome::Straight, None),
    ("nh-40x20-w0.8-arrested", Outcome::Arrested, None),
    (
        "nh-40x20-w3.0-split-symmetric",
        Outcome::TipSplit,
        Some(SplitKind::Symmetric),
    ),
    ("nh-40x20-w1.3-straight", Outcome::Straight, None),
    ("nh-80x40-w2.0-kicked-straight", Outcome::Straight, None),
    (
        "nh-80x40-w3.5-kicked-split-symmetric",
        Outcome::TipSplit,
        Some(SplitKind::Symmetric),
    ),
    (
        "nh-150-w2.5-kicked-graded-h0.125-split-symmetric",
        Outcome::TipSplit,
        Some(SplitKind::Symmetric),
    ),
    (
        "nh-150-w2.5-kicked-h0.125-oscillations-split-asymmetric",
        Outcome::TipSplit,
        Some(SplitKind::Asymmetric),
    ),
    (
        "nh-150-w2.5-kicked-graded-band40-h0.125-oscillations-split-asymmetric",
        Outcome::TipSplit,
        Some(SplitKind::Asymmetric),
    ),
    (
        "svk-200-1b-h0.1-kicked-oscillatory",
        Outcome::Oscillatory,
        None,
    ),
    (
        "svk-200-1b-h0.1-kicked-graded-band40-wander-split-symmetric",
        Outcome::TipSplit,
        Some(SplitKind::Symmetric),
    ),
    (
        "svk-200-1b-h0.1-kicked-graded-skip-oscillations-split-asymmetric",
        Outcome::TipSplit,
        Some(SplitKind::Asymmetric),
    ),
    (
        "nh-300-1a-h0.1-kicked-graded-oscillatory",
        Outcome::Oscillatory,
        None,
    ),
    (
        "svk-200-1b-h0.1-kicked-graded-tail-oscillatory",
        Outcome::Oscillatory,
        None,
    ),
    (
        "nh-100x80-w2.35-kicked-graded-h0.125-oscillatory",
        Outcome::Oscillatory,
        None,
    ),
    (
        "nh-100x80-w2.45-kicked-graded-h0.125-oscillations-split-asymmetric",
        Outcome::TipSplit,
        Some(SplitKind::Asymmetric),
    ),
    (
        "tnh-100x80-w3.5-kicked-graded-h0.125-oscillatory",
        Outcome::Oscillatory,
        None,
    ),
    (
        "tnh-150-w3.0-kicked-graded-band30-h0.125-oscillatory",
        Outcome::Oscillatory,
        None,
    ),
];

#[test]
fn table_s1_1b_oscillates_to_its_end_and_a_single_swing_before_a_split_is_a_wander() {
    // Table S1 1b on uniform rows (sweeps/validation/uniform-s1b.toml): small waves from x ≈ 420,
    // then the oscillation from x ≈ 590 to the end at x 776, λ ≈ 13.7, peaks and troughs ≈ 1.3 ξ
    // apart (`pfrac tips FIXTURE.csv --png`).
    let name = "svk-200-1b-h0.1-kicked-oscillatory";
    let seen = Seen {
        from: 570.0..610.0,
        to: 765.0..f64::INFINITY,
        lambda: 13.0..14.5,
        amplitude: 0.5..0.8,
        periods: 10.0,
    };
    fixture_oscillates(name, seen);
    // The same scene on graded rows (graded-s1b-band.toml, band ±40 ξ): one swing of λ ≈ 90 as
    // the path drifts from y 4 to 2 (x 260–400), then the split at x 422.3. One period is a
    // wander: at asymmetric_min_periods 1 it made the split asymmetric.
    let (tips, split) = fixture("svk-200-1b-h0.1-kicked-graded-band40-wander-split-symmetric");
    let c = class_of(&tips, split);
    assert_eq!(c.split_kind, Some(SplitKind::Symmetric), "{}", c.reason);
    // A split from a straight crack reports that crack's numbers: no λ, A over its final window.
    assert_eq!((c.trace.wavelength, c.trace.periods), (None, None));
    assert_eq!(c.trace.amplitude, c.trace.window_amplitude);
    let one = ClassifyConfig {
        asymmetric_min_periods: 1.0,
        ..ClassifyConfig::default()
    };
    let c1 = classify(&one, &tips, split.map(|e| (e.t, e.at)));
    assert_eq!(c1.split_kind, Some(SplitKind::Asymmetric), "{}", c1.reason);
    // On the rows that keep the oscillation (graded-s1b-skip.toml: h_far 0.5, phi_tail 1e-6,
    // phi_still 1e-7) the waves from x ≈ 420 and a drift down to y ≈ −0.5, then the oscillation
    // from x ≈ 605 to 722 (λ ≈ 14, A ≈ 0.6), then the split at x 740.4, late in the run. The
    // oscillation is read over its whole stretch, not from the final quarter (t 600–790), and
    // the split after it is asymmetric with its numbers.
    let name = "svk-200-1b-h0.1-kicked-graded-skip-oscillations-split-asymmetric";
    let (tips, split) = fixture(name);
    let c = class_of(&tips, split);
    assert_eq!(c.split_kind, Some(SplitKind::Asymmetric), "{}", c.reason);
    let seen = Seen {
        from: 595.0..620.0,
        to: 710.0..735.0,
        lambda: 13.5..14.7,
        amplitude: 0.5..0.8,
        periods: 7.0,
    };
    assert_oscillation(name, &c, seen);
    // The same rows with phi_tail 1e-6 alone (graded-s1b-tail.toml): the path of the run above
    // to x ≈ 590, then the oscillation from x ≈ 600 to the end at x 776, no split: oscillatory,
    // over the same stretch's start.
    let name = "svk-200-1b-h0.1-kicked-graded-tail-oscillatory";
    let seen = Seen {
        from: 590.0..615.0,
        to: 755.0..f64::INFINITY,
        lambda: 13.0..14.5,
        amplitude: 0.5..0.8,
        periods: 10.0,
    };
    fixture_oscillates(name, seen);
}

#[test]
fn table_s1_1a_on_graded_rows_oscillates_from_x_570_to_its_end() {
    // Table S1 1a on rows graded to h_far 0.5 (graded-s1a-far.toml): a slow wander with bumps
    // at x ≈ 300, 430 and 470–500, then from x ≈ 570 the oscillation, growing to peaks and
    // troughs ≈ 2 ξ apart, λ ≈ 19, to the end at x 756 (`pfrac tips FIXTURE.csv --png`).
    let name = "nh-300-1a-h0.1-kicked-graded-oscillatory";
    let seen = Seen {
        from: 555.0..590.0,
        to: 740.0..f64::INFINITY,
        lambda: 17.5..20.0,
        amplitude: 0.8..1.2,
        periods: 8.0,
    };
    fixture_oscillates(name, seen);
}

#[test]
fn oscillations_before_a_split_are_read_over_their_whole_stretch() {
    // (fixture, the stretch of x the oscillation ran over, λ and A, read off `pfrac tips --png`:
    // the uniform run oscillates from x ≈ 300 to the split's approach at ≈ 460, the graded run
    // with the band at ±40 ξ from x ≈ 300 to ≈ 365, both while the mean path drifts down by
    // ≈ 2 ξ; λ ≈ 16, peaks and troughs ≈ 1.2–2 ξ apart.)
    for (name, from, to, periods) in [
        (
            "nh-150-w2.5-kicked-h0.125-oscillations-split-asymmetric",
            (285.0, 310.0),
            (445.0, 462.0),
            8.0,
        ),
        (
            "nh-150-w2.5-kicked-graded-band40-h0.125-oscillations-split-asymmetric",
            (285.0, 310.0),
            (350.0, 367.0),
            3.0,
        ),
    ] {
        let seen = Seen {
            from: from.0..from.1,
            to: to.0..to.1,
            lambda: 14.5..18.5,
            amplitude: 0.5..1.2,
            periods,
        };
        fixture_oscillates(name, seen);
    }
}

#[test]
fn the_demo_strip_oscillates_at_2_35_and_splits_after_oscillations_at_2_45() {
    // sweeps/demo.toml's scene (NH 100 × 80, h 0.125, kicked): the path drifts from y 5 to 2 by
    // x 180, then swings of λ ≈ 14 and A ≈ 0.5–0.7. At W/Γ0 2.35 they run to the end at x 290;
    // at 2.45 they grow for five periods and the crack splits at x 272.5 (`pfrac tips
    // FIXTURE.csv --png`).
    for (name, to, periods) in [
        (
            "nh-100x80-w2.35-kicked-graded-h0.125-oscillatory",
            275.0..f64::INFINITY,
            5.0,
        ),
        (
            "nh-100x80-w2.45-kicked-graded-h0.125-oscillations-split-asymmetric",
            250.0..275.0,
            5.0,
        ),
    ] {
        let seen = Seen {
            from: 165.0..200.0,
            to,
            lambda: 13.0..16.0,
            amplitude: 0.5..0.9,
            periods,
        };
        fixture_oscillates(name, seen);
    }
}

#[test]
fn tnh_oscillates_above_nhs_window_with_a_longer_wavelength() {
    // TNH in the demo's strip at W/Γ0 3.5 (tnh-strip.toml): the drift from y 5 to 1.5 by x 180,
    // swings from there, irregular to x ≈ 220 and regular from x ≈ 240 to the end at x 305,
    // λ ≈ 17–18 against NH's ≈ 14 in the same strip (`pfrac tips FIXTURE.csv --png`).
    let name = "tnh-100x80-w3.5-kicked-graded-h0.125-oscillatory";
    let seen = Seen {
        from: 200.0..240.0,
        to: 295.0..f64::INFINITY,
        lambda: 16.0..19.5,
        amplitude: 0.5..0.8,
        periods: 3.5,
    };
    fixture_oscillates(name, seen);
    // In the 150² box at 3.0 (tnh-150-w.toml): a wander down from y 5 to 0 by x 400, swings
    // from x ≈ 450 growing to peaks and troughs ≈ 1.8 ξ apart at the end at x 578, λ ≈ 19–20
    // against NH's ≈ 16 in that box.
    let name = "tnh-150-w3.0-kicked-graded-band30-h0.125-oscillatory";
    let seen = Seen {
        from: 435.0..470.0,
        to: 565.0..f64::INFINITY,
        lambda: 18.0..21.5,
        amplitude: 0.6..1.1,
        periods: 5.0,
    };
    fixture_oscillates(name, seen);
}

#[test]
fn every_fixture_has_its_class_on_the_whole_and_on_the_thinned_trace() {
    for &(name, outcome, kind) in FIXTURES {
        let (tips, split) = fixture(name);
        let c = class_of(&tips, split);
        assert_eq!(
            (c.outcome, c.split_kind),
            (outcome, kind),
            "{name}: {}",
            c.reason
        );
        let thin: Vec<TipSample> = tips.iter().copied().step_by(2).collect();
        let t = class_of(&thin, split);
        assert_eq!(
            (t.outcome, t.split_kind),
            (outcome, kind),
            "{name}, thinned: {}",
            t.reason
        );
    }
}

#[test]
fn the_kicked_graded_150_crack_splits_from_a_straight_crack_with_waves_below_the_threshold() {
    // sweeps/validation/graded-150.toml's h 0.125 job: after the kick's transient the path
    // carries waves of λ ≈ 17 but A ≈ 0.1–0.2 ξ (< amp_threshold 0.5), then one swing, then the
    // split at x 309.5. The waves and the swing are not an oscillation.
    let (tips, split) = fixture("nh-150-w2.5-kicked-graded-h0.125-split-symmetric");
    let c = class_of(&tips, split);
    assert_eq!(c.split_kind, Some(SplitKind::Symmetric), "{}", c.reason);
    assert_eq!(c.trace.oscillation, None);
    assert_eq!(c.trace.wavelength, None);
    // The transient ends once the crack runs at its plateau (≈ 0.91), after the kick's dip.
    let settled = c.trace.settled.unwrap();
    assert!((100.0..160.0).contains(&settled), "settled at t {settled}");
}

#[test]
fn the_start_up_transient_ends_where_the_speed_reaches_its_plateau() {
    // (fixture, the range of t the transient ends in, read off the v(d) pictures)
    for (name, from, to) in [
        ("nh-40x20-w2.0-straight", 20.0, 50.0),
        ("nh-40x20-w1.3-straight", 30.0, 80.0),
        ("nh-80x40-w2.0-kicked-straight", 40.0, 80.0),
    ] {
        let (tips, split) = fixture(name);
        let c = class_of(&tips, split);
        assert_eq!(c.outcome, Outcome::Straight, "{name}: {}", c.reason);
        let s = c.trace.settled.unwrap();
        assert!((from..to).contains(&s), "{name}: settled at t {s}");
    }
}

/// A crack at 0.9 c_s that oscillates (λ 20, A 1) from x 200 to 300, then runs straight but for
/// a side branch's bump at x 330, and splits at x 380; its trace ends 20 after the split was seen.
fn oscillation_then_split() -> (Vec<TipSample>, SplitEvent) {
    let pi = std::f64::consts::PI;
    let tips = (0..=420)
        .map(|k| {
            let t = k as f64;
            let x = 20.0 + 0.9 * t;
            let wave = if (200.0..300.0).contains(&x) {
                (2.0 * pi * (x - 200.0) / 20.0).sin()
            } else {
                0.0
            };
            let bump = if (330.0..340.0).contains(&x) {
                1.5 * (pi * (x - 330.0) / 10.0).sin()
            } else {
                0.0
            };
            TipSample {
                t,
                x_tip: x,
                y_tip: wave + bump,
                v: 0.9,
                ..Default::default()
            }
        })
        .collect();
    let split = serde_json::from_value(serde_json::json!({
        "t": 400.0, "x": 380.0, "y": 0.0, "branch_length": 6.0, "branches": 2
    }))
    .unwrap();
    (tips, split)
}

#[test]
fn reclassify_brings_a_split_stored_the_old_way_up_to_date() {
    use crate::common::{sql, sql_write, text};
    use crate::sweep::run;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("one.toml"),
        "name = \"one\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 5\nfreeze_phi = true\n",
    )
    .unwrap();
    let db = d.join("one.db");
    let dbs = db.to_str().unwrap().to_string();
    let out = run(&["sweep", "run", "one.toml", "--db", &dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // What the final-window classifier stored for such a run: a split from a straight crack with
    // half a period, and no classifier version.
    let (tips, split) = oscillation_then_split();
    let stored: String = sql(&db, |c| {
        Box::pin(async move {
            sqlx::query_scalar("SELECT result_json FROM results")
                .fetch_one(c)
                .await
                .unwrap()
        })
    });
    let mut old: serde_json::Value = serde_json::from_str(&stored).unwrap();
    let o = old.as_object_mut().unwrap();
    for k in ["classifier", "settled", "stretch"] {
        o.remove(k);
    }
    o.insert("outcome".into(), "tip-split".into());
    o.insert("split_kind".into(), "symmetric".into());
    o.insert("periods".into(), 0.5.into());
    o.insert("wavelength".into(), serde_json::Value::Null);
    o.insert("split".into(), serde_json::to_value(split).unwrap());
    let (old, csv) = (old.to_string(), pfrac_solver::output::tip_csv(&tips));
    sql_write(&db, move |c| {
        Box::pin(async move {
            sqlx::query(
                "UPDATE results SET outcome = 'tip-split', split_kind = 'symmetric', \
                 periods = 0.5, wavelength = NULL, result_json = ?",
            )
            .bind(old)
            .execute(&mut *c)
            .await
            .unwrap();
            sqlx::query("UPDATE tip_series SET csv = ?")
                .bind(csv)
                .execute(&mut *c)
                .await
                .unwrap();
        })
    });
    let out = run(&["sweep", "reclassify", "one", "--db", &dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let said = text(&out.stdout);
    assert!(
        said.contains("tip-split (symmetric) → tip-split (asymmetric)")
            && said.contains("1 changed; 1 had been decided by an older classifier"),
        "{said}"
    );
    let (kind, l, json): (String, f64, String) = sql(&db, |c| {
        Box::pin(async move {
            sqlx::query_as("SELECT split_kind, wavelength, result_json FROM results")
                .fetch_one(c)
                .await
                .unwrap()
        })
    });
    assert_eq!(kind, "asymmetric");
    assert!((l - 20.0).abs() < 1.0, "λ = {l}");
    let now: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        now["classifier"],
        pfrac_solver::observers::classify::CLASSIFIER_VERSION
    );
    let x_from = now["stretch"]["x_from"].as_f64().unwrap();
    assert!((x_from - 200.0).abs() < 5.0, "{}", now["stretch"]);
    // Up to date now: a second pass changes nothing and finds no older result.
    let out = run(&["sweep", "reclassify", "one", "--db", &dbs], d);
    assert!(
        text(&out.stdout).contains("1 finished jobs classified again, 0 changed\n"),
        "{}",
        text(&out.stdout)
    );
}
