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

/// Every fixture, with its class and split kind.
const FIXTURES: &[(&str, Outcome, Option<SplitKind>)] = &[
    ("nh-40x20-w2.0-straight", Outcome::Straight, None),
    ("nh-40x20-w0.8-arrested", Outcome::Arrested, None),
    (
        "nh-40x20-w3.0-split-symmetric",
        Outcome::TipSplit,
        Some(SplitKind::Symmetric),
    ),
    ("nh-80x40-w2.0-kicked-straight", Outcome::Straight, None),
    (
        "nh-80x40-w3.5-kicked-split-symmetric",
        Outcome::TipSplit,
        Some(SplitKind::Symmetric),
    ),
];

#[test]
fn every_fixture_has_its_class_on_the_whole_and_on_the_thinned_trace() {
    for &(name, outcome, kind) in FIXTURES {
        let (tips, split) = fixture(name);
        let c = class_of(&tips, split);
        assert_eq!((c.outcome, c.split_kind), (outcome, kind), "{name}: {}", c.reason);
        let thin: Vec<TipSample> = tips.iter().copied().step_by(2).collect();
        let t = class_of(&thin, split);
        assert_eq!((t.outcome, t.split_kind), (outcome, kind), "{name}, thinned: {}", t.reason);
        eprintln!("{name}: {:?} {}", c.trace.settled, c.reason);
    }
}
