//! Re-reads a run's tip.csv and prints what the trace analysis (SPEC §6) measures from it with
//! the default thresholds: an experiment tool for runs made before a change of the analysis.
//! With a time T, only the samples before it. Given a run directory instead, classifies the run
//! again as the current classifier would (its stored thresholds and split, as
//! `pfrac sweep reclassify` does for a campaign) and prints the class and the measurements.
//!
//! `cargo run --release -p pfrac-solver --example retrace -- runs/osc/tip.csv [T]`
//! `cargo run --release -p pfrac-solver --example retrace -- runs/osc`

use pfrac_solver::model::observing::ClassifyConfig;
use pfrac_solver::observers::analysis::analyze_trace;
use pfrac_solver::observers::classify::{classify_result, Outcome, SplitKind};
use pfrac_solver::observers::observe::TipSample;
use pfrac_solver::observers::result::RunResult;
use pfrac_solver::output::parse_tip_csv;
use std::path::Path;

fn tips_of(path: &Path) -> Vec<TipSample> {
    let text = std::fs::read_to_string(path).expect("read tip.csv");
    parse_tip_csv(&text).expect("a tip log")
}

fn main() {
    let arg = std::env::args()
        .nth(1)
        .expect("usage: retrace TIP_CSV [T] | retrace RUN_DIR");
    let path = Path::new(&arg);
    if path.is_dir() {
        let text = std::fs::read_to_string(path.join("result.json")).expect("read result.json");
        let mut result: RunResult = serde_json::from_str(&text).expect("a result.json");
        let cfg = result.observables.classify.clone().unwrap_or_default();
        classify_result(&cfg, &tips_of(&path.join("tip.csv")), &mut result);
        let o = &result.observables;
        println!(
            "{} {}: {}\nv_steady {:?}, amplitude {:?}, λ {:?}, periods {:?}, onset {:?}",
            o.outcome.map_or("-", Outcome::as_str),
            o.split_kind.map_or("", SplitKind::as_str),
            o.outcome_reason.as_deref().unwrap_or(""),
            o.v_steady,
            o.amplitude,
            o.wavelength,
            o.periods,
            o.onset_distance
        );
        return;
    }
    let before: f64 = std::env::args()
        .nth(2)
        .map_or(f64::INFINITY, |t| t.parse().expect("T is a number"));
    let tips: Vec<TipSample> = tips_of(path).into_iter().filter(|s| s.t < before).collect();
    println!("{:#?}", analyze_trace(&tips, &ClassifyConfig::default()));
}
