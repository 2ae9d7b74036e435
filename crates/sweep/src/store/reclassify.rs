//! The store's side of reclassification: a campaign's stored results read with their tip series,
//! and the rewritten ones written back, in one transaction.

use crate::store::{bind_result_columns, Store, StoreError, RESULT_COLUMNS};
use pfrac_solver::RunResult;
use sqlx::Row;

/// A finished job's stored result, as reclassification reads it.
pub(crate) struct StoredResult {
    pub key: String,
    /// The job's axis values, as stored (`{"e_c":0.05}`).
    pub params_json: String,
    pub result_json: String,
    /// The stored tip series (tip.csv), if there is one.
    pub tips_csv: Option<String>,
}

impl Store {
    /// Hands each finished job of campaign `campaign_id` to `rewrite`, in job order and in one
    /// `BEGIN IMMEDIATE` transaction, and writes the results it returns (result_json and the
    /// result columns). Nothing is written if `rewrite` fails.
    pub(crate) async fn rewrite_results<E: From<StoreError>>(
        &self,
        campaign_id: i64,
        mut rewrite: impl FnMut(StoredResult) -> Result<Option<RunResult>, E>,
    ) -> Result<(), E> {
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("reclassify"))?;
        let rows = sqlx::query(
            "SELECT j.id, j.key, j.params_json, r.result_json, t.csv FROM jobs j \
             JOIN results r ON r.job_id = j.id LEFT JOIN tip_series t ON t.job_id = j.id \
             WHERE j.campaign_id = ? ORDER BY j.ordinal",
        )
        .bind(campaign_id)
        .fetch_all(&mut *tx)
        .await
        .map_err(self.db("reclassify"))?;
        let update = format!(
            "UPDATE results SET result_json = ?, {} WHERE job_id = ?",
            RESULT_COLUMNS.map(|(c, _)| format!("{c} = ?")).join(", ")
        );
        for r in rows {
            let id: i64 = r.get(0);
            let stored = StoredResult {
                key: r.get(1),
                params_json: r.get(2),
                result_json: r.get(3),
                tips_csv: r.get(4),
            };
            if let Some(result) = rewrite(stored)? {
                let v = serde_json::to_value(&result).expect("a result serialises");
                let q = sqlx::query(&update).bind(v.to_string());
                bind_result_columns(q, &v)
                    .bind(id)
                    .execute(&mut *tx)
                    .await
                    .map_err(self.db("reclassify"))?;
            }
        }
        tx.commit().await.map_err(self.db("reclassify"))?;
        Ok(())
    }
}
