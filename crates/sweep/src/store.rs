//! The store: one SQLite file (WAL, busy timeout) holding campaigns, jobs, results and tip series,
//! shared safely by any number of `pfrac sweep` processes. The schema is `migrations/` at the top
//! of the repository, applied on open. A file that is not a pfrac store is refused before anything
//! is written to it. Scenes stored by an earlier pfrac are brought to the current canonical form
//! on open ([`Store::upgrade_scenes`]).
//!
//! Invariants: a job is claimed by one atomic `UPDATE … RETURNING`; its result and its final status
//! are written in one transaction (so a SIGKILL leaves either both or neither); `results.job_id` is
//! the primary key, so a job can never hold two results.

use crate::campaign::Campaign;
use crate::job::{toml_to_json, Job, JobKey};
use pfrac_solver::model::upgrade::CHANGED_DEFAULTS;
use pfrac_solver::{RunResult, Scene, SOLVER_VERSION};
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

static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations");

/// The migrations whose text changed after stores applied them (their comments only; the SQL is
/// the same), by version, with the SHA-384 checksum of the text those stores applied
/// ([`Store::reword_migrations`]).
pub(crate) const REWORDED_MIGRATIONS: &[(i64, &str)] = &[
    (4, "9f48d1288eaf10cb1577c76a388dae20d672c128b7ef68e107126d1595733f5820c28f26ac1285dee7d74518f2fa1b6b"),
    (5, "59f47999b52f8d6abb0872979c8caee5a41bb8dedf35757d00c26f1d23e6426a95bc4dfc8248d9bc8fc3f2c813c18f7e"),
    (6, "c55bfa02d87b7fa80b3490ab66b8fd2e52b0f218139a0d353872323375ac4a7729ceb1e03f47a8ab4533d36d5e039881"),
    (7, "0e6f8039917d6807eeaa2bf30e93fd9181a59aefa93cfc9b93b5c537bdf906ab1b31f90e2bb507abf30d81fef3548ca6"),
];

/// Bytes from hex digits (the checksums above).
fn hex_bytes(hex: &str) -> Vec<u8> {
    (0..hex.len() / 2)
        .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).expect("hex digits"))
        .collect()
}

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
         (or another --db).",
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
    pub outcome: Option<String>,
    pub split_kind: Option<String>,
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

/// Counts of one campaign, by job status and by outcome.
#[derive(Clone, Debug, Default)]
pub struct Counts {
    pub by_status: BTreeMap<JobStatus, i64>,
    /// Outcome of finished jobs; `None` is "unclassified" (the classifier gave null).
    pub by_outcome: BTreeMap<Option<String>, i64>,
    /// Running jobs with their owner process and heartbeat age in seconds.
    pub running: Vec<(String, String, f64)>,
}

impl Counts {
    pub fn get(&self, s: JobStatus) -> i64 {
        self.by_status.get(&s).copied().unwrap_or(0)
    }
    pub fn total(&self) -> i64 {
        self.by_status.values().sum()
    }
}

/// One job with its parameters and, where finished, its observables (see [`Store::rows`]).
pub type QueryRow = Vec<(String, Value)>;

/// The store, a handle to a pool of connections to one file. Cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    pub(crate) pool: SqlitePool,
    path: PathBuf,
}

impl Store {
    /// Opens a store, creating it if the file does not exist. An existing file must be a pfrac
    /// store (application_id and meta table) and pass SQLite's quick check, or it is refused and
    /// left untouched.
    pub async fn open(path: &Path) -> Result<Store, StoreError> {
        Store::open_with(path, true).await
    }

    /// Opens an existing store; a missing file is an error (for read-only commands).
    pub async fn open_existing(path: &Path) -> Result<Store, StoreError> {
        Store::open_with(path, false).await
    }

    async fn open_with(path: &Path, create: bool) -> Result<Store, StoreError> {
        let exists = match std::fs::metadata(path) {
            Ok(m) if m.is_dir() => {
                return Err(StoreError::Io {
                    path: path.into(),
                    why: "is a directory".into(),
                })
            }
            Ok(m) => m.len() > 0,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
            Err(e) => {
                return Err(StoreError::Io {
                    path: path.into(),
                    why: e.to_string(),
                })
            }
        };
        if exists {
            check_existing(path).await?;
        } else if create {
            create_new(path).await?;
        } else {
            return Err(StoreError::Io {
                path: path.into(),
                why: "no such store (run `pfrac sweep run` first, or give --db)".into(),
            });
        }
        // No journal_mode here: a store is made in WAL mode before it is linked into place
        // (`create_new`), and switching a file into WAL needs an exclusive lock that SQLite's busy
        // timeout cannot wait for, so a pool that asked for it failed with "database is locked"
        // whenever another process held the new store open (two runners starting on one store).
        let opts = base_options(path).create_if_missing(false);
        let pool = SqlitePoolOptions::new()
            .max_connections(4)
            .acquire_timeout(BUSY_TIMEOUT)
            .connect_with(opts)
            .await
            .map_err(|source| StoreError::Db {
                path: path.into(),
                context: "open",
                source,
            })?;
        let store = Store {
            pool,
            path: path.into(),
        };
        store.ensure_wal().await?;
        store.reword_migrations().await?;
        // Processes opening a store that lacks a migration at the same moment race to apply it
        // (SQLite's migrator takes no lock): the loser's transaction fails on the version row the
        // winner committed and is rolled back whole, and a second pass finds it applied (a test
        // opens one old store from four processes at once).
        let mut attempt = 0;
        loop {
            match MIGRATOR.run(&store.pool).await {
                Ok(()) => break,
                Err(sqlx::migrate::MigrateError::VersionMissing(v)) => {
                    return Err(StoreError::TooNew {
                        path: path.into(),
                        why: format!("it has migration {v}, which this build does not know"),
                    })
                }
                Err(
                    sqlx::migrate::MigrateError::Execute(_)
                    | sqlx::migrate::MigrateError::ExecuteMigration(..),
                ) if attempt < 5 => {
                    attempt += 1;
                    tokio::time::sleep(std::time::Duration::from_millis(20 << attempt)).await;
                }
                Err(other) => {
                    return Err(StoreError::Io {
                        path: path.into(),
                        why: format!("applying the schema: {other}"),
                    })
                }
            }
        }
        store.upgrade_scenes().await?;
        Ok(store)
    }

