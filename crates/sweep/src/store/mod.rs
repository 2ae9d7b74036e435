//! The store: one SQLite file (WAL, busy timeout) holding campaigns, jobs, results and tip series,
//! shared safely by any number of `pfrac sweep` processes. The schema is `migrations/` at the top
//! of the repository, applied on open. A file that is not a pfrac store is refused before anything
//! is written to it. Scenes stored by an earlier pfrac are brought to the current canonical form
//! on open ([`Store::upgrade_scenes`]).
//!
//! Here: the types, claiming, finishing and reading jobs. `open` opens, migrates and upgrades;
//! `register` stores a campaign's jobs and waves; `results` writes a finished job's result row;
//! `slurm` and `reclassify` hold those commands' SQL; `status` what `sweep status` counts;
//! `snapshot` writes a consistent copy of a live store.
//!
//! Invariants: a job is claimed by one atomic `UPDATE … RETURNING`; its result and its final status
//! are written in one transaction (so a SIGKILL leaves either both or neither); `results.job_id` is
//! the primary key, so a job can never hold two results.

use crate::campaign::Campaign;
use crate::job::{toml_to_json, Job, JobKey};
use pfrac_solver::model::upgrade::CHANGED_DEFAULTS;
use pfrac_solver::{Outcome, RunResult, Scene, SplitKind, SOLVER_VERSION};
use serde_json::{json, Value};
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};
use sqlx::{Connection, Row};
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use thiserror::Error;

mod open;
mod reclassify;
mod register;
mod results;
mod slurm;
mod snapshot;
mod status;

use open::changed_defaults;
pub(crate) use open::rekey_checkpoint;
pub(crate) use results::{bind_result_columns, insert_result, RESULT_COLUMNS};
pub use snapshot::{thin_tips, Snapshot};
pub use status::{Counts, Unfinished};
/// Where the jobs of the store `db` keep their checkpoints: `DB.checkpoints/` beside it, one
/// `KEY.pfck` a job (a `sweep run`'s; Slurm jobs keep theirs in the submission's folder).
pub fn checkpoint_dir(db: &Path) -> PathBuf {
    let mut name = db.file_name().unwrap_or_default().to_os_string();
    name.push(".checkpoints");
    db.with_file_name(name)
}

/// `PRAGMA application_id` of a pfrac store: "pfrc".
pub const APPLICATION_ID: i32 = 0x7066_7263;
/// The store format this build writes (`meta.format_version`).
pub const FORMAT_VERSION: u32 = 1;
/// How long a writer waits for another process's transaction before giving up.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(60);

pub(crate) const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";
/// A job submitted to Slurm and not yet settled by `collect` is not for a local runner.
const NOT_ON_SLURM: &str = "id NOT IN (SELECT job_id FROM slurm_tasks WHERE active = 1)";

/// Why the store refused or failed.
#[derive(Debug, Error)]
pub enum StoreError {
    #[error("{path}: not a pfrac store ({why}); the file was left as it is")]
    Foreign { path: PathBuf, why: String },
    #[error("{path}: the database is damaged ({why}); the file was left as it is")]
    Corrupt { path: PathBuf, why: String },
    #[error("{path}: {why}")]
    Io { path: PathBuf, why: String },
    /// An operation that would harm a file it was pointed at; nothing was written.
    #[error("{path}: {why}; nothing was written")]
    Refused { path: PathBuf, why: String },
    #[error("{path}: {context}: {source}")]
    Db {
        path: PathBuf,
        context: &'static str,
        source: sqlx::Error,
    },
    #[error("{path}: this store was written by a newer pfrac ({why})")]
    TooNew { path: PathBuf, why: String },
    #[error("no campaign `{name}` in {path}{hint}")]
    NoCampaign {
        path: PathBuf,
        name: String,
        hint: String,
    },
    #[error(
        "campaign `{name}` in {path} was registered from a different file; its old results would \
         be mixed with the new ones. What changed:\n{}\n\
         Extending an axis (adding points) is allowed; anything else needs a new `name` \
         (or another --db), or, while none of its jobs has a result, `pfrac sweep forget {name}` \
         first.",
        changes.iter().map(|c| format!("  - {c}")).collect::<Vec<_>>().join("\n")
    )]
    CampaignChanged {
        path: PathBuf,
        name: String,
        changes: Vec<String>,
    },
}

