//! `collect`: ingesting a campaign's complete result files and settling the tasks that Slurm no
//! longer runs; the submissions as the store returns them.

use super::manifest::Manifest;
use super::results::{checkpoint_path, read_complete_result, Incomplete};
use super::states::{phase, Phase, TaskStates};
use crate::store::{rekey_checkpoint, Store, StoreError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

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

impl Store {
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