    /// Brings the checksums of migrations whose comments were reworded to their current text's,
    /// before the migrator compares them: sqlx checksums each migration's SQL text and refuses a
    /// store that applied a text with another checksum, so without this every store that
    /// applied the old text would be refused. Only a checksum of a known old text
    /// ([`REWORDED_MIGRATIONS`]) is replaced: a migration applied from any other text is still
    /// refused by the migrator.
    async fn reword_migrations(&self) -> Result<(), StoreError> {
        let applied: Option<i64> = sqlx::query(
            "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = '_sqlx_migrations'",
        )
        .fetch_optional(&self.pool)
        .await
        .map_err(self.db("open"))?
        .map(|r| r.get(0));
        if applied.is_none() {
            return Ok(());
        }
        // A store of a newer pfrac is the migrator's to refuse, untouched.
        let newest: i64 = sqlx::query("SELECT COALESCE(MAX(version), 0) FROM _sqlx_migrations")
            .fetch_one(&self.pool)
            .await
            .map_err(self.db("open"))?
            .get(0);
        if MIGRATOR.iter().all(|m| m.version < newest) {
            return Ok(());
        }
        for &(version, old) in REWORDED_MIGRATIONS {
            let Some(now) = MIGRATOR.iter().find(|m| m.version == version) else {
                continue;
            };
            let old = hex_bytes(old);
            if *now.checksum == old[..] {
                continue;
            }
            sqlx::query(
                "UPDATE _sqlx_migrations SET checksum = ? WHERE version = ? AND checksum = ?",
            )
            .bind(&*now.checksum)
            .bind(version)
            .bind(&old)
            .execute(&self.pool)
            .await
            .map_err(self.db("open"))?;
        }
        Ok(())
    }

    /// Puts a store found in another journal mode (a rollback-journal copy, say: every store a
    /// pfrac made is in WAL) into WAL mode, retrying while another process holds it open: the
    /// switch takes an exclusive lock that the busy timeout does not wait for. A store already in
    /// WAL costs one pragma.
    async fn ensure_wal(&self) -> Result<(), StoreError> {
        let mode = |r: sqlx::sqlite::SqliteRow| r.get::<String, _>(0).to_ascii_lowercase();
        let deadline = std::time::Instant::now() + BUSY_TIMEOUT;
        loop {
            let now = sqlx::query("PRAGMA journal_mode")
                .fetch_one(&self.pool)
                .await
                .map(mode)
                .map_err(self.db("open"))?;
            if now == "wal" {
                return Ok(());
            }
            match sqlx::query("PRAGMA journal_mode = WAL")
                .fetch_one(&self.pool)
                .await
                .map(mode)
            {
                Ok(m) if m == "wal" => return Ok(()),
                // Another connection held a lock (SQLite answers the old mode, or busy).
                Ok(_) | Err(_) if std::time::Instant::now() < deadline => {
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                }
                Ok(m) => {
                    return Err(StoreError::Io {
                        path: self.path.clone(),
                        why: format!("could not put the store into WAL mode (it stayed {m})"),
                    })
                }
                Err(e) => return Err(self.db("open")(e)),
            }
        }
    }

