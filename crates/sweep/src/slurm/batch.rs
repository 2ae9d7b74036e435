//! The batch script of one job array: its `#SBATCH` options and the `pfrac worker` line.

use std::path::{Path, PathBuf};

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

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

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
}