/// Where a job stands. Stored as its kebab-case string.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum JobStatus {
    /// Not started yet.
    Pending,
    /// Claimed by a live process.
    Running,
    /// Stopped from outside, or its process died: run again on resume.
    Interrupted,
    /// Finished with a result whose status is `completed`.
    Completed,
    /// Finished with a result whose status is `diverged`: deterministic, never retried.
    Diverged,
    /// The run failed as a computation (panic, I/O); retried up to a limit.
    Failed,
}

impl JobStatus {
    pub const ALL: [JobStatus; 6] = [
        JobStatus::Pending,
        JobStatus::Running,
        JobStatus::Interrupted,
        JobStatus::Completed,
        JobStatus::Diverged,
        JobStatus::Failed,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Pending => "pending",
            JobStatus::Running => "running",
            JobStatus::Interrupted => "interrupted",
            JobStatus::Completed => "completed",
            JobStatus::Diverged => "diverged",
            JobStatus::Failed => "failed",
        }
    }

    pub fn parse(s: &str) -> Option<JobStatus> {
        JobStatus::ALL.into_iter().find(|j| j.as_str() == s)
    }

    /// Has a result row and will not run again.
    pub fn is_final(self) -> bool {
        match self {
            JobStatus::Completed | JobStatus::Diverged => true,
            JobStatus::Pending
            | JobStatus::Running
            | JobStatus::Interrupted
            | JobStatus::Failed => false,
        }
    }
}

/// The process that runs jobs: written into `jobs.owner` so others can tell whether it is alive.
#[derive(Clone, Debug)]
pub struct Owner {
    pub id: String,
    pub host: String,
    pub pid: u32,
}

impl Owner {
    /// This process.
    pub fn this_process() -> Owner {
        let host = hostname();
        let pid = std::process::id();
        let nonce = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        Owner {
            id: format!("{host}:{pid}:{nonce:x}"),
            host,
            pid,
        }
    }
}

/// The host name (from the kernel; `unknown` where there is none).
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// Whether a process of this host is alive (a zombie counts as dead).
pub fn pid_alive(pid: u32) -> bool {
    use nix::errno::Errno;
    use nix::sys::signal::kill;
    use nix::unistd::Pid;
    let Ok(raw) = i32::try_from(pid) else {
        return false;
    };
    if raw <= 0 {
        return false;
    }
    match kill(Pid::from_raw(raw), None) {
        Ok(()) => {}
        Err(Errno::ESRCH) => return false,
        Err(_) => return true,
    }
    // A killed child that its parent has not reaped yet still answers kill(0).
    match std::fs::read_to_string(format!("/proc/{raw}/stat")) {
        Ok(stat) => stat
            .rsplit_once(')')
            .map(|(_, rest)| !rest.trim_start().starts_with('Z'))
            .unwrap_or(true),
        Err(_) => true,
    }
}

/// Unix seconds now.
pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// A campaign as stored.
#[derive(Clone, Debug)]
pub struct CampaignRow {
    pub id: i64,
    pub name: String,
    pub source_path: String,
    pub solver_version: String,
    pub created_at: String,
    pub updated_at: String,
}

/// What registering a campaign file did.
#[derive(Clone, Debug)]
pub struct Registration {
    pub campaign_id: i64,
    pub created: bool,
    /// Jobs added now (all of them for a new campaign; new points of an extended axis otherwise).
    pub added: usize,
    pub total: usize,
    /// What differs from the stored spec (empty when unchanged or new).
    pub changes: Vec<String>,
    /// Of the jobs added, those that took the result of the same job (same key) of another
    /// campaign in the store instead of running.
    pub reused: usize,
}

