//! What the `sweep` subcommands and the commands that read a store share: the default store,
//! how store errors become exit codes, a campaign argument's name, registering a campaign's jobs
//! and deriving the next wave of one that refines.

use crate::BadInput;
use pfrac_sweep::refine::{self, FileColumns, Next};
use pfrac_sweep::{expand, Campaign, Expansion, Registration, Store, StoreError};
use std::path::Path;

/// The store used when --db is not given: `pfrac.db` in the current directory.
pub const DEFAULT_DB: &str = "pfrac.db";

/// Store errors that are the user's input (a foreign file, an edited campaign) exit with 2.
pub fn store_error(e: StoreError) -> anyhow::Error {
    match e {
        StoreError::Foreign { .. }
        | StoreError::Corrupt { .. }
        | StoreError::TooNew { .. }
        | StoreError::NoCampaign { .. }
        | StoreError::CampaignChanged { .. }
        | StoreError::Refused { .. } => BadInput(e.to_string()).into(),
        StoreError::Io { .. } | StoreError::Db { .. } => anyhow::Error::new(e),
    }
}

/// A campaign file's expansion, with a note for each point that is another's job: checked before
/// any store is opened, so that a bad campaign creates nothing.
pub fn expand_noted(campaign: &Campaign) -> anyhow::Result<Expansion> {
    let expansion = expand(campaign).map_err(|e| BadInput(e.to_string()))?;
    for (dup, first) in &expansion.duplicates {
        eprintln!("note: {dup} is the same job as {first}; it runs once");
    }
    Ok(expansion)
}

/// Registers a campaign with every job it holds (for a campaign that refines: its start points and
/// the stored points of its waves, resolved through the file as it is now); the registration and
/// the file's columns.
pub async fn register(
    store: &Store,
    campaign: &Campaign,
    expansion: Expansion,
    must_exist: bool,
) -> anyhow::Result<(Registration, FileColumns)> {
    let cols = refine::file_columns(campaign, &expansion);
    let refined = if campaign.refine.is_some() {
        store
            .refined_points(&campaign.name)
            .await
            .map_err(store_error)?
    } else {
        Vec::new()
    };
    let jobs = refine::all_jobs(campaign, expansion.jobs, &cols, &refined)
        .map_err(|e| BadInput(e.to_string()))?;
    let reg = store
        .register(campaign, &jobs, must_exist)
        .await
        .map_err(store_error)?;
    if reg.reused > 0 {
        eprintln!(
            "campaign {}: {} of the {} jobs added took the stored result of the same job in \
             another campaign",
            campaign.name, reg.reused, reg.added
        );
    }
    Ok((reg, cols))
}

/// What [`next_wave`] did.
pub enum WaveStep {
    /// Added a wave (of this many jobs; none where another process stored it first).
    Added(usize),
    /// Jobs of the current wave can still run (elsewhere, or failed with retries left).
    Unfinished(usize),
    /// Every bracket is at most `tol` wide (or none is left to cut).
    Done,
}

/// Derives the next wave of a campaign that refines from the store and adds it, for `width`
/// slots; prints one line saying what it did and how long deriving and storing it took.
pub async fn next_wave(
    store: &Store,
    campaign: &Campaign,
    cols: &FileColumns,
    campaign_id: i64,
    max_failures: u32,
    width: usize,
) -> anyhow::Result<WaveStep> {
    let t0 = std::time::Instant::now();
    let rows = store.refine_state(campaign_id).await.map_err(store_error)?;
    let next = refine::next(campaign, cols, &rows, max_failures, width)
        .map_err(|e| BadInput(e.to_string()))?;
    let name = &campaign.name;
    Ok(match next {
        Next::Unfinished(n) => WaveStep::Unfinished(n),
        Next::Done => {
            let r = campaign.refine.as_ref().expect("refines");
            eprintln!(
                "campaign {name}: {}",
                bracket_summary(&rows, r, max_failures)
            );
            WaveStep::Done
        }
        Next::Wave {
            number,
            jobs,
            brackets,
        } => {
            let (added, reused) = store
                .add_wave(campaign_id, number, &jobs)
                .await
                .map_err(store_error)?;
            eprintln!(
                "campaign {name}: wave {number}: {} points in {brackets} open brackets{} \
                 (derived from {} stored jobs and stored in {:.1} ms)",
                jobs.len(),
                if reused > 0 {
                    format!(", {reused} with a stored result")
                } else {
                    String::new()
                },
                rows.len(),
                t0.elapsed().as_secs_f64() * 1e3
            );
            WaveStep::Added(added)
        }
    })
}

/// `3 boundaries resolved, 1 unresolved (an end without a class), 0 open, in 2 columns`.
pub fn bracket_summary(
    rows: &[pfrac_sweep::RefineRow],
    r: &pfrac_sweep::Refine,
    max_failures: u32,
) -> String {
    let cols = refine::columns(&r.axis, rows, max_failures);
    let mut n = [0usize; 3];
    for b in cols.iter().flat_map(|c| c.brackets()) {
        n[b.state(r.tol) as usize] += 1;
    }
    format!(
        "{} boundaries resolved to tol {}, {} unresolved (an end without a class), {} open, \
         in {} columns ({} jobs); `pfrac boundaries` lists them",
        n[refine::BracketState::Resolved as usize],
        r.tol,
        n[refine::BracketState::Unresolved as usize],
        n[refine::BracketState::Open as usize],
        cols.len(),
        rows.len()
    )
}

/// The store's rows ([`Store::rows`]) of one campaign (which must be in it) or of all, for the
/// commands that only read: `query`, `diagram`, `wavelength`.
pub fn read_rows(db: &Path, campaign: Option<&str>) -> anyhow::Result<Vec<pfrac_sweep::QueryRow>> {
    let rt = tokio::runtime::Runtime::new()?;
    rt.block_on(async {
        let store = Store::open_read(db).await.map_err(store_error)?;
        if let Some(c) = campaign {
            store.campaign(c).await.map_err(store_error)?;
        }
        let rows = store.rows(campaign).await.map_err(store_error);
        store.close().await;
        rows
    })
}

/// The one job of the store whose key starts with `prefix` (`pfrac query` shows 12 characters).
pub async fn job_key(store: &Store, db: &Path, prefix: &str) -> anyhow::Result<String> {
    let keys = store.job_keys_starting(prefix).await.map_err(store_error)?;
    match keys.as_slice() {
        [k] => Ok(k.clone()),
        [] => Err(BadInput(format!("no job {prefix} in {}", db.display())).into()),
        _ => Err(BadInput(format!(
            "{} jobs start with {prefix}: give more of the key",
            keys.len()
        ))
        .into()),
    }
}

/// A campaign argument: a name, or a campaign file whose `name` is taken.
pub fn campaign_name(arg: &str) -> anyhow::Result<String> {
    let p = Path::new(arg);
    if arg.ends_with(".toml") || p.is_file() {
        let c = Campaign::from_file(p).map_err(|e| BadInput(e.to_string()))?;
        Ok(c.name)
    } else {
        Ok(arg.to_string())
    }
}
