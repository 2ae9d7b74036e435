//! Campaigns on Slurm. `submit` writes a manifest (the array index → job key and canonical scene)
//! and a batch script into the campaign's results directory and submits one `sbatch` job array;
//! each task runs `pfrac worker`, which reads the manifest (never the SQLite store: WAL needs a
//! local filesystem), runs its job with a checkpoint beside its results, and writes
//! `<key>.tip.csv` then `<key>.result.json`, atomically. `collect` ingests complete result files
//! through the same store code as the local runner, and settles tasks that Slurm says ended
//! without one (from `squeue --json`, then `sacct` or the jobcomp/filetxt record), so that they
//! can be submitted again.

use crate::store::{insert_result, rekey_checkpoint, Store, StoreError};
use pfrac_solver::RunResult;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sqlx::Row;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `format` of a manifest file.
pub const MANIFEST_FORMAT: &str = "pfrac-slurm-manifest";
/// `format` of a worker's result file.
pub const RESULT_FORMAT: &str = "pfrac-worker-result";

const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

/// What the tasks of one array run: written by `submit`, read by `pfrac worker`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub campaign: String,
    /// Where results and checkpoints go (absolute).
    pub results_dir: PathBuf,
    /// Wall seconds between checkpoints of a running task.
    pub checkpoint_every_seconds: f64,
    pub tasks: Vec<ManifestTask>,
}

/// One array index.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestTask {
    pub index: u32,
    pub key: String,
    pub label: String,
    /// The canonical scene exactly as hashed into `key`.
    pub scene_json: String,
}

/// A worker's result file: the run's `result.json` and where it ran; `tips_blake3` ties it to
/// the tip.csv written before it, so a half-written pair is never taken for a result.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkerResult {
    pub format: String,
    pub version: u32,
    pub key: String,
    pub host: String,
    pub threads: usize,
    pub slurm_job: Option<String>,
    pub tips_blake3: String,
    pub result: RunResult,
}

pub fn result_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(format!("{key}.result.json"))
}
pub fn tips_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(format!("{key}.tip.csv"))
}
pub fn checkpoint_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(format!("{key}.pfck"))
}

/// Why a result file does not count.
#[derive(Debug, PartialEq)]
pub enum Incomplete {
    Missing,
    Unreadable(String),
    /// Another key, another format, a tip.csv that does not match, or an interrupted run.
    Invalid(String),
}

/// The result file of `key` and its tip.csv, if both are there and agree.
pub fn read_complete_result(dir: &Path, key: &str) -> Result<(WorkerResult, String), Incomplete> {
    let p = result_path(dir, key);
    let text = match std::fs::read_to_string(&p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(Incomplete::Missing),
        Err(e) => return Err(Incomplete::Unreadable(e.to_string())),
    };
    let r: WorkerResult = serde_json::from_str(&text)
        .map_err(|e| Incomplete::Invalid(format!("{}: {e}", p.display())))?;
    if r.format != RESULT_FORMAT || r.version != 1 || r.key != key {
        return Err(Incomplete::Invalid(format!(
            "{}: not this job's result",
            p.display()
        )));
    }
    match r.result.status {
        pfrac_solver::Status::Completed | pfrac_solver::Status::Diverged => {}
        pfrac_solver::Status::Interrupted => {
            return Err(Incomplete::Invalid("an interrupted run".into()))
        }
    }
    let tips = std::fs::read_to_string(tips_path(dir, key))
        .map_err(|e| Incomplete::Invalid(format!("tip.csv: {e}")))?;
    if tips_hash(&tips) != r.tips_blake3 {
        return Err(Incomplete::Invalid(
            "tip.csv does not match the result".into(),
        ));
    }
    Ok((r, tips))
}

/// What `tips_blake3` holds: blake3 of the tip.csv text, in hex.
pub fn tips_hash(tips_csv: &str) -> String {
    blake3::hash(tips_csv.as_bytes()).to_hex().to_string()
}

/// The `sbatch` options `submit` takes.
#[derive(Clone, Debug, Default)]
pub struct BatchOptions {
    pub job_name: String,
    pub partition: Option<String>,
    pub time: Option<String>,
    pub max_parallel: Option<usize>,
    pub cpus_per_task: usize,
    /// The `pfrac` binary the tasks run (on a filesystem the nodes see).
    pub exe: PathBuf,
}