    /// Brings every stored scene to this build's canonical form ([`Scene::upgrade_canonical`]) and
    /// re-keys its job: a key that stored forms of before left out takes the value it meant
    /// there (the table [`CHANGED_DEFAULTS`]: sliding grips, no stop after a split or at a grip,
    /// SVK's bare law, neo-Hookean's Gauss points). Their keys become blake3 of the job's own
    /// `solver_version` and the upgraded form, the key a campaign file that gives the old value
    /// (`grips = "sliding"`, ...) expands to, so such a campaign resumes; the same file without
    /// the key now means the new default and is refused as changed
    /// ([`StoreError::CampaignChanged`] says why). It runs once per migration of the table's:
    /// each leaves `meta.upgrade_scenes`, deleted in the same transaction, so a store without
    /// that row is only read one row of. A re-keyed job's checkpoint in [`checkpoint_dir`] is
    /// renamed to its new key inside the transaction (no runner can claim the job meanwhile), so
    /// an interrupted job resumes where it was. Returns the jobs re-keyed.
    pub async fn upgrade_scenes(&self) -> Result<usize, StoreError> {
        const PENDING: &str = "SELECT 1 FROM meta WHERE key = 'upgrade_scenes'";
        let pending = sqlx::query(PENDING)
            .fetch_optional(&self.pool)
            .await
            .map_err(self.db("upgrade scenes"))?;
        if pending.is_none() {
            return Ok(0);
        }
        // The forms that lack one of the keys stored forms of before left out; which of them
        // hold it is the table's to say (upgrade_canonical leaves the others unchanged).
        let lacking: Vec<String> = CHANGED_DEFAULTS
            .iter()
            .filter(|c| c.migration.is_some())
            .map(|c| format!("scene_json NOT LIKE '%\"{}\":%'", c.leaf()))
            .collect();
        let old = format!(
            "SELECT id, scene_json, solver_version, key FROM jobs WHERE {}",
            lacking.join(" OR ")
        );
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("upgrade scenes"))?;
        let rows = sqlx::query(&old)
            .fetch_all(&mut *tx)
            .await
            .map_err(self.db("upgrade scenes"))?;
        let ck = checkpoint_dir(&self.path);
        let (mut upgraded, mut moved) = (0, 0);
        for r in &rows {
            let (id, old, version): (i64, String, String) = (r.get(0), r.get(1), r.get(2));
            let old_key: String = r.get(3);
            let new = Scene::upgrade_canonical(&old);
            if new == old {
                continue;
            }
            upgraded += 1;
            let key = JobKey::of_canonical(&new, &version);
            if key.0 != old_key
                && rekey_checkpoint(
                    &ck.join(format!("{old_key}.pfck")),
                    &ck.join(format!("{}.pfck", key.0)),
                )?
            {
                moved += 1;
            }
            sqlx::query("UPDATE jobs SET scene_json = ?, key = ? WHERE id = ?")
                .bind(&new)
                .bind(&key.0)
                .bind(id)
                .execute(&mut *tx)
                .await
                .map_err(self.db("upgrade scenes"))?;
        }
        sqlx::query("DELETE FROM meta WHERE key = 'upgrade_scenes'")
            .execute(&mut *tx)
            .await
            .map_err(self.db("upgrade scenes"))?;
        tx.commit().await.map_err(self.db("upgrade scenes"))?;
        if upgraded > 0 {
            let meant: Vec<String> = CHANGED_DEFAULTS
                .iter()
                .filter(|c| c.migration.is_some())
                .map(|c| format!("{} = {}", c.key, c.old))
                .collect();
            tracing::info!(
                "{}: {upgraded} stored scenes brought to this build's form (where a key was left \
                 out, what it meant: {}); {moved} checkpoints renamed to their jobs' new keys",
                self.path.display(),
                meant.join(", ")
            );
        }
        Ok(upgraded)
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

    /// Closes the pool (checkpoints the WAL when this was the last connection).
    pub async fn close(&self) {
        self.pool.close().await;
    }