/// One job of a campaign as refinement sees it ([`Store::refine_state`]).
#[derive(Clone, Debug)]
pub struct RefineRow {
    pub key: String,
    /// Its axis values, as `params_json`.
    pub params: Value,
    pub status: JobStatus,
    pub failures: i64,
    pub outcome: Option<Outcome>,
    pub split_kind: Option<SplitKind>,
    pub wave: u32,
    /// It took another campaign's result of the same key instead of running.
    pub reused: bool,
    pub material: String,
    pub gamma0_over_mu_xi: f64,
    pub w_over_gamma0: f64,
}

/// A job handed to a runner.
#[derive(Clone, Debug)]
pub struct Claimed {
    pub id: i64,
    pub key: String,
    pub params: Value,
    pub scene_json: String,
    pub attempts: i64,
}

impl Claimed {
    /// `w_over_gamma0=1.5 e_c=0.02 material=nh`.
    pub fn label(&self) -> String {
        label_of(&self.params)
    }
}

/// How a claimed job ended, as the runner reports it.
pub enum Finish<'a> {
    /// A result (completed or diverged) and its tip log as CSV.
    Result {
        result: &'a RunResult,
        tips_csv: &'a str,
        threads: usize,
    },
    /// Stopped from outside: no result, run again later.
    Interrupted,
    /// An execution failure (panic, error): no result, retried up to the limit.
    Failed(String),
}

/// One job with its parameters and, where finished, its observables (see [`Store::rows`]).
pub type QueryRow = Vec<(String, Value)>;

/// The store, a handle to a pool of connections to one file. Cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    pub(crate) pool: SqlitePool,
    path: PathBuf,
    /// The migrated copy a store of an older schema is read through ([`Store::open_read`]),
    /// removed when the last handle goes.
    _copy: Option<std::sync::Arc<tempfile::TempDir>>,
}

impl Store {
    /// Opens a store, creating it if the file does not exist. An existing file must be a pfrac
    /// store (application_id and meta table) and pass SQLite's quick check, or it is refused and
    /// left untouched.
    pub async fn open(path: &Path) -> Result<Store, StoreError> {
        Store::open_with(path, true).await
    }

    /// Opens an existing store to run or change it (migrating it where it is older than this
    /// build); a missing file is an error.
    pub async fn open_existing(path: &Path) -> Result<Store, StoreError> {
        Store::open_with(path, false).await
    }

