//! The Slurm commands run as processes: `sinfo`, `sbatch`, `squeue`, `scontrol` and `sacct`.

use super::states::{parse_jobcomp, parse_sacct, parse_squeue_json, TaskStates};
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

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
