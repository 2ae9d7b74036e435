//! A consistent copy of a store (`VACUUM INTO`), safe while campaigns write the live file: the
//! copy is checked, its running jobs marked interrupted (no process runs them there), its tip
//! series thinned on request, and it replaces an older copy by a rename.

use super::*;

/// What [`Store::snapshot`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// The copy's size in bytes.
    pub bytes: u64,
    pub jobs: i64,
    pub results: i64,
    /// Jobs running in the live store, interrupted in the copy (a resume from it runs them).
    pub interrupted: u64,
    /// Bytes of tip-series CSV in the live store, and in the copy.
    pub tip_bytes: i64,
    pub tip_bytes_kept: i64,
}

/// The rows of a tip series CSV kept by thinning to every `every`th: the header, data rows 0,
/// every, 2·every, ..., and the last row (the run's end, where its class is decided).
pub fn thin_tips(csv: &str, every: usize) -> String {
    let mut lines = csv.lines();
    let Some(header) = lines.next() else {
        return String::new();
    };
    let rows: Vec<&str> = lines.collect();
    let mut out = String::with_capacity(csv.len() / every.max(1) + header.len() + 1);
    out.push_str(header);
    out.push('\n');
    for (i, r) in rows.iter().enumerate() {
        if i % every.max(1) == 0 || i + 1 == rows.len() {
            out.push_str(r);
            out.push('\n');
        }
    }
    out
}

impl Store {
    /// Writes a consistent copy of this store to `out`: `VACUUM INTO` a temporary file beside
    /// it (one read transaction, so writers of the live store go on and the copy holds every
    /// transaction committed before it began, none after), then in the copy marks `running`
    /// jobs `interrupted`, thins each tip series to every `thin_tips`th row when asked (noted in
    /// `meta.tips_thinned`), checks it with `PRAGMA integrity_check`, puts it in WAL mode like
    /// every store, and renames it over `out`. Refuses `out` when it is this store's file, a
    /// file that is not a pfrac store, or a store open elsewhere (a non-empty `-wal` beside it).
    pub async fn snapshot(
        &self,
        out: &Path,
        thin_tips_every: Option<usize>,
    ) -> Result<Snapshot, StoreError> {
        let io = |why: String| StoreError::Io {
            path: out.into(),
            why,
        };
        let refused = |why: String| StoreError::Refused {
            path: out.into(),
            why,
        };
        if same_file(self.path(), out) {
            return Err(refused(format!(
                "is the store being copied ({}); give the copy another name",
                self.path().display()
            )));
        }
        let exists = std::fs::metadata(out).map(|m| m.len() > 0).unwrap_or(false);
        if exists {
            open::check_existing(out).await?;
            let mut wal = out.as_os_str().to_os_string();
            wal.push("-wal");
            if std::fs::metadata(&wal)
                .map(|m| m.len() > 0)
                .unwrap_or(false)
            {
                return Err(refused(format!(
                    "an older copy is open in another process or was not closed cleanly ({} is \
                     not empty); close it, or open it once with pfrac so that it is checkpointed",
                    Path::new(&wal).display()
                )));
            }
        }
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io(e.to_string()))?;
        }
        let tmp = open::temp_beside(out, "snapshot");
        let remove_tmp = || open::remove_db_files(&tmp);
        remove_tmp();
        let tip_bytes: i64 = sqlx::query("SELECT COALESCE(SUM(LENGTH(csv)), 0) FROM tip_series")
            .fetch_one(&self.pool)
            .await
            .map_err(self.db("snapshot"))?
            .get(0);
        let tmp_name = tmp.to_str().ok_or_else(|| io("not a UTF-8 path".into()))?;
        sqlx::query("VACUUM INTO ?")
            .bind(tmp_name)
            .execute(&self.pool)
            .await
            .map_err(self.db("snapshot (VACUUM INTO)"))?;
        let done = finish_copy(&tmp, thin_tips_every).await;
        let mut report = match done {
            Ok(r) => r,
            Err(e) => {
                remove_tmp();
                return Err(e);
            }
        };
        std::fs::rename(&tmp, out).map_err(|e| {
            remove_tmp();
            io(format!("renaming {} into place: {e}", tmp.display()))
        })?;
        remove_tmp();
        report.tip_bytes = tip_bytes;
        report.bytes = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
        Ok(report)
    }
}

