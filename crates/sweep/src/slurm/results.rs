//! What a worker leaves in the results directory (its result file, tip.csv and checkpoint,
//! named by job key), and when a result file counts as a result.

use pfrac_solver::RunResult;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `format` of a worker's result file.
pub const RESULT_FORMAT: &str = "pfrac-worker-result";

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