    /// Opens an existing store only to read it (`query`, `diagram`, `wavelength`, `tips`,
    /// `boundaries`, `peek`, `sweep status`, `sweep snapshot`): the file is never written, so a
    /// store committed under results/, or the live store of a campaign an older build is
    /// running, stays byte for byte as it was. A store of this build's schema is read in place
    /// over read-only connections; an older one (a migration or a scene upgrade this build would
    /// apply) through a migrated copy in a temporary folder, which goes with the last handle.
    pub async fn open_read(path: &Path) -> Result<Store, StoreError> {
        Store::open_read_with(path).await
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub(crate) fn db(&self, context: &'static str) -> impl FnOnce(sqlx::Error) -> StoreError + '_ {
        move |source| StoreError::Db {
            path: self.path.clone(),
            context,
            source,
        }
    }

    /// A TEXT column that holds one of an enum's names ([`pfrac_solver::Outcome`],
    /// [`pfrac_solver::SplitKind`]), or NULL. A name this build does not know is a damaged store.
    pub(crate) fn named<T>(
        &self,
        r: &sqlx::sqlite::SqliteRow,
        i: usize,
    ) -> Result<Option<T>, StoreError>
    where
        T: FromStr<Err = pfrac_solver::UnknownName>,
    {
        r.get::<Option<String>, _>(i)
            .map(|s| s.parse())
            .transpose()
            .map_err(|e: pfrac_solver::UnknownName| StoreError::Corrupt {
                path: self.path.clone(),
                why: e.to_string(),
            })
    }

    /// Closes the pool (checkpoints the WAL when this was the last connection).
    pub async fn close(&self) {
        self.pool.close().await;
    }

    /// Marks `running` jobs of processes that are gone as `interrupted`: same host and a dead pid,
    /// or a heartbeat older than `stale_after` (another host, or a hung process). A live process's
    /// jobs are left alone. Returns how many were reclaimed.
    pub async fn reclaim(
        &self,
        campaign_id: i64,
        me: &Owner,
        stale_after: Duration,
    ) -> Result<usize, StoreError> {
        let rows = sqlx::query(
            "SELECT id, owner, host, pid, heartbeat FROM jobs WHERE campaign_id = ? AND status = 'running'",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("reclaim"))?;
        let now = unix_now();
        let mut n = 0;
        for r in rows {
            let id: i64 = r.get(0);
            let owner: Option<String> = r.get(1);
            let host: Option<String> = r.get(2);
            let pid: Option<i64> = r.get(3);
            let hb: Option<f64> = r.get(4);
            if owner.as_deref() == Some(me.id.as_str()) {
                continue;
            }
            let stale = hb
                .map(|h| now - h > stale_after.as_secs_f64())
                .unwrap_or(true);
            let dead_here = host.as_deref() == Some(me.host.as_str())
                && pid
                    .map(|p| p as u32 == me.pid || !pid_alive(p as u32))
                    .unwrap_or(true);
            if !(stale || dead_here) {
                continue;
            }
            let why = if dead_here {
                format!(
                    "its process {} on {} is gone",
                    pid.unwrap_or(0),
                    host.as_deref().unwrap_or("?")
                )
            } else {
                format!(
                    "no heartbeat from {} for {:.0} s",
                    owner.as_deref().unwrap_or("?"),
                    hb.map(|h| now - h).unwrap_or(f64::INFINITY)
                )
            };
            // Compare-and-set on the owner: only this row, only if nobody else took it meanwhile.
            let done = sqlx::query(
                "UPDATE jobs SET status = 'interrupted', owner = NULL, last_error = ? \
                 WHERE id = ? AND status = 'running' AND owner IS ?",
            )
            .bind(format!("reclaimed: {why}"))
            .bind(id)
            .bind(&owner)
            .execute(&self.pool)
            .await
            .map_err(self.db("reclaim"))?;
            n += done.rows_affected() as usize;
        }
        Ok(n)
    }

    /// Claims the next runnable job (pending or interrupted first, then failed ones with fewer than
    /// `max_failures` failures), atomically: two processes never get the same job.
    pub async fn claim(
        &self,
        campaign_id: i64,
        me: &Owner,
        max_failures: u32,
    ) -> Result<Option<Claimed>, StoreError> {
        // Two single statements, each atomic: the never-run and interrupted jobs first (through a
        // partial index, so the cost does not grow with the finished jobs), then failed ones due a
        // retry.
        let mut row = None;
        for pick in [
            "SELECT id FROM jobs WHERE campaign_id = ?5 AND status IN ('pending', 'interrupted') \
             AND ?6 IS NOT NULL AND {NOT_ON_SLURM} ORDER BY ordinal LIMIT 1",
            "SELECT id FROM jobs WHERE campaign_id = ?5 AND status = 'failed' AND failures < ?6 \
             AND {NOT_ON_SLURM} ORDER BY ordinal LIMIT 1",
        ] {
            row = sqlx::query(&format!(
                "UPDATE jobs SET status = 'running', owner = ?1, host = ?2, pid = ?3, heartbeat = ?4, \
                 attempts = attempts + 1, started_at = {NOW}, finished_at = NULL \
                 WHERE id = ({}) RETURNING id, key, params_json, scene_json, attempts",
                pick.replace("{NOT_ON_SLURM}", NOT_ON_SLURM)
            ))
            .bind(&me.id)
            .bind(&me.host)
            .bind(me.pid as i64)
            .bind(unix_now())
            .bind(campaign_id)
            .bind(max_failures as i64)
            .fetch_optional(&self.pool)
            .await
            .map_err(self.db("claim"))?;
            if row.is_some() {
                break;
            }
        }
        Ok(row.map(|r| Claimed {
            id: r.get(0),
            key: r.get(1),
            params: serde_json::from_str(&r.get::<String, _>(2)).unwrap_or(Value::Null),
            scene_json: r.get(3),
            attempts: r.get(4),
        }))
    }

    /// Refreshes the heartbeat of every job this process runs.
    pub async fn heartbeat(&self, me: &Owner) -> Result<(), StoreError> {
        sqlx::query("UPDATE jobs SET heartbeat = ? WHERE owner = ? AND status = 'running'")
            .bind(unix_now())
            .bind(&me.id)
            .execute(&self.pool)
            .await
            .map_err(self.db("heartbeat"))?;
        Ok(())
    }

    /// Records how a claimed job ended: the result row, the tip series and the final status in one
    /// transaction. Returns false (and writes nothing) if the job is no longer ours (it was
    /// reclaimed after a lost heartbeat).
    pub async fn finish(
        &self,
        job_id: i64,
        me: &Owner,
        how: Finish<'_>,
    ) -> Result<bool, StoreError> {
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("finish"))?;
        let (status, error, failed) = match &how {
            Finish::Result { result, .. } => (
                match result.status {
                    pfrac_solver::Status::Completed => JobStatus::Completed,
                    pfrac_solver::Status::Diverged => JobStatus::Diverged,
                    pfrac_solver::Status::Interrupted => JobStatus::Interrupted,
                },
                None,
                0,
            ),
            Finish::Interrupted => (JobStatus::Interrupted, None, 0),
            Finish::Failed(msg) => (JobStatus::Failed, Some(msg.clone()), 1),
        };
        let upd = sqlx::query(&format!(
            "UPDATE jobs SET status = ?, owner = NULL, heartbeat = NULL, last_error = ?, \
             failures = failures + ?, finished_at = CASE WHEN ? THEN {NOW} ELSE NULL END \
             WHERE id = ? AND owner = ? AND status = 'running'"
        ))
        .bind(status.as_str())
        .bind(&error)
        .bind(failed)
        .bind(status.is_final())
        .bind(job_id)
        .bind(&me.id)
        .execute(&mut *tx)
        .await
        .map_err(self.db("finish"))?;
        if upd.rows_affected() != 1 {
            tx.rollback().await.map_err(self.db("finish"))?;
            return Ok(false);
        }
        if let Finish::Result {
            result,
            tips_csv,
            threads,
        } = how
        {
            if status.is_final() {
                insert_result(&mut tx, job_id, result, tips_csv, &me.host, threads)
                    .await
                    .map_err(self.db("finish"))?;
            }
        }
        tx.commit().await.map_err(self.db("finish"))?;
        Ok(true)
    }

    /// Every campaign, by name.
    pub async fn campaigns(&self) -> Result<Vec<CampaignRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, name, source_path, solver_version, created_at, updated_at FROM campaigns ORDER BY name",
        )
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("campaigns"))?;
        Ok(rows
            .iter()
            .map(|r| CampaignRow {
                id: r.get(0),
                name: r.get(1),
                source_path: r.get(2),
                solver_version: r.get(3),
                created_at: r.get(4),
                updated_at: r.get(5),
            })
            .collect())
    }

    /// The campaign called `name`.
    pub async fn campaign(&self, name: &str) -> Result<CampaignRow, StoreError> {
        let all = self.campaigns().await?;
        let names: Vec<String> = all.iter().map(|c| c.name.clone()).collect();
        all.into_iter()
            .find(|c| c.name == name)
            .ok_or_else(|| StoreError::NoCampaign {
                path: self.path.clone(),
                name: name.into(),
                hint: if names.is_empty() {
                    " (it holds no campaigns)".into()
                } else {
                    format!(" (it has: {})", names.join(", "))
                },
            })
    }

    /// One row per job of `campaign` (all campaigns with `None`), in run order: who and where
    /// (`campaign`, `job`, `job_status`, `attempts`, ...), the scene keys (dotted for nested
    /// tables: `observe.tip_every`), `gamma0_over_mu_xi`, then every `result.json` field of a
    /// finished job. A scene key that a result field shares (`dt`, `schema_version`) is kept as
    /// `scene.<key>`.
    pub async fn rows(&self, campaign: Option<&str>) -> Result<Vec<QueryRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT c.name, j.key, j.status, j.attempts, j.failures, j.host, j.started_at, j.finished_at, \
             j.last_error, j.params_json, j.scene_json, j.gamma0_over_mu_xi, r.result_json \
             FROM jobs j JOIN campaigns c ON c.id = j.campaign_id LEFT JOIN results r ON r.job_id = j.id \
             WHERE (?1 IS NULL OR c.name = ?1) ORDER BY c.name, j.ordinal",
        )
        .bind(campaign)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("query"))?;
        let mut out = Vec::with_capacity(rows.len());
        for r in rows {
            let mut row: QueryRow = vec![
                ("campaign".into(), Value::String(r.get(0))),
                ("job".into(), Value::String(r.get(1))),
                ("job_status".into(), Value::String(r.get(2))),
                ("attempts".into(), json!(r.get::<i64, _>(3))),
                ("failures".into(), json!(r.get::<i64, _>(4))),
                ("host".into(), json!(r.get::<Option<String>, _>(5))),
                ("started_at".into(), json!(r.get::<Option<String>, _>(6))),
                ("finished_at".into(), json!(r.get::<Option<String>, _>(7))),
                ("last_error".into(), json!(r.get::<Option<String>, _>(8))),
            ];
            let params: Value = serde_json::from_str(&r.get::<String, _>(9)).unwrap_or(Value::Null);
            row.push(("params".into(), params));
            let scene: Value = serde_json::from_str(&r.get::<String, _>(10)).unwrap_or(Value::Null);
            let mut scene_flat = Vec::new();
            flatten("", &scene, &mut scene_flat);
            let result: Option<Value> = r
                .get::<Option<String>, _>(12)
                .and_then(|s| serde_json::from_str(&s).ok());
            let result_keys: HashSet<String> = match &result {
                Some(Value::Object(m)) => m.keys().cloned().collect(),
                _ => HashSet::new(),
            };
            for (k, v) in scene_flat {
                if result_keys.contains(&k) {
                    row.push((format!("scene.{k}"), v));
                } else {
                    row.push((k, v));
                }
            }
            row.push(("gamma0_over_mu_xi".into(), json!(r.get::<f64, _>(11))));
            if let Some(Value::Object(m)) = result {
                for (k, v) in m {
                    row.push((k, v));
                }
            }
            out.push(row);
        }
        Ok(out)
    }

    /// The keys of the jobs (of any campaign) whose key starts with `prefix`, sorted.
    pub async fn job_keys_starting(&self, prefix: &str) -> Result<Vec<String>, StoreError> {
        let rows = sqlx::query(
            "SELECT DISTINCT key FROM jobs WHERE substr(key, 1, length(?1)) = ?1 ORDER BY key",
        )
        .bind(prefix)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("jobs"))?;
        Ok(rows.iter().map(|r| r.get(0)).collect())
    }

    /// The tip log (tip.csv text) of a finished job.
    pub async fn tip_csv(&self, job_key: &str) -> Result<Option<String>, StoreError> {
        let r = sqlx::query(
            "SELECT t.csv FROM tip_series t JOIN jobs j ON j.id = t.job_id WHERE j.key = ? LIMIT 1",
        )
        .bind(job_key)
        .fetch_optional(&self.pool)
        .await
        .map_err(self.db("tips"))?;
        Ok(r.map(|r| r.get(0)))
    }
}

/// Nested objects become dotted keys: {"observe": {"tip_every": 10}} → observe.tip_every.
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

impl FromStr for JobStatus {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        JobStatus::parse(s).ok_or_else(|| {
            format!(
                "unknown job status `{s}` (one of {})",
                JobStatus::ALL.map(|j| j.as_str()).join(", ")
            )
        })
    }
}

/// A job's axis values as a label, `e_c=0.1 material=nh`, or "(the base scene)" for none.
pub(crate) fn label_of(params: &Value) -> String {
    match params {
        Value::Object(m) if !m.is_empty() => m
            .iter()
            .map(|(k, v)| match v {
                Value::String(s) => format!("{k}={s}"),
                other => format!("{k}={other}"),
            })
            .collect::<Vec<_>>()
            .join(" "),
        _ => "(the base scene)".into(),
    }
}
