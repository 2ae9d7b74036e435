//! `pfrac peek`: what a run still going (or stopped) would report if it ended now, read from its
//! checkpoint without touching it.

use crate::campaign::{store_error, DEFAULT_DB};
use crate::BadInput;
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Classify the run a checkpoint holds as if it ended now: the state is rebuilt from the file
/// (with the scene saved in it), the built-in observers take their saved state, and the run is
/// finished as completed at the checkpoint's time. Prints result.json's fields as JSON on stdout
/// and the outcome line on stderr. The checkpoint is only read: the run resumes from it as
/// before. A 400² state takes a few seconds.
///
/// Examples: `pfrac peek runs/3a --snapshots /tmp/3a-now --tips /tmp/3a-now/tip.csv` (the run's
/// pictures and trace as they are now); `pfrac peek 41711aa82094 --db paper.db` (a campaign's
/// running or interrupted job, by its key as `pfrac query` shows it).
#[derive(Args)]
pub struct PeekArgs {
    /// A `pfrac run` directory (its checkpoint.pfck), a checkpoint file, or a campaign job's key
    /// (or a prefix only one job has): its checkpoint is DB.checkpoints/KEY.pfck beside --db.
    checkpoint: PathBuf,
    /// The store a job key is looked up in.
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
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
    } else if a.checkpoint.exists() || !is_key(&a.checkpoint) {
        a.checkpoint.clone()
    } else {
        job_checkpoint(&a.db, &a.checkpoint.to_string_lossy())?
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

/// Whether an argument reads as a job key or its prefix (hex digits) rather than a path.
fn is_key(arg: &Path) -> bool {
    let s = arg.to_string_lossy();
    !s.is_empty() && s.chars().all(|c| c.is_ascii_hexdigit())
}

/// The checkpoint of the store's job whose key starts with `prefix`.
fn job_checkpoint(db: &Path, prefix: &str) -> anyhow::Result<PathBuf> {
    let rt = tokio::runtime::Runtime::new()?;
    let key = rt.block_on(async {
        let store = pfrac_sweep::Store::open_read(db)
            .await
            .map_err(store_error)?;
        let key = crate::campaign::job_key(&store, db, prefix).await;
        store.close().await;
        key
    })?;
    let file = pfrac_sweep::checkpoint_dir(db).join(format!("{key}.pfck"));
    if !file.is_file() {
        return Err(BadInput(format!(
            "job {key} has no checkpoint ({}): it has not started, or it has finished and \
             `pfrac tips {key} --db {}` draws its trace",
            file.display(),
            db.display()
        ))
        .into());
    }
    Ok(file)
}
