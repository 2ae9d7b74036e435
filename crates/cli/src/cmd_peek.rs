//! `pfrac peek`: what a run still going (or stopped) would report if it ended now, read from its
//! checkpoint without touching it.

use crate::BadInput;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Classify the run a checkpoint holds as if it ended now: the state is rebuilt from the file
/// (with the scene saved in it), the built-in observers take their saved state, and the run is
/// finished as completed at the checkpoint's time. Prints result.json's fields as JSON on stdout
/// and the outcome line on stderr. The checkpoint is only read: the run resumes from it as
/// before. A 400² state takes a few seconds.
///
/// Example: `pfrac peek runs/3a --snapshots /tmp/3a-now --tips /tmp/3a-now/tip.csv` (the run's
/// pictures and trace as they are now).
#[derive(Args)]
pub struct PeekArgs {
    /// A `pfrac run` directory (its checkpoint.pfck) or a checkpoint file: a campaign's running
    /// or interrupted job keeps its own as DB.checkpoints/KEY.pfck.
    checkpoint: PathBuf,
    /// Also draw the snapshots of the state (every field, a tip close-up, the trace) into DIR.
    #[arg(long, value_name = "DIR")]
    snapshots: Option<PathBuf>,
    /// Also write the tip log so far to this file, in tip.csv's form (`pfrac tips FILE --png`
    /// draws it; `-`: stdout, after the JSON).
    #[arg(long, value_name = "FILE")]
    tips: Option<PathBuf>,
    /// Worker threads for the observers' passes.
    #[arg(long)]
    threads: Option<usize>,
}

pub fn main(a: PeekArgs) -> anyhow::Result<ExitCode> {
    let file = if a.checkpoint.is_dir() {
        a.checkpoint.join("checkpoint.pfck")
    } else {
        a.checkpoint.clone()
    };
    let bytes = std::fs::read(&file).map_err(|e| BadInput(format!("{}: {e}", file.display())))?;
    let mut extra: Vec<Box<dyn pfrac_solver::observers::observe::Observer>> = Vec::new();
    if let Some(dir) = &a.snapshots {
        // Never due during a peek: only its pictures at the end are drawn.
        extra.push(Box::new(crate::snapshot::SnapshotObserver::new(
            f64::INFINITY,
            dir.clone(),
        )));
    }
    let peek = || pfrac_solver::peek(&bytes, extra);
    let out = match a.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()?
            .install(peek),
        None => peek(),
    }
    .map_err(|e| BadInput(format!("{}: {e}", file.display())))?;
    if let Some(o) = crate::cmd_run::r_outcome(&out.result) {
        eprintln!("{o}");
    }
    println!("{}", serde_json::to_string_pretty(&out.result)?);
    if let Some(path) = &a.tips {
        let csv = pfrac_solver::output::tip_csv(&out.tips);
        if path.as_os_str() == "-" {
            print!("{csv}");
        } else {
            std::fs::write(path, csv).map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
