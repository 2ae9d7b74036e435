//! `pfrac study`: the reports that say how far a run can be trusted. `stability` runs the
//! committed suite of hard scenes (`sweeps/stability.toml`), each against its expected behaviour;
//! `convergence` runs one scene at ladders of resolution and reports each observable's error
//! against the finest run with the wall time it cost (the convergence report lives in
//! `study_convergence.rs`).

use crate::BadInput;
use clap::{Args, Subcommand};
use pfrac_solver::{run, RunOptions, Scene, Status};
use serde::Deserialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Subcommand)]
pub enum StudyCmd {
    /// Run the stability suite: hard scenes (extreme e_c, strain, W/Γ0, β, h, every law) and
    /// print pass or fail per scene against its expected behaviour.
    Stability(StabilityArgs),
    /// Run one scene at ladders of h, dt_factor and box size; write the error of every observable
    /// against the finest run, the wall time, and the observed order (CSV, Markdown, a
    /// work-precision plot).
    Convergence(crate::study_convergence::ConvergenceArgs),
}

#[derive(Args)]
pub struct StabilityArgs {
    /// The suite file.
    #[arg(long, default_value = "sweeps/stability.toml")]
    suite: PathBuf,
    /// Where to write report.md and report.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Only the cases marked quick, with t_end capped at the suite's quick_t_end (what CI runs).
    #[arg(long)]
    quick: bool,
    /// Threads per case.
    #[arg(long, default_value_t = 2)]
    threads: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Suite {
    quick_t_end: f64,
    base: toml::Table,
    case: Vec<Case>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    name: String,
    what: String,
    expect: Expect,
    quick: bool,
    set: toml::Table,
}

/// What a case must show.
#[derive(Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum Expect {
    /// Completed, no NaN, energy bounded.
    Stable,
    /// Stable, and the adaptive Δt went below its start.
    Adapts,
    /// Stable, or diverged with a recorded reason.
    Handled,
}

#[derive(serde::Serialize)]
struct Row {
    name: String,
    what: String,
    expect: String,
    status: String,
    reason: Option<String>,
    dt: f64,
    dt_min: f64,
    energy_growth: f64,
    advance: f64,
    wall_seconds: f64,
    pass: bool,
}

impl Row {
    /// A case that produced no run: refused by validation, or crashed.
    fn failed(c: &Case, status: &str, reason: String, wall: f64) -> Row {
        Row {
            name: c.name.clone(),
            what: c.what.clone(),
            expect: format!("{:?}", c.expect).to_lowercase(),
            status: status.into(),
            reason: Some(reason),
            dt: f64::NAN,
            dt_min: f64::NAN,
            energy_growth: f64::NAN,
            advance: f64::NAN,
            wall_seconds: wall,
            pass: false,
        }
    }
}

pub fn main(cmd: StudyCmd) -> anyhow::Result<ExitCode> {
    match cmd {
        StudyCmd::Stability(a) => stability(a),
        StudyCmd::Convergence(a) => crate::study_convergence::main(a),
    }
}

fn stability(a: StabilityArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&a.suite)
        .map_err(|e| BadInput(format!("{}: {e}", a.suite.display())))?;
    let suite: Suite =
        toml::from_str(&text).map_err(|e| BadInput(format!("{}: {e}", a.suite.display())))?;
    let mut rows = Vec::new();
    println!(
        "{:<16} {:<8} {:<9} {:>8} {:>8} {:>7}  result",
        "case", "expect", "status", "dt_min/dt", "ΔE/E", "wall s"
    );
    for c in suite.case.iter().filter(|c| c.quick || !a.quick) {
        let mut table = suite.base.clone();
        for (k, v) in &c.set {
            pfrac_solver::model::scene::set_key(&mut table, k, v.clone())
                .map_err(|e| BadInput(format!("case {}: {e}", c.name)))?;
        }
        let mut scene =
            Scene::from_table(table).map_err(|e| BadInput(format!("case {}: {e}", c.name)))?;
        if a.quick {
            scene.t_end = scene.t_end.min(suite.quick_t_end);
        }
        let t0 = Instant::now();
        let opts = RunOptions {
            threads: Some(a.threads),
            ..Default::default()
        };
        let out =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&scene, opts, vec![])));
        let wall = t0.elapsed().as_secs_f64();
        let row = match out {
            Ok(Ok(o)) => {
                let r = &o.result;
                let (first, last) = (o.tips.first(), o.tips.last());
                let growth = match (first, last) {
                    (Some(f), Some(l)) => (l.total - f.total) / f.total.abs(),
                    _ => f64::NAN,
                };
                let advance = match (first, last) {
                    (Some(f), Some(l)) => l.x_tip - f.x_tip,
                    _ => f64::NAN,
                };
                let stable = r.status == Status::Completed
                    && growth.is_finite()
                    && growth < scene.energy_growth_tol;
                let pass = match c.expect {
                    Expect::Stable => stable,
                    Expect::Adapts => stable && r.dt_min < r.dt,
                    Expect::Handled => {
                        stable || (r.status == Status::Diverged && r.reason.is_some())
                    }
                };
                Row {
                    name: c.name.clone(),
                    what: c.what.clone(),
                    expect: format!("{:?}", c.expect).to_lowercase(),
                    status: r.status.as_str().into(),
                    reason: r.reason.clone(),
                    dt: r.dt,
                    dt_min: r.dt_min,
                    energy_growth: growth,
                    advance,
                    wall_seconds: wall,
                    pass,
                }
            }
            Ok(Err(e)) => Row::failed(c, "refused", e.to_string(), wall),
            Err(_) => Row::failed(c, "crashed", "panic".into(), wall),
        };
        println!(
            "{:<16} {:<8} {:<9} {:>9.3} {:>8.4} {:>7.1}  {}{}",
            row.name,
            row.expect,
            row.status,
            row.dt_min / row.dt,
            row.energy_growth,
            row.wall_seconds,
            if row.pass { "pass" } else { "FAIL" },
            row.reason
                .as_ref()
                .map(|r| format!(" ({r})"))
                .unwrap_or_default()
        );
        rows.push(row);
    }
    let failed = rows.iter().filter(|r| !r.pass).count();
    println!("{} passed, {} failed", rows.len() - failed, failed);
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)?;
        std::fs::write(
            dir.join("report.json"),
            serde_json::to_string_pretty(&rows)?,
        )?;
        let mut md = String::from("| case | what | expect | status | dt_min/dt | ΔE/E | advance (ξ) | wall (s) | result |\n|---|---|---|---|---|---|---|---|---|\n");
        for r in &rows {
            md.push_str(&format!(
                "| {} | {} | {} | {}{} | {:.3} | {:.4} | {:.1} | {:.1} | {} |\n",
                r.name,
                r.what,
                r.expect,
                r.status,
                r.reason
                    .as_ref()
                    .map(|x| format!(": {x}"))
                    .unwrap_or_default(),
                r.dt_min / r.dt,
                r.energy_growth,
                r.advance,
                r.wall_seconds,
                if r.pass { "pass" } else { "FAIL" }
            ));
        }
        std::fs::write(dir.join("report.md"), md)?;
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
