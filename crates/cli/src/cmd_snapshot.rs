//! `pfrac sweep snapshot`: a consistent copy of a store, safe to take while campaigns write it
//! (the SQL is the store's, `Store::snapshot`); the copy is what goes into git, never the live
//! file. Not the run pictures of `snapshot.rs`.

use crate::campaign::{store_error, DEFAULT_DB};
use clap::Args;
use pfrac_sweep::Store;
use std::path::PathBuf;
use std::process::ExitCode;

/// Above this size a copy is too big to commit comfortably: say so, and how to thin it.
const COMMIT_LIMIT: u64 = 50 << 20;

/// Write a consistent copy of a store (SQLite's VACUUM INTO), safe while a campaign is writing
/// it: the copy holds every job and result committed before the copy began. Jobs running in the
/// live store are `interrupted` in the copy, so `sweep resume` from the copy runs them again
/// (from their start: checkpoints stay beside the live store) and never redoes a finished one.
/// An older copy at --out is replaced atomically (written to a temporary name beside it, checked
/// with PRAGMA integrity_check, renamed); --out must not be the live store itself.
///
/// A job's tip series (one CSV row every observe.tip_every steps) is most of a store: at h 0.1 a
/// run to t 800 logs about 2 800 rows, ≈ 0.65 MB, so a Fig. 4 campaign of 70 jobs holds ≈ 45 MB.
/// --thin-tips N keeps every Nth row and the last (noted in the copy's meta.tips_thinned); the
/// results (class, λ, A, ℓ, v) stay as measured, and `sweep reclassify` on the copy reads the
/// thinned series.
///
///   pfrac sweep snapshot --db paper.db --out results/paper.db --thin-tips 10
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct SnapshotArgs {
    /// The live store.
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// The copy (replaced if it is an older copy).
    #[arg(long)]
    out: PathBuf,
    /// Keep every Nth row of each tip series, and its last (N ≥ 2); all rows when left out.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(2..))]
    thin_tips: Option<u64>,
}

pub async fn main(a: SnapshotArgs) -> anyhow::Result<ExitCode> {
    let store = Store::open_read(&a.db).await.map_err(store_error)?;
    let done = store
        .snapshot(&a.out, a.thin_tips.map(|n| n as usize))
        .await
        .map_err(store_error);
    store.close().await;
    let s = done?;
    let mb = |b: f64| b / (1 << 20) as f64;
    eprintln!(
        "{}: {:.2} MB, {} jobs, {} results, {} running jobs interrupted in the copy; tip series \
         {:.2} MB{}",
        a.out.display(),
        mb(s.bytes as f64),
        s.jobs,
        s.results,
        s.interrupted,
        mb(s.tip_bytes as f64),
        match a.thin_tips {
            Some(n) => format!(" → {:.2} MB (every {n}th row)", mb(s.tip_bytes_kept as f64)),
            None => String::new(),
        }
    );
    if s.bytes > COMMIT_LIMIT {
        eprintln!(
            "warning: the copy is over {} MB; --thin-tips N keeps about 1/N of its tip series",
            COMMIT_LIMIT >> 20
        );
    }
    Ok(ExitCode::SUCCESS)
}