/// The batch script of one array of `n` tasks reading `manifest`.
pub fn batch_script(manifest: &Path, results_dir: &Path, n: usize, o: &BatchOptions) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s += &format!("#SBATCH --job-name={}\n", o.job_name);
    let limit = o.max_parallel.map(|k| format!("%{k}")).unwrap_or_default();
    s += &format!("#SBATCH --array=0-{}{limit}\n", n.saturating_sub(1));
    s += &format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task.max(1));
    s += &format!(
        "#SBATCH --output={}\n",
        results_dir.join("slurm-%A_%a.log").display()
    );
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    // Slurm sends SIGTERM before SIGKILL at the time limit or on scancel: the worker checkpoints.
    s += "#SBATCH --signal=TERM@60\n";
    s += &format!(
        "exec {} worker {} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        shell_quote(&o.exe.display().to_string()),
        shell_quote(&manifest.display().to_string())
    );
    s
}

fn shell_quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Where a Slurm task stands, from Slurm's state string.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Queued, running, or on its way out: leave it alone.
    Live,
    /// Exit code 0 (it still needs a complete result file to count).
    Completed,
    /// Non-zero exit: an execution failure.
    Failed,
    /// Stopped from outside: cancelled, time limit, node failure, preemption, memory.
    Stopped,
}

pub fn phase(state: &str) -> Phase {
    match state.split_whitespace().next().unwrap_or("") {
        "COMPLETED" => Phase::Completed,
        "FAILED" => Phase::Failed,
        "CANCELLED" | "TIMEOUT" | "NODE_FAIL" | "PREEMPTED" | "OUT_OF_MEMORY" | "BOOT_FAIL"
        | "DEADLINE" | "REVOKED" | "GONE" => Phase::Stopped,
        // PENDING, RUNNING, CONFIGURING, COMPLETING, SUSPENDED, REQUEUED, RESIZING, SIGNALING,
        // STAGE_OUT, ... and anything newer: never settle a task Slurm may still run.
        _ => Phase::Live,
    }
}

/// (array job id, array index) → state.
pub type TaskStates = HashMap<(String, u32), String>;

/// `0-3%2`, `1,3,5-7%2` → the indices.
pub fn parse_array_indices(s: &str) -> Vec<u32> {
    let s = s.split('%').next().unwrap_or("");
    let mut out = Vec::new();
    for part in s.split(',').filter(|p| !p.is_empty()) {
        let part = part.split(':').next().unwrap_or(part); // a step (`0-9:2`) is not used here
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<u32>(), b.parse::<u32>()) {
                    out.extend(a..=b);
                }
            }
            None => out.extend(part.parse::<u32>().ok()),
        }
    }
    out
}

/// The array tasks in `squeue --json` output (a pending array is one record for all its
/// indices, in `array_task_string`).
pub fn parse_squeue_json(text: &str) -> Result<TaskStates, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("squeue --json: {e}"))?;
    let mut out = TaskStates::new();
    for j in v["jobs"].as_array().ok_or("squeue --json: no `jobs`")? {
        let Some(array) = j["array_job_id"].as_u64().filter(|&a| a != 0) else {
            continue;
        };
        let state = j["job_state"].as_str().unwrap_or("UNKNOWN").to_string();
        match j["array_task_id"].as_u64() {
            Some(i) => {
                out.insert((array.to_string(), i as u32), state);
            }
            None => {
                for i in parse_array_indices(j["array_task_string"].as_str().unwrap_or("")) {
                    out.insert((array.to_string(), i), state.clone());
                }
            }
        }
    }
    Ok(out)
}

/// Final states from a jobcomp/filetxt file: one `Key=Value ...` line per ended task; the last
/// line of a task wins.
pub fn parse_jobcomp(text: &str) -> HashMap<(String, u32), (String, String)> {
    let mut out = HashMap::new();
    for line in text.lines() {
        let mut f: HashMap<&str, &str> = HashMap::new();
        for w in line.split_whitespace() {
            if let Some((k, v)) = w.split_once('=') {
                f.insert(k, v);
            }
        }
        if let (Some(a), Some(i), Some(st)) = (
            f.get("ArrayJobId"),
            f.get("ArrayTaskId").and_then(|i| i.parse::<u32>().ok()),
            f.get("JobState"),
        ) {
            let exit = f.get("ExitCode").copied().unwrap_or("").to_string();
            out.insert((a.to_string(), i), (st.to_string(), exit));
        }
    }
    out
}

