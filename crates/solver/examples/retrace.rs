//! Re-reads a run's tip.csv and prints what the trace analysis (SPEC §6) measures from it with
//! the default thresholds: an experiment tool for runs made before a change of the analysis.
//! With a time T, only the samples before it (what the classifier measures of a run that split
//! at T).
//!
//! `cargo run --release -p pfrac-solver --example retrace -- runs/osc/tip.csv [T]`

use pfrac_solver::analysis::analyze_trace;
use pfrac_solver::classify::ClassifyConfig;
use pfrac_solver::observe::TipSample;
use pfrac_solver::output::parse_tip_csv;

fn main() {
    let path = std::env::args().nth(1).expect("usage: retrace TIP_CSV [T]");
    let before: f64 = std::env::args()
        .nth(2)
        .map_or(f64::INFINITY, |t| t.parse().expect("T is a number"));
    let text = std::fs::read_to_string(&path).expect("read tip.csv");
    let tips: Vec<TipSample> = parse_tip_csv(&text)
        .expect("a tip log")
        .into_iter()
        .filter(|s| s.t < before)
        .collect();
    println!("{:#?}", analyze_trace(&tips, &ClassifyConfig::default()));
}
