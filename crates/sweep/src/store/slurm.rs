//! The store's side of Slurm: the `slurm_tasks` rows of a campaign's submissions, and a worker's
//! result ingested with the settling of its tasks.

use crate::slurm::{ActiveTask, Submittable, WorkerResult};
use crate::store::{insert_result, Store, StoreError, NOW};
use serde_json::Value;
use sqlx::Row;
use std::path::{Path, PathBuf};

/// [`crate::store::label_of`] of a stored `params_json`.
fn label_of(params: &str) -> String {
    crate::store::label_of(&serde_json::from_str(params).unwrap_or(Value::Null))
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
    pub(crate) async fn unfinished(
        &self,
        campaign_id: i64,
    ) -> Result<Vec<(i64, String)>, StoreError> {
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
    pub(crate) async fn settle_without_result(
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

    pub(crate) async fn set_task_state(&self, task_id: i64, state: &str) -> Result<(), StoreError> {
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
}
