//! Where Slurm says a task stands: its state strings, and the `squeue --json`, `sacct` and
//! jobcomp/filetxt text they are read from.

use serde_json::Value;
use std::collections::HashMap;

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
}