    /// Registers a campaign and its jobs. A new name inserts everything. An existing name must
    /// describe a superset of the stored jobs (an extended axis): new points are added, nothing
    /// else changes; any other edit is refused with what changed. With `must_exist` a new name is
    /// refused (for `resume`).
    pub async fn register(
        &self,
        campaign: &Campaign,
        jobs: &[Job],
        must_exist: bool,
    ) -> Result<Registration, StoreError> {
        let spec = spec_json(campaign);
        let spec_text = spec.to_string();
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("register"))?;
        let existing =
            sqlx::query("SELECT id, spec_json, solver_version FROM campaigns WHERE name = ?")
                .bind(&campaign.name)
                .fetch_optional(&mut *tx)
                .await
                .map_err(self.db("register"))?;
        let (campaign_id, created, changes, new_jobs): (i64, bool, Vec<String>, Vec<&Job>) =
            match existing {
                None => {
                    if must_exist {
                        let names: Vec<String> =
                            sqlx::query("SELECT name FROM campaigns ORDER BY name")
                                .fetch_all(&mut *tx)
                                .await
                                .map_err(self.db("register"))?
                                .iter()
                                .map(|r| r.get::<String, _>(0))
                                .collect();
                        return Err(StoreError::NoCampaign {
                            path: self.path.clone(),
                            name: campaign.name.clone(),
                            hint: if names.is_empty() {
                                "; nothing to resume (use `pfrac sweep run`)".into()
                            } else {
                                format!(
                                    " (it has: {}); use `pfrac sweep run` to start it",
                                    names.join(", ")
                                )
                            },
                        });
                    }
                    let id: i64 = sqlx::query(&format!(
                        "INSERT INTO campaigns (name, source_path, source_text, spec_json, solver_version, created_at, updated_at) \
                         VALUES (?, ?, ?, ?, ?, {NOW}, {NOW}) RETURNING id"
                    ))
                    .bind(&campaign.name)
                    .bind(source_path(campaign))
                    .bind(&campaign.text)
                    .bind(&spec_text)
                    .bind(SOLVER_VERSION)
                    .fetch_one(&mut *tx)
                    .await
                    .map_err(self.db("register"))?
                    .get(0);
                    (id, true, Vec::new(), jobs.iter().collect())
                }
                Some(row) => {
                    let id: i64 = row.get(0);
                    let old_spec: Value =
                        serde_json::from_str(&row.get::<String, _>(1)).unwrap_or(Value::Null);
                    let old_solver: String = row.get(2);
                    let old_keys: HashSet<String> =
                        sqlx::query("SELECT key FROM jobs WHERE campaign_id = ?")
                            .bind(id)
                            .fetch_all(&mut *tx)
                            .await
                            .map_err(self.db("register"))?
                            .iter()
                            .map(|r| r.get::<String, _>(0))
                            .collect();
                    let new_keys: HashSet<&str> = jobs.iter().map(|j| j.key.0.as_str()).collect();
                    let lost = old_keys
                        .iter()
                        .filter(|k| !new_keys.contains(k.as_str()))
                        .count();
                    let mut changes = spec_changes(&old_spec, &spec);
                    if old_solver != SOLVER_VERSION {
                        changes
                            .insert(0, format!("solver version {old_solver} → {SOLVER_VERSION}"));
                    }
                    if lost > 0 {
                        changes.push(format!(
                            "{lost} of its {} stored jobs are not in the file any more",
                            old_keys.len()
                        ));
                        changes.extend(changed_defaults(&mut tx, id, jobs).await);
                        return Err(StoreError::CampaignChanged {
                            path: self.path.clone(),
                            name: campaign.name.clone(),
                            changes,
                        });
                    }
                    let new_jobs: Vec<&Job> = jobs
                        .iter()
                        .filter(|j| !old_keys.contains(&j.key.0))
                        .collect();
                    if !new_jobs.is_empty() || !changes.is_empty() {
                        sqlx::query(&format!(
                            "UPDATE campaigns SET source_path = ?, source_text = ?, spec_json = ?, solver_version = ?, updated_at = {NOW} WHERE id = ?"
                        ))
                        .bind(source_path(campaign))
                        .bind(&campaign.text)
                        .bind(&spec_text)
                        .bind(SOLVER_VERSION)
                        .bind(id)
                        .execute(&mut *tx)
                        .await
                        .map_err(self.db("register"))?;
                    }
                    (id, false, changes, new_jobs)
                }
            };
        let reused = insert_jobs(&mut tx, campaign_id, &new_jobs)
            .await
            .map_err(self.db("register"))?;
        tx.commit().await.map_err(self.db("register"))?;
        let total: i64 = sqlx::query("SELECT COUNT(*) FROM jobs WHERE campaign_id = ?")
            .bind(campaign_id)
            .fetch_one(&self.pool)
            .await
            .map_err(self.db("register"))?
            .get(0);
        Ok(Registration {
            campaign_id,
            created,
            added: new_jobs.len(),
            total: total as usize,
            changes,
            reused,
        })
    }

    /// Adds the points of refinement wave `wave` to a campaign, in one transaction, unless a job
    /// of that wave or a later one is there already (another process derived the same wave from
    /// the same results first, or the campaign moved on): then nothing is added. Returns the jobs
    /// added and, of those, the ones that took a stored result of another campaign.
    pub async fn add_wave(
        &self,
        campaign_id: i64,
        wave: u32,
        jobs: &[Job],
    ) -> Result<(usize, usize), StoreError> {
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("add wave"))?;
        let there: i64 =
            sqlx::query("SELECT COUNT(*) FROM jobs WHERE campaign_id = ? AND wave >= ?")
                .bind(campaign_id)
                .bind(wave as i64)
                .fetch_one(&mut *tx)
                .await
                .map_err(self.db("add wave"))?
                .get(0);
        if there > 0 {
            tx.rollback().await.map_err(self.db("add wave"))?;
            return Ok((0, 0));
        }
        let old: HashSet<String> = sqlx::query("SELECT key FROM jobs WHERE campaign_id = ?")
            .bind(campaign_id)
            .fetch_all(&mut *tx)
            .await
            .map_err(self.db("add wave"))?
            .iter()
            .map(|r| r.get::<String, _>(0))
            .collect();
        let new: Vec<&Job> = jobs.iter().filter(|j| !old.contains(&j.key.0)).collect();
        let reused = insert_jobs(&mut tx, campaign_id, &new)
            .await
            .map_err(self.db("add wave"))?;
        sqlx::query(&format!(
            "UPDATE campaigns SET updated_at = {NOW} WHERE id = ?"
        ))
        .bind(campaign_id)
        .execute(&mut *tx)
        .await
        .map_err(self.db("add wave"))?;
        tx.commit().await.map_err(self.db("add wave"))?;
        Ok((new.len(), reused))
    }

    /// Every job of a campaign with what refinement needs of it, in run order.
    pub async fn refine_state(&self, campaign_id: i64) -> Result<Vec<RefineRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT j.key, j.params_json, j.status, j.failures, r.outcome, r.split_kind, j.wave, \
             j.result_of IS NOT NULL, j.material, j.gamma0_over_mu_xi, j.w_over_gamma0 \
             FROM jobs j LEFT JOIN results r ON r.job_id = j.id \
             WHERE j.campaign_id = ? ORDER BY j.ordinal",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("refine"))?;
        Ok(rows
            .iter()
            .map(|r| RefineRow {
                key: r.get(0),
                params: serde_json::from_str(&r.get::<String, _>(1)).unwrap_or(Value::Null),
                status: JobStatus::parse(&r.get::<String, _>(2)).unwrap_or(JobStatus::Pending),
                failures: r.get(3),
                outcome: r.get(4),
                split_kind: r.get(5),
                wave: r.get::<i64, _>(6) as u32,
                reused: r.get(7),
                material: r.get(8),
                gamma0_over_mu_xi: r.get(9),
                w_over_gamma0: r.get(10),
            })
            .collect())
    }

    /// The axis values and wave of the jobs that refinement added to the campaign called `name`
    /// (wave ≥ 1); none for a campaign the store does not hold.
    pub async fn refined_points(&self, name: &str) -> Result<Vec<(Value, u32)>, StoreError> {
        let rows = sqlx::query(
            "SELECT j.params_json, j.wave FROM jobs j JOIN campaigns c ON c.id = j.campaign_id \
             WHERE c.name = ? AND j.wave > 0 ORDER BY j.ordinal",
        )
        .bind(name)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("refine"))?;
        Ok(rows
            .iter()
            .map(|r| {
                (
                    serde_json::from_str(&r.get::<String, _>(0)).unwrap_or(Value::Null),
                    r.get::<i64, _>(1) as u32,
                )
            })
            .collect())
    }

    /// The stored spec of a campaign (`{"base", "axes", "refine"}`), as its last registration wrote it.
    pub async fn spec(&self, campaign_id: i64) -> Result<Value, StoreError> {
        let r = sqlx::query("SELECT spec_json FROM campaigns WHERE id = ?")
            .bind(campaign_id)
            .fetch_one(&self.pool)
            .await
            .map_err(self.db("campaign"))?;
        Ok(serde_json::from_str(&r.get::<String, _>(0)).unwrap_or(Value::Null))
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

    /// Counts by status and outcome.
    pub async fn counts(&self, campaign_id: i64) -> Result<Counts, StoreError> {
        let mut c = Counts::default();
        for r in
            sqlx::query("SELECT status, COUNT(*) FROM jobs WHERE campaign_id = ? GROUP BY status")
                .bind(campaign_id)
                .fetch_all(&self.pool)
                .await
                .map_err(self.db("status"))?
        {
            if let Some(s) = JobStatus::parse(&r.get::<String, _>(0)) {
                c.by_status.insert(s, r.get(1));
            }
        }
        for r in sqlx::query(
            "SELECT r.outcome, COUNT(*) FROM results r JOIN jobs j ON j.id = r.job_id \
             WHERE j.campaign_id = ? AND r.status = 'completed' GROUP BY r.outcome",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("status"))?
        {
            c.by_outcome.insert(r.get(0), r.get(1));
        }
        let now = unix_now();
        for r in sqlx::query(
            "SELECT params_json, owner, heartbeat FROM jobs WHERE campaign_id = ? AND status = 'running' ORDER BY ordinal",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("status"))?
        {
            let hb: Option<f64> = r.get(2);
            c.running.push((
                r.get(0),
                r.get::<Option<String>, _>(1).unwrap_or_default(),
                hb.map(|h| now - h).unwrap_or(f64::NAN),
            ));
        }
        Ok(c)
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

pub(crate) enum Col {
    Text,
    Real,
    Int,
}

/// The result.json fields that `results` keeps as columns (besides `status` and `result_json`).
pub(crate) const RESULT_COLUMNS: [(&str, Col); 22] = [
    ("outcome", Col::Text),
    ("split_kind", Col::Text),
    ("outcome_reason", Col::Text),
    ("reason", Col::Text),
    ("v_steady", Col::Real),
    ("v_onset", Col::Real),
    ("onset_distance", Col::Real),
    ("wavelength", Col::Real),
    ("amplitude", Col::Real),
    ("periods", Col::Real),
    ("ell_05", Col::Real),
    ("ell_03", Col::Real),
    ("gamma_measured", Col::Real),
    ("distance", Col::Real),
    ("steps", Col::Int),
    ("cells", Col::Int),
    ("wall_seconds", Col::Real),
    ("eps0", Col::Real),
    ("x_tip", Col::Real),
    ("y_tip", Col::Real),
    ("t_final", Col::Real),
    ("min_j", Col::Real),
];

/// Binds the [`RESULT_COLUMNS`] of `v` (a serialised result.json) in order, null where absent.
pub(crate) fn bind_result_columns<'q>(
    mut q: sqlx::query::Query<'q, sqlx::Sqlite, sqlx::sqlite::SqliteArguments<'q>>,
    v: &Value,
) -> sqlx::query::Query<'q, sqlx::Sqlite, sqlx::sqlite::SqliteArguments<'q>> {
    for (c, kind) in RESULT_COLUMNS {
        let x = v.get(c);
        q = match kind {
            Col::Text => q.bind(x.and_then(Value::as_str).map(str::to_string)),
            Col::Real => q.bind(x.and_then(Value::as_f64)),
            Col::Int => q.bind(x.and_then(Value::as_i64)),
        };
    }
    q
}

/// Inserts `jobs` into a campaign after its last ordinal (inside the caller's transaction). A job
/// whose key has a result in another campaign of the store takes a copy of that result (row and
/// tip series) and its final status instead of being run: the key is the scene and the solver, so
/// the run would give the same result. `result_of` names the job it came from. Returns how many
/// took one.
async fn insert_jobs(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    campaign_id: i64,
    jobs: &[&Job],
) -> Result<usize, sqlx::Error> {
    let base_ordinal: i64 =
        sqlx::query("SELECT COALESCE(MAX(ordinal) + 1, 0) FROM jobs WHERE campaign_id = ?")
            .bind(campaign_id)
            .fetch_one(&mut **tx)
            .await?
            .get(0);
    let insert = format!(
        "INSERT INTO jobs (campaign_id, key, ordinal, params_json, scene_json, material, e_c, \
         gamma0_over_mu_xi, w_over_gamma0, beta, seed, t_end, h, dt_factor, lx, ly, \
         solver_version, wave, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, {NOW}) \
         RETURNING id"
    );
    let columns = ["status", "host", "threads", "result_json", "finished_at"]
        .into_iter()
        .chain(RESULT_COLUMNS.iter().map(|(c, _)| *c))
        .collect::<Vec<_>>()
        .join(", ");
    let copy_result = format!(
        "INSERT INTO results (job_id, {columns}) SELECT ?, {columns} FROM results WHERE job_id = ?"
    );
    let mut reused = 0;
    for (i, j) in jobs.iter().enumerate() {
        let s = &j.scene;
        let id: i64 = sqlx::query(&insert)
            .bind(campaign_id)
            .bind(&j.key.0)
            .bind(base_ordinal + i as i64)
            .bind(j.point_json().to_string())
            .bind(s.canonical_json())
            .bind(s.material.name())
            .bind(s.e_c)
            .bind(s.gamma0())
            .bind(s.w_over_gamma0)
            .bind(s.beta)
            .bind(s.seed as i64)
            .bind(s.t_end)
            .bind(s.h)
            .bind(s.dt_factor)
            .bind(s.lx)
            .bind(s.ly)
            .bind(pfrac_solver::RESULTS_VERSION)
            .bind(j.wave as i64)
            .fetch_one(&mut **tx)
            .await?
            .get(0);
        let twin = sqlx::query(
            "SELECT j.id, j.status, j.host, j.finished_at, COALESCE(j.result_of, j.id) FROM jobs j \
             JOIN results r ON r.job_id = j.id WHERE j.key = ? AND j.campaign_id != ? \
             AND j.status IN ('completed', 'diverged') ORDER BY j.id LIMIT 1",
        )
        .bind(&j.key.0)
        .bind(campaign_id)
        .fetch_optional(&mut **tx)
        .await?;
        let Some(twin) = twin else { continue };
        let from: i64 = twin.get(0);
        sqlx::query(&copy_result)
            .bind(id)
            .bind(from)
            .execute(&mut **tx)
            .await?;
        sqlx::query(
            "INSERT INTO tip_series (job_id, csv) SELECT ?, csv FROM tip_series WHERE job_id = ?",
        )
        .bind(id)
        .bind(from)
        .execute(&mut **tx)
        .await?;
        sqlx::query(
            "UPDATE jobs SET status = ?, host = ?, finished_at = ?, result_of = ? WHERE id = ?",
        )
        .bind(twin.get::<String, _>(1))
        .bind(twin.get::<Option<String>, _>(2))
        .bind(twin.get::<Option<String>, _>(3))
        .bind(twin.get::<i64, _>(4))
        .bind(id)
        .execute(&mut **tx)
        .await?;
        reused += 1;
    }
    Ok(reused)
}

/// The result row and the tip series of a finished job (inside the caller's transaction). Used by
/// the local runner ([`Store::finish`]) and by `collect` for Slurm tasks, so both store the same.
pub(crate) async fn insert_result(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    job_id: i64,
    result: &RunResult,
    tips_csv: &str,
    host: &str,
    threads: usize,
) -> Result<(), sqlx::Error> {
    // Columns are read from result.json as serialised, not from the struct, so fields the solver
    // adds or retypes later cannot break the store: they are in result_json.
    let v = serde_json::to_value(result).expect("a result serialises");
    let sql = format!(
        "INSERT INTO results (job_id, status, host, threads, result_json, {}, finished_at) \
         VALUES (?, ?, ?, ?, ?, {}, {NOW})",
        RESULT_COLUMNS.map(|(c, _)| c).join(", "),
        RESULT_COLUMNS.map(|_| "?").join(", "),
    );
    let q = sqlx::query(&sql)
        .bind(job_id)
        .bind(result.status.as_str())
        .bind(host)
        .bind(threads as i64)
        .bind(v.to_string());
    bind_result_columns(q, &v).execute(&mut **tx).await?;
    sqlx::query("INSERT INTO tip_series (job_id, csv) VALUES (?, ?)")
        .bind(job_id)
        .bind(tips_csv)
        .execute(&mut **tx)
        .await?;
    Ok(())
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

/// What the store keeps of a campaign file to say later what was edited.
fn spec_json(c: &Campaign) -> Value {
    let axes: serde_json::Map<String, Value> = c
        .axes
        .iter()
        .map(|a| {
            (
                a.key.clone(),
                Value::Array(a.values.iter().map(toml_to_json).collect()),
            )
        })
        .collect();
    let mut spec = json!({
        "base": toml_to_json(&toml::Value::Table(c.base.clone())),
        "axes": axes,
    });
    if let Some(r) = &c.refine {
        spec["refine"] = json!({
            "axis": r.axis, "from": r.from, "to": r.to, "start": r.start, "tol": r.tol,
        });
    }
    spec
}

/// Human-readable differences between two stored specs.
fn spec_changes(old: &Value, new: &Value) -> Vec<String> {
    let mut out = Vec::new();
    let mut ob = Vec::new();
    let mut nb = Vec::new();
    flatten("", &old["base"], &mut ob);
    flatten("", &new["base"], &mut nb);
    let ob: BTreeMap<String, Value> = ob.into_iter().filter(|(k, _)| !k.is_empty()).collect();
    let nb: BTreeMap<String, Value> = nb.into_iter().filter(|(k, _)| !k.is_empty()).collect();
    let same = |a: &Value, b: &Value| match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    };
    for (k, v) in &ob {
        match nb.get(k) {
            None => out.push(format!("scene: {k} = {v} removed")),
            Some(w) if !same(v, w) => out.push(format!("scene: {k} = {v} → {w}")),
            Some(_) => {}
        }
    }
    for (k, w) in &nb {
        if !ob.contains_key(k) {
            out.push(format!("scene: {k} = {w} added"));
        }
    }
    let empty = serde_json::Map::new();
    let oa = old["axes"].as_object().unwrap_or(&empty);
    let na = new["axes"].as_object().unwrap_or(&empty);
    let list = |v: &[&Value]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (k, v) in oa {
        let ov: Vec<&Value> = v.as_array().map(|a| a.iter().collect()).unwrap_or_default();
        match na.get(k) {
            None => out.push(format!("axis {k} removed (was [{}])", list(&ov))),
            Some(w) => {
                let nv: Vec<&Value> = w.as_array().map(|a| a.iter().collect()).unwrap_or_default();
                let added: Vec<&Value> = nv
                    .iter()
                    .copied()
                    .filter(|x| !ov.iter().any(|y| same(x, y)))
                    .collect();
                let removed: Vec<&Value> = ov
                    .iter()
                    .copied()
                    .filter(|x| !nv.iter().any(|y| same(x, y)))
                    .collect();
                if !added.is_empty() {
                    out.push(format!("axis {k}: added [{}]", list(&added)));
                }
                if !removed.is_empty() {
                    out.push(format!("axis {k}: removed [{}]", list(&removed)));
                }
            }
        }
    }
    for (k, w) in na {
        if !oa.contains_key(k) {
            let nv: Vec<&Value> = w.as_array().map(|a| a.iter().collect()).unwrap_or_default();
            out.push(format!("axis {k} added ([{}])", list(&nv)));
        }
    }
    let (or, nr) = (&old["refine"], &new["refine"]);
    match (or.is_null(), nr.is_null()) {
        (true, true) => {}
        (true, false) => out.push(format!("[refine] added ({nr})")),
        (false, true) => out.push(format!("[refine] removed (was {or})")),
        (false, false) => {
            for k in ["axis", "from", "to", "start", "tol"] {
                if !same(&or[k], &nr[k]) {
                    out.push(format!("refine {k} = {} → {}", or[k], nr[k]));
                }
            }
        }
    }
    out
}

/// The campaign file's absolute path, as the store records it.
fn source_path(c: &Campaign) -> String {
    std::fs::canonicalize(&c.path)
        .unwrap_or_else(|_| c.path.clone())
        .display()
        .to_string()
}

fn base_options(path: &Path) -> SqliteConnectOptions {
    SqliteConnectOptions::new()
        .filename(path)
        .busy_timeout(BUSY_TIMEOUT)
        .synchronous(SqliteSynchronous::Normal)
        .foreign_keys(true)
}

/// Refuses a file that is not a healthy pfrac store, without writing to it.
async fn check_existing(path: &Path) -> Result<(), StoreError> {
    let foreign = |why: String| StoreError::Foreign {
        path: path.into(),
        why,
    };
    let mut head = [0u8; 100];
    {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| StoreError::Io {
            path: path.into(),
            why: e.to_string(),
        })?;
        let mut got = 0;
        while got < head.len() {
            match f.read(&mut head[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) => {
                    return Err(StoreError::Io {
                        path: path.into(),
                        why: e.to_string(),
                    })
                }
            }
        }
        if got < 100 || &head[..16] != b"SQLite format 3\0" {
            return Err(foreign("not an SQLite database".into()));
        }
    }
    let app_id = i32::from_be_bytes([head[68], head[69], head[70], head[71]]);
    if app_id != APPLICATION_ID {
        return Err(foreign(if app_id == 0 {
            "an SQLite database without pfrac's application_id; another program's".into()
        } else {
            format!("an SQLite database of another program (application_id {app_id:#x})")
        }));
    }
    let opts = base_options(path).read_only(true).create_if_missing(false);
    let mut conn = sqlx::SqliteConnection::connect_with(&opts)
        .await
        .map_err(|e| StoreError::Corrupt {
            path: path.into(),
            why: e.to_string(),
        })?;
    let check: Result<String, sqlx::Error> = sqlx::query("PRAGMA quick_check(1)")
        .fetch_one(&mut conn)
        .await
        .map(|r| r.get(0));
    match check {
        Ok(s) if s == "ok" => {}
        Ok(s) => {
            return Err(StoreError::Corrupt {
                path: path.into(),
                why: s,
            })
        }
        Err(e) => {
            return Err(StoreError::Corrupt {
                path: path.into(),
                why: e.to_string(),
            })
        }
    }
    let meta: Result<Option<String>, sqlx::Error> =
        sqlx::query("SELECT value FROM meta WHERE key = 'format_version'")
            .fetch_optional(&mut conn)
            .await
            .map(|r| r.map(|r| r.get(0)));
    let _ = conn.close().await;
    match meta {
        Ok(Some(v)) => match v.parse::<u32>() {
            Ok(n) if n <= FORMAT_VERSION => Ok(()),
            _ => Err(StoreError::TooNew {
                path: path.into(),
                why: format!("format_version {v}; this build reads up to {FORMAT_VERSION}"),
            }),
        },
        Ok(None) | Err(_) => Err(foreign("pfrac's application_id but no meta table".into())),
    }
}

