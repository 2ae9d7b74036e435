//! `pfrac sweep reclassify`: the classifier again over a campaign's stored results, and what
//! changed, job by job; results an older classifier decided are brought up to date.

use crate::campaign::{campaign_name, store_error, DEFAULT_DB};
use crate::BadInput;
use clap::Args;
use pfrac_solver::observers::classify::CLASSIFIER_VERSION;
use pfrac_solver::Observables;
use pfrac_sweep::reclassify::{reclassify, ReclassifyError};
use pfrac_sweep::Store;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ReclassifyArgs {
    /// A campaign name or campaign file.
    campaign: String,
    /// The store (SQLite); it must exist.
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// Another threshold for every job: --set classify.amp_threshold=0.3 (repeatable; the keys of
    /// [classify] in `pfrac run --help`, except min_branch_length). Without it each job keeps
    /// the thresholds stored with its result.
    #[arg(long = "set", value_name = "classify.KEY=VALUE")]
    sets: Vec<String>,
    /// Print what would change and write nothing.
    #[arg(long)]
    dry_run: bool,
}

fn num(x: Option<f64>) -> String {
    x.map_or("null".into(), |v| format!("{v:.3}"))
}

fn outcome(s: &Observables) -> String {
    match (&s.outcome, &s.split_kind) {
        (Some(o), Some(k)) => format!("{o} ({k})"),
        (Some(o), None) => o.to_string(),
        (None, _) => "null".into(),
    }
}

pub async fn main(a: ReclassifyArgs) -> anyhow::Result<ExitCode> {
    let store = Store::open_existing(&a.db).await.map_err(store_error)?;
    let name = campaign_name(&a.campaign)?;
    let report = reclassify(&store, &name, &a.sets, a.dry_run)
        .await
        .map_err(|e| match e {
            ReclassifyError::Store(e) => store_error(e),
            ReclassifyError::BadSet(m) => BadInput(m).into(),
        })?;
    for c in &report.changed {
        let (b, n) = (&c.before, &c.after);
        println!(
            "{} {}: {} → {}; λ {} → {}, A {} → {}, v_steady {} → {}",
            &c.job_key[..12.min(c.job_key.len())],
            c.params,
            outcome(b),
            outcome(n),
            num(b.wavelength),
            num(n.wavelength),
            num(b.amplitude),
            num(n.amplitude),
            num(b.v_steady),
            num(n.v_steady)
        );
    }
    for (key, why) in &report.unreadable {
        eprintln!("{key}: left as it was: {why}");
    }
    println!(
        "{name}: {} finished jobs classified again, {} changed{}{}",
        report.examined,
        report.changed.len(),
        if report.outdated > 0 {
            format!(
                "; {} had been decided by an older classifier, now by version {CLASSIFIER_VERSION}",
                report.outdated
            )
        } else {
            String::new()
        },
        if a.dry_run {
            " (dry run: nothing written)"
        } else {
            ""
        }
    );
    store.close().await;
    Ok(if report.unreadable.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