/// Whether `a` and `b` name one file (the same inode, or the same path once resolved).
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
        return x.dev() == y.dev() && x.ino() == y.ino();
    }
    let resolve = |p: &Path| {
        let dir = p
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::canonicalize(dir)
            .ok()
            .map(|d| d.join(p.file_name().unwrap_or_default()))
    };
    matches!((resolve(a), resolve(b)), (Some(x), Some(y)) if x == y)
}

/// The copy's own edits, on one connection to the temporary file: interrupt its running jobs,
/// thin its tips, check it, and leave it in WAL mode (nothing is written after the switch, and
/// closing the only connection removes the empty `-wal`).
async fn finish_copy(tmp: &Path, thin_tips_every: Option<usize>) -> Result<Snapshot, StoreError> {
    let db = |context: &'static str| {
        move |source| StoreError::Db {
            path: tmp.into(),
            context,
            source,
        }
    };
    let opts = open::base_options(tmp).create_if_missing(false);
    let mut conn = sqlx::SqliteConnection::connect_with(&opts)
        .await
        .map_err(db("snapshot: opening the copy"))?;
    let interrupted = sqlx::query(
        "UPDATE jobs SET status = 'interrupted', owner = NULL, \
         last_error = 'running in the live store when this copy was taken' \
         WHERE status = 'running'",
    )
    .execute(&mut conn)
    .await
    .map_err(db("snapshot: interrupting running jobs"))?
    .rows_affected();
    if let Some(every) = thin_tips_every.filter(|&n| n > 1) {
        let rows = sqlx::query("SELECT job_id, csv FROM tip_series")
            .fetch_all(&mut conn)
            .await
            .map_err(db("snapshot: reading tip series"))?;
        let mut tx = conn.begin().await.map_err(db("snapshot: thinning"))?;
        for r in rows {
            let (id, csv): (i64, String) = (r.get(0), r.get(1));
            sqlx::query("UPDATE tip_series SET csv = ? WHERE job_id = ?")
                .bind(thin_tips(&csv, every))
                .bind(id)
                .execute(&mut *tx)
                .await
                .map_err(db("snapshot: thinning"))?;
        }
        sqlx::query("INSERT OR REPLACE INTO meta (key, value) VALUES ('tips_thinned', ?)")
            .bind(every.to_string())
            .execute(&mut *tx)
            .await
            .map_err(db("snapshot: thinning"))?;
        tx.commit().await.map_err(db("snapshot: thinning"))?;
        // The freed pages go: the copy shrinks to what it holds.
        sqlx::query("VACUUM")
            .execute(&mut conn)
            .await
            .map_err(db("snapshot: thinning"))?;
    }
    let check: String = sqlx::query("PRAGMA integrity_check(1)")
        .fetch_one(&mut conn)
        .await
        .map_err(db("snapshot: integrity_check"))?
        .get(0);
    if check != "ok" {
        return Err(StoreError::Corrupt {
            path: tmp.into(),
            why: format!("the copy fails integrity_check: {check}"),
        });
    }
    let jobs: i64 = sqlx::query("SELECT COUNT(*) FROM jobs")
        .fetch_one(&mut conn)
        .await
        .map_err(db("snapshot"))?
        .get(0);
    let results: i64 = sqlx::query("SELECT COUNT(*) FROM results")
        .fetch_one(&mut conn)
        .await
        .map_err(db("snapshot"))?
        .get(0);
    let tip_bytes_kept: i64 = sqlx::query("SELECT COALESCE(SUM(LENGTH(csv)), 0) FROM tip_series")
        .fetch_one(&mut conn)
        .await
        .map_err(db("snapshot"))?
        .get(0);
    sqlx::query("PRAGMA journal_mode = WAL")
        .fetch_all(&mut conn)
        .await
        .map_err(db("snapshot: WAL mode"))?;
    conn.close().await.map_err(db("snapshot: closing"))?;
    Ok(Snapshot {
        bytes: 0,
        jobs,
        results,
        interrupted,
        tip_bytes: 0,
        tip_bytes_kept,
    })
}

#[cfg(test)]
mod tests {
    use super::thin_tips;

    #[test]
    fn thinning_keeps_the_header_every_nth_row_and_the_last() {
        let csv = "t,x\n0,0\n1,1\n2,2\n3,3\n4,4\n5,5\n6,6\n";
        assert_eq!(thin_tips(csv, 3), "t,x\n0,0\n3,3\n6,6\n");
        assert_eq!(thin_tips(csv, 4), "t,x\n0,0\n4,4\n6,6\n");
        assert_eq!(thin_tips(csv, 1), csv);
        assert_eq!(thin_tips("t,x\n", 5), "t,x\n");
    }
}