/// Moves a re-keyed job's checkpoint `from` its old key's name `to` its new one, unless there is
/// none or the new name is taken; whether it moved.
pub(crate) fn rekey_checkpoint(from: &Path, to: &Path) -> Result<bool, StoreError> {
    if !from.exists() || to.exists() {
        return Ok(false);
    }
    std::fs::rename(from, to).map_err(|e| StoreError::Io {
        path: from.to_path_buf(),
        why: format!("renaming the checkpoint to its job's new key: {e}"),
    })?;
    Ok(true)
}

/// What a campaign file written before a default changed needs to resume its stored jobs: for
/// each changed default ([`CHANGED_DEFAULTS`]) whose old value a stored job holds and none of the
/// file's jobs does, the line that names the key to add.
async fn changed_defaults(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    campaign_id: i64,
    jobs: &[Job],
) -> Vec<String> {
    let forms: Vec<Value> = jobs
        .iter()
        .map(|j| serde_json::from_str(&j.scene.canonical_json()).unwrap_or(Value::Null))
        .collect();
    let mut hints = Vec::new();
    for c in CHANGED_DEFAULTS {
        let old = c.old_value();
        let file_has_old = forms
            .iter()
            .filter_map(Value::as_object)
            .any(|f| c.value_in(f) == Some(&old));
        if file_has_old {
            continue;
        }
        let [last, inner] = c.old_patterns();
        let stored_old: Option<i64> = sqlx::query(
            "SELECT 1 FROM jobs WHERE campaign_id = ? AND (scene_json LIKE ? OR scene_json LIKE ?) \
             LIMIT 1",
        )
        .bind(campaign_id)
        .bind(last)
        .bind(inner)
        .fetch_optional(&mut **tx)
        .await
        .ok()
        .flatten()
        .map(|r| r.get(0));
        if stored_old.is_some() {
            hints.push(c.hint());
        }
    }
    hints
}

