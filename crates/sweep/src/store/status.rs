//! What `sweep status` reads of a campaign: its jobs by status and by outcome, and where each
//! running or interrupted job is.

use super::*;

/// Counts of one campaign, by job status and by outcome.
#[derive(Clone, Debug, Default)]
pub struct Counts {
    pub by_status: BTreeMap<JobStatus, i64>,
    /// Outcome of finished jobs; `None` is "unclassified" (the classifier gave null).
    pub by_outcome: BTreeMap<Option<Outcome>, i64>,
    /// Running and interrupted jobs, in run order.
    pub unfinished: Vec<Unfinished>,
}

/// A running or interrupted job as `sweep status` shows it.
#[derive(Clone, Debug)]
pub struct Unfinished {
    pub status: JobStatus,
    /// Its axis values (JSON).
    pub params: String,
    /// The process that claimed it (running jobs).
    pub owner: String,
    /// Seconds since that process's last heartbeat (NaN where there is none).
    pub heartbeat_age: f64,
    /// The job's key: its checkpoint is `checkpoint_dir(db)/KEY.pfck`.
    pub key: String,
    pub t_end: f64,
}

impl Counts {
    pub fn get(&self, s: JobStatus) -> i64 {
        self.by_status.get(&s).copied().unwrap_or(0)
    }
    pub fn total(&self) -> i64 {
        self.by_status.values().sum()
    }
}

impl Store {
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
            c.by_outcome.insert(self.named(&r, 0)?, r.get(1));
        }
        let now = unix_now();
        for r in sqlx::query(
            "SELECT params_json, owner, heartbeat, key, t_end, status FROM jobs \
             WHERE campaign_id = ? AND status IN ('running', 'interrupted') ORDER BY ordinal",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("status"))?
        {
            let hb: Option<f64> = r.get(2);
            c.unfinished.push(Unfinished {
                status: if r.get::<String, _>(5) == "interrupted" {
                    JobStatus::Interrupted
                } else {
                    JobStatus::Running
                },
                params: r.get(0),
                owner: r.get::<Option<String>, _>(1).unwrap_or_default(),
                heartbeat_age: hb.map(|h| now - h).unwrap_or(f64::NAN),
                key: r.get(3),
                t_end: r.get(4),
            });
        }
        Ok(c)
    }
}