/// `sacct -n -P -X -o JobID,State,ExitCode` lines (`12_3|CANCELLED by 0|0:15`).
pub fn parse_sacct(text: &str) -> HashMap<(String, u32), (String, String)> {
    let mut out = HashMap::new();
    for line in text.lines() {
        let cols: Vec<&str> = line.split('|').collect();
        if cols.len() < 3 {
            continue;
        }
        if let Some((a, i)) = cols[0].split_once('_') {
            if let Ok(i) = i.parse::<u32>() {
                let st = cols[1].split_whitespace().next().unwrap_or("").to_string();
                out.insert((a.to_string(), i), (st, cols[2].to_string()));
            }
        }
    }
    out
}

/// Why talking to Slurm failed.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    #[error("{command}: {why}")]
    Command { command: String, why: String },
}

fn output(cmd: &str, args: &[&str]) -> Result<String, SlurmError> {
    let err = |why: String| SlurmError::Command {
        command: format!("{cmd} {}", args.join(" ")),
        why,
    };
    let out = Command::new(cmd)
        .args(args)
        .output()
        .map_err(|e| err(e.to_string()))?;
    if !out.status.success() {
        return Err(err(format!(
            "{}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Whether a Slurm controller answers (`sinfo`).
pub fn available() -> Result<(), SlurmError> {
    output("sinfo", &["-h", "-o", "%T"]).map(|_| ())
}

/// Submits a batch script; returns the array's job id.
pub fn sbatch(script: &Path) -> Result<String, SlurmError> {
    let s = script.display().to_string();
    let out = output("sbatch", &["--parsable", &s])?;
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(SlurmError::Command {
            command: format!("sbatch --parsable {s}"),
            why: format!("unexpected output {out:?}"),
        });
    }
    Ok(id)
}

/// Every array task `squeue` knows.
pub fn squeue() -> Result<TaskStates, SlurmError> {
    let text = output("squeue", &["--json"])?;
    parse_squeue_json(&text).map_err(|why| SlurmError::Command {
        command: "squeue --json".into(),
        why,
    })
}

/// Final states of tasks of `arrays`, from `sacct` where an accounting daemon answers, and from
/// the jobcomp/filetxt record (`scontrol show config` names it) otherwise.
pub fn final_states(arrays: &[String]) -> HashMap<(String, u32), (String, String)> {
    let mut out = HashMap::new();
    if let Ok(cfg) = output("scontrol", &["show", "config"]) {
        let get = |k: &str| {
            cfg.lines()
                .find(|l| l.split_whitespace().next() == Some(k))
                .and_then(|l| l.split_once('='))
                .map(|(_, v)| v.trim().to_string())
        };
        if get("JobCompType").as_deref() == Some("jobcomp/filetxt") {
            if let Some(loc) = get("JobCompLoc") {
                if let Ok(text) = std::fs::read_to_string(&loc) {
                    out.extend(parse_jobcomp(&text));
                }
            }
        }
    }
    if !arrays.is_empty() {
        let ids = arrays.join(",");
        if let Ok(text) = output(
            "sacct",
            &["-n", "-P", "-X", "-o", "JobID,State,ExitCode", "-j", &ids],
        ) {
            out.extend(parse_sacct(&text));
        }
    }
    out
}

/// A job ready to be submitted.
#[derive(Clone, Debug)]
pub struct Submittable {
    pub job_id: i64,
    pub key: String,
    pub label: String,
    pub scene_json: String,
}

/// The keys tasks were submitted under, read from their manifests once each.
#[derive(Default)]
struct SubmittedKeys(HashMap<PathBuf, HashMap<u32, String>>);

impl SubmittedKeys {
    /// The key task `t` was submitted under; `None` where its manifest cannot be read.
    fn key(&mut self, t: &ActiveTask) -> Option<String> {
        let tasks = self.0.entry(t.manifest.clone()).or_insert_with(|| {
            std::fs::read_to_string(&t.manifest)
                .ok()
                .and_then(|text| serde_json::from_str::<Manifest>(&text).ok())
                .map(|m| m.tasks.into_iter().map(|x| (x.index, x.key)).collect())
                .unwrap_or_default()
        });
        tasks.get(&t.array_index).cloned()
    }
}

/// A submission of a job not yet settled by `collect`.
#[derive(Clone, Debug)]
pub struct ActiveTask {
    pub task_id: i64,
    pub job_id: i64,
    pub key: String,
    pub label: String,
    pub slurm_job_id: String,
    pub array_index: u32,
    pub state: String,
    /// The manifest its worker reads.
    pub manifest: PathBuf,
}

impl ActiveTask {
    /// `123_4`, what scancel and squeue take.
    pub fn slurm_name(&self) -> String {
        format!("{}_{}", self.slurm_job_id, self.array_index)
    }
}

/// What one `collect` did.
#[derive(Clone, Debug, Default)]
pub struct Collected {
    pub ingested: usize,
    pub already: usize,
    pub live: usize,
    /// Tasks put back to run again: (task, state, why).
    pub requeued: Vec<(String, String, String)>,
    pub failed: Vec<(String, String, String)>,
}

fn label_of(params: &str) -> String {
    let v: Value = serde_json::from_str(params).unwrap_or(Value::Null);
    match v {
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

impl Store {
    /// Jobs to submit: pending, interrupted, or failed fewer than `max_failures` times, and not
    /// already on Slurm.
    pub async fn submittable(
        &self,
        campaign_id: i64,
        max_failures: u32,
    ) -> Result<Vec<Submittable>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, key, params_json, scene_json FROM jobs WHERE campaign_id = ? \
             AND (status IN ('pending', 'interrupted') OR (status = 'failed' AND failures < ?)) \
             AND id NOT IN (SELECT job_id FROM slurm_tasks WHERE active = 1) ORDER BY ordinal",
        )
        .bind(campaign_id)
        .bind(max_failures as i64)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("submit"))?;
        Ok(rows
            .iter()
            .map(|r| Submittable {
                job_id: r.get(0),
                key: r.get(1),
                label: label_of(&r.get::<String, _>(2)),
                scene_json: r.get(3),
            })
            .collect())
    }

    /// Records that `jobs` went to Slurm as array `slurm_job_id`, index i for `jobs[i]`.
    pub async fn record_submission(
        &self,
        slurm_job_id: &str,
        manifest: &Path,
        jobs: &[i64],
    ) -> Result<(), StoreError> {
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("submit"))?;
        for (i, job) in jobs.iter().enumerate() {
            sqlx::query(&format!(
                "INSERT INTO slurm_tasks (job_id, slurm_job_id, array_index, manifest, state, \
                 submitted_at, updated_at) VALUES (?, ?, ?, ?, 'PENDING', {NOW}, {NOW})"
            ))
            .bind(job)
            .bind(slurm_job_id)
            .bind(i as i64)
            .bind(manifest.display().to_string())
            .execute(&mut *tx)
            .await
            .map_err(self.db("submit"))?;
            sqlx::query("UPDATE jobs SET attempts = attempts + 1 WHERE id = ?")
                .bind(job)
                .execute(&mut *tx)
                .await
                .map_err(self.db("submit"))?;
        }
        tx.commit().await.map_err(self.db("submit"))?;
        Ok(())
    }

    /// The submissions `collect` has not settled yet.
    pub async fn active_tasks(&self, campaign_id: i64) -> Result<Vec<ActiveTask>, StoreError> {
        let rows = sqlx::query(
            "SELECT t.id, t.job_id, j.key, j.params_json, t.slurm_job_id, t.array_index, t.state, \
             t.manifest FROM slurm_tasks t JOIN jobs j ON j.id = t.job_id \
             WHERE j.campaign_id = ? AND t.active = 1 ORDER BY j.ordinal",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("slurm tasks"))?;
        Ok(rows
            .iter()
            .map(|r| ActiveTask {
                task_id: r.get(0),
                job_id: r.get(1),
                key: r.get(2),
                label: label_of(&r.get::<String, _>(3)),
                slurm_job_id: r.get(4),
                array_index: r.get::<i64, _>(5) as u32,
                state: r.get(6),
                manifest: PathBuf::from(r.get::<String, _>(7)),
            })
            .collect())
    }

    /// Unfinished jobs of a campaign: (id, key).
    async fn unfinished(&self, campaign_id: i64) -> Result<Vec<(i64, String)>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, key FROM jobs WHERE campaign_id = ? \
             AND status NOT IN ('completed', 'diverged') ORDER BY ordinal",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("collect"))?;
        Ok(rows.iter().map(|r| (r.get(0), r.get(1))).collect())
    }

    /// Stores a worker's result for a job, once: the result row, the tip series, the final
    /// status and the settling of its tasks in one transaction. False if it had one already.
    pub async fn ingest(
        &self,
        job_id: i64,
        w: &WorkerResult,
        tips_csv: &str,
    ) -> Result<bool, StoreError> {
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("collect"))?;
        let status = match w.result.status {
            pfrac_solver::Status::Completed => "completed",
            pfrac_solver::Status::Diverged => "diverged",
            pfrac_solver::Status::Interrupted => "interrupted",
        };
        let upd = sqlx::query(&format!(
            "UPDATE jobs SET status = ?, owner = NULL, heartbeat = NULL, last_error = NULL, \
             host = ?, finished_at = {NOW} WHERE id = ? AND status NOT IN ('completed', 'diverged', 'running')"
        ))
        .bind(status)
        .bind(&w.host)
        .bind(job_id)
        .execute(&mut *tx)
        .await
        .map_err(self.db("collect"))?;
        let fresh = upd.rows_affected() == 1;
        if fresh {
            insert_result(&mut tx, job_id, &w.result, tips_csv, &w.host, w.threads)
                .await
                .map_err(self.db("collect"))?;
        }
        sqlx::query(&format!(
            "UPDATE slurm_tasks SET active = 0, state = CASE WHEN state IN ('PENDING', 'RUNNING') \
             THEN 'COMPLETED' ELSE state END, note = 'result collected', updated_at = {NOW} \
             WHERE job_id = ? AND active = 1"
        ))
        .bind(job_id)
        .execute(&mut *tx)
        .await
        .map_err(self.db("collect"))?;
        tx.commit().await.map_err(self.db("collect"))?;
        Ok(fresh)
    }

    /// A task that ended without a complete result: the job goes back to `interrupted` (or
    /// `failed`, counted against --max-failures) so that `submit` sends it again.
    async fn settle_without_result(
        &self,
        t: &ActiveTask,
        state: &str,
        exit: Option<&str>,
        failed: bool,
        why: &str,
    ) -> Result<(), StoreError> {
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("collect"))?;
        sqlx::query(&format!(
            "UPDATE slurm_tasks SET active = 0, state = ?, exit_code = ?, note = ?, updated_at = {NOW} \
             WHERE id = ? AND active = 1"
        ))
        .bind(state)
        .bind(exit)
        .bind(why)
        .bind(t.task_id)
        .execute(&mut *tx)
        .await
        .map_err(self.db("collect"))?;
        sqlx::query(
            "UPDATE jobs SET status = ?, failures = failures + ?, last_error = ? \
             WHERE id = ? AND status NOT IN ('completed', 'diverged', 'running')",
        )
        .bind(if failed { "failed" } else { "interrupted" })
        .bind(failed as i64)
        .bind(format!("slurm task {}: {why}", t.slurm_name()))
        .bind(t.job_id)
        .execute(&mut *tx)
        .await
        .map_err(self.db("collect"))?;
        tx.commit().await.map_err(self.db("collect"))?;
        Ok(())
    }

    async fn set_task_state(&self, task_id: i64, state: &str) -> Result<(), StoreError> {
        sqlx::query(&format!(
            "UPDATE slurm_tasks SET state = ?, updated_at = {NOW} WHERE id = ? AND state != ?"
        ))
        .bind(state)
        .bind(task_id)
        .bind(state)
        .execute(&self.pool)
        .await
        .map_err(self.db("collect"))?;
        Ok(())
    }

    /// Ingests every complete result file of the campaign's unfinished jobs, then settles the
    /// tasks that Slurm no longer runs: `queued` is `squeue`'s view, `finals` the final states
    /// of ended tasks. Idempotent.
    pub async fn collect(
        &self,
        campaign_id: i64,
        results_dir: &Path,
        queued: &TaskStates,
        finals: &HashMap<(String, u32), (String, String)>,
    ) -> Result<Collected, StoreError> {
        let mut c = Collected::default();
        let mut manifests = SubmittedKeys::default();
        for (job_id, key) in self.unfinished(campaign_id).await? {
            if let Ok((w, tips)) = read_complete_result(results_dir, &key) {
                if self.ingest(job_id, &w, &tips).await? {
                    c.ingested += 1;
                } else {
                    c.already += 1;
                }
            }
        }
        for t in self.active_tasks(campaign_id).await? {
            let id = (t.slurm_job_id.clone(), t.array_index);
            let q = queued.get(&id);
            if let Some(st) = q.filter(|s| phase(s) == Phase::Live) {
                self.set_task_state(t.task_id, st).await?;
                c.live += 1;
                continue;
            }
            // It ended (or is gone). A result written since the first pass still counts, under
            // the store's key or under the one it was submitted with, if an upgrade re-keyed the
            // job since ([`crate::Store::upgrade_scenes`]; the worker writes what its manifest says).
            let submitted = manifests.key(&t).filter(|k| *k != t.key);
            let found = match (read_complete_result(results_dir, &t.key), &submitted) {
                (Err(Incomplete::Missing), Some(k)) => read_complete_result(results_dir, k),
                (r, _) => r,
            };
            if let (Some(k), Err(_)) = (&submitted, &found) {
                // A rerun goes out under the store's key: its checkpoint goes with it.
                rekey_checkpoint(
                    &checkpoint_path(results_dir, k),
                    &checkpoint_path(results_dir, &t.key),
                )?;
            }
            let why_file = match found {
                Ok((w, tips)) => {
                    if self.ingest(t.job_id, &w, &tips).await? {
                        c.ingested += 1;
                    }
                    continue;
                }
                Err(Incomplete::Missing) => "no result file".to_string(),
                Err(Incomplete::Unreadable(e) | Incomplete::Invalid(e)) => e,
            };
            let (state, exit) = match (finals.get(&id), q) {
                (Some((s, e)), _) => (s.clone(), Some(e.clone())),
                (None, Some(s)) => (s.clone(), None),
                (None, None) => ("GONE".to_string(), None),
            };
            let exit_txt = exit
                .as_deref()
                .map(|e| format!(", exit {e}"))
                .unwrap_or_default();
            let why = format!("{state}{exit_txt}, {why_file}");
            let failed = match phase(&state) {
                Phase::Failed => true,
                Phase::Completed | Phase::Stopped | Phase::Live => false,
            };
            self.settle_without_result(&t, &state, exit.as_deref(), failed, &why)
                .await?;
            let entry = (t.slurm_name(), t.label.clone(), why);
            if failed {
                c.failed.push(entry);
            } else {
                c.requeued.push(entry);
            }
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_strings_expand() {
        assert_eq!(parse_array_indices("0-3%2"), vec![0, 1, 2, 3]);
        assert_eq!(parse_array_indices("1,3,5-6"), vec![1, 3, 5, 6]);
        assert_eq!(parse_array_indices(""), Vec::<u32>::new());
    }

    #[test]
    fn squeue_json_pending_array_and_tasks() {
        let text = r#"{"jobs": [
          {"job_id": 7, "array_job_id": 7, "array_task_id": null, "array_task_string": "2-3%2", "job_state": "PENDING"},
          {"job_id": 8, "array_job_id": 7, "array_task_id": 0, "array_task_string": "", "job_state": "RUNNING"},
          {"job_id": 9, "array_job_id": 0, "array_task_id": null, "array_task_string": "", "job_state": "RUNNING"}
        ]}"#;
        let s = parse_squeue_json(text).unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s[&("7".into(), 0)], "RUNNING");
        assert_eq!(s[&("7".into(), 3)], "PENDING");
    }

    #[test]
    fn jobcomp_and_sacct_lines() {
        let j = parse_jobcomp(
            "JobId=4 UserId=root(0) Name=a.sh JobState=FAILED Partition=debug ArrayJobId=1 \
             ArrayTaskId=2 DerivedExitCode=0:0 ExitCode=3:0 \n",
        );
        assert_eq!(j[&("1".into(), 2)], ("FAILED".into(), "3:0".into()));
        let s = parse_sacct("12_3|CANCELLED by 0|0:15\n12|RUNNING|0:0\n");
        assert_eq!(s[&("12".into(), 3)].0, "CANCELLED");
        assert_eq!(s.len(), 1);
    }

    #[test]
    fn phases_are_conservative() {
        assert_eq!(phase("COMPLETED"), Phase::Completed);
        assert_eq!(phase("FAILED"), Phase::Failed);
        assert_eq!(phase("CANCELLED by 0"), Phase::Stopped);
        assert_eq!(phase("TIMEOUT"), Phase::Stopped);
        assert_eq!(phase("COMPLETING"), Phase::Live);
        assert_eq!(phase("SOMETHING_NEW"), Phase::Live);
    }

    #[test]
    fn script_has_the_array_limit_and_the_worker() {
        let o = BatchOptions {
            job_name: "pfrac-x".into(),
            max_parallel: Some(2),
            cpus_per_task: 1,
            exe: "/opt/pfrac".into(),
            time: Some("1:00:00".into()),
            ..Default::default()
        };
        let s = batch_script(Path::new("/r/array-1.json"), Path::new("/r"), 5, &o);
        assert!(s.contains("#SBATCH --array=0-4%2\n"), "{s}");
        assert!(s.contains("#SBATCH --time=1:00:00\n"));
        assert!(
            s.contains("exec /opt/pfrac worker /r/array-1.json --index \"$SLURM_ARRAY_TASK_ID\"")
        );
    }

    /// A store with one campaign of two jobs, both submitted as array 42.
    async fn submitted_store(dir: &Path) -> (Store, i64, Vec<Submittable>) {
        let c = crate::Campaign::from_toml(
            "name = \"s\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 2\n[axes]\nseed = [1, 2]\n",
            &dir.join("s.toml"),
        )
        .unwrap();
        let jobs = crate::expand(&c).unwrap().jobs;
        let store = Store::open(&dir.join("s.db")).await.unwrap();
        let id = store.register(&c, &jobs, false).await.unwrap().campaign_id;
        let sub = store.submittable(id, 3).await.unwrap();
        assert_eq!(sub.len(), 2);
        let ids: Vec<i64> = sub.iter().map(|s| s.job_id).collect();
        store
            .record_submission("42", &dir.join("m.json"), &ids)
            .await
            .unwrap();
        (store, id, sub)
    }

    #[tokio::test]
    async fn exit_0_without_a_result_file_is_not_done_and_live_tasks_are_not_resubmitted() {
        let dir = tempfile::tempdir().unwrap();
        let (store, id, _) = submitted_store(dir.path()).await;
        // Both queued: nothing to submit, collect leaves them alone.
        assert!(store.submittable(id, 3).await.unwrap().is_empty());
        let mut queued = TaskStates::new();
        queued.insert(("42".into(), 0), "RUNNING".into());
        queued.insert(("42".into(), 1), "PENDING".into());
        let c = store
            .collect(id, dir.path(), &queued, &HashMap::new())
            .await
            .unwrap();
        assert_eq!(c.live, 2);
        assert!(store.submittable(id, 3).await.unwrap().is_empty());
        // Task 0 ended COMPLETED with exit 0 but wrote nothing; task 1 hit its time limit.
        let mut finals = HashMap::new();
        finals.insert(("42".into(), 0), ("COMPLETED".into(), "0:0".into()));
        finals.insert(("42".into(), 1), ("TIMEOUT".into(), "0:15".into()));
        let c = store
            .collect(id, dir.path(), &TaskStates::new(), &finals)
            .await
            .unwrap();
        assert_eq!((c.live, c.ingested, c.requeued.len()), (0, 0, 2), "{c:?}");
        let counts = store.counts(id).await.unwrap();
        assert_eq!(counts.get(crate::JobStatus::Interrupted), 2);
        assert_eq!(store.submittable(id, 3).await.unwrap().len(), 2);
        assert!(store.active_tasks(id).await.unwrap().is_empty());
    }

    #[tokio::test]
    async fn a_failed_task_counts_against_max_failures() {
        let dir = tempfile::tempdir().unwrap();
        let (store, id, _) = submitted_store(dir.path()).await;
        let mut finals = HashMap::new();
        finals.insert(("42".into(), 0), ("FAILED".into(), "1:0".into()));
        let c = store
            .collect(id, dir.path(), &TaskStates::new(), &finals)
            .await
            .unwrap();
        assert_eq!(c.failed.len(), 1);
        // Task 1 is in neither view: gone, so put back.
        assert_eq!(c.requeued.len(), 1);
        assert!(c.requeued[0].2.starts_with("GONE"), "{c:?}");
        assert_eq!(store.submittable(id, 1).await.unwrap().len(), 1);
        assert_eq!(store.submittable(id, 2).await.unwrap().len(), 2);
    }
}