/// Creates a store at a temporary name beside `path`, in WAL mode and checkpointed, then links it
/// into place only if nothing is there yet: two processes creating the same store at once end up
/// sharing one, and neither has to switch its journal mode under the other.
async fn create_new(path: &Path) -> Result<(), StoreError> {
    let io = |why: String| StoreError::Io {
        path: path.into(),
        why,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io(e.to_string()))?;
    }
    let tmp = path.with_file_name(format!(
        ".{}.new-{}",
        path.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        std::process::id()
    ));
    let _ = std::fs::remove_file(&tmp);
    {
        let opts = base_options(&tmp)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal);
        let mut conn = sqlx::SqliteConnection::connect_with(&opts)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        sqlx::query(&format!("PRAGMA application_id = {APPLICATION_ID}"))
            .execute(&mut conn)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        MIGRATOR
            .run(&mut conn)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        // Everything into the main file before it is linked: the link carries no -wal beside it.
        sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
            .execute(&mut conn)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        conn.close()
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
    }
    let linked = std::fs::hard_link(&tmp, path);
    for suffix in ["", "-wal", "-shm"] {
        let mut name = tmp.clone().into_os_string();
        name.push(suffix);
        let _ = std::fs::remove_file(name);
    }
    match linked {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => check_existing(path).await,
        Err(e) => Err(io(format!("creating: {e}"))),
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
