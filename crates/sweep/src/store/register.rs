//! Registering a campaign: its jobs stored (or matched to those stored, with what an edit
//! changed), a refining campaign's waves added, and its refinement state read back.

use super::*;

impl Store {
    /// Registers a campaign and its jobs. A new name inserts everything. An existing name must
    /// describe a superset of the stored jobs (an extended axis): new points are added, nothing
    /// else changes; any other edit is refused with what changed. With `must_exist` a new name is
    /// refused (for `resume`).
    pub async fn register(
        &self,
        campaign: &Campaign,
        jobs: &[Job],
        must_exist: bool,
    ) -> Result<Registration, StoreError> {
        let spec = spec_json(campaign);
        let spec_text = spec.to_string();
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("register"))?;
        let existing =
            sqlx::query("SELECT id, spec_json, solver_version FROM campaigns WHERE name = ?")
                .bind(&campaign.name)
                .fetch_optional(&mut *tx)
                .await
                .map_err(self.db("register"))?;
        let (campaign_id, created, changes, new_jobs): (i64, bool, Vec<String>, Vec<&Job>) =
            match existing {
                None => {
                    if must_exist {
                        let names: Vec<String> =
                            sqlx::query("SELECT name FROM campaigns ORDER BY name")
                                .fetch_all(&mut *tx)
                                .await
                                .map_err(self.db("register"))?
                                .iter()
                                .map(|r| r.get::<String, _>(0))
                                .collect();
                        return Err(StoreError::NoCampaign {
                            path: self.path.clone(),
                            name: campaign.name.clone(),
                            hint: if names.is_empty() {
                                "; nothing to resume (use `pfrac sweep run`)".into()
                            } else {
                                format!(
                                    " (it has: {}); use `pfrac sweep run` to start it",
                                    names.join(", ")
                                )
                            },
                        });
                    }
                    let id: i64 = sqlx::query(&format!(
                        "INSERT INTO campaigns (name, source_path, source_text, spec_json, solver_version, created_at, updated_at) \
                         VALUES (?, ?, ?, ?, ?, {NOW}, {NOW}) RETURNING id"
                    ))
                    .bind(&campaign.name)
                    .bind(source_path(campaign))
                    .bind(&campaign.text)
                    .bind(&spec_text)
                    .bind(SOLVER_VERSION)
                    .fetch_one(&mut *tx)
                    .await
                    .map_err(self.db("register"))?
                    .get(0);
                    (id, true, Vec::new(), jobs.iter().collect())
                }
                Some(row) => {
                    let id: i64 = row.get(0);
                    let old_spec: Value =
                        serde_json::from_str(&row.get::<String, _>(1)).unwrap_or(Value::Null);
                    let old_solver: String = row.get(2);
                    // Each stored job's key, canonical scene and results version.
                    let old_jobs: Vec<(String, String, String)> = sqlx::query(
                        "SELECT key, scene_json, solver_version FROM jobs WHERE campaign_id = ?",
                    )
                    .bind(id)
                    .fetch_all(&mut *tx)
                    .await
                    .map_err(self.db("register"))?
                    .iter()
                    .map(|r| (r.get(0), r.get(1), r.get(2)))
                    .collect();
                    let old_keys: HashSet<String> =
                        old_jobs.iter().map(|(k, _, _)| k.clone()).collect();
                    let new_keys: HashSet<&str> = jobs.iter().map(|j| j.key.0.as_str()).collect();
                    let lost: Vec<&(String, String, String)> = old_jobs
                        .iter()
                        .filter(|(k, _, _)| !new_keys.contains(k.as_str()))
                        .collect();
                    let mut changes = spec_changes(&old_spec, &spec);
                    if old_solver != SOLVER_VERSION {
                        changes
                            .insert(0, format!("solver version {old_solver} → {SOLVER_VERSION}"));
                    }
                    if !lost.is_empty() {
                        changes.push(format!(
                            "{} of its {} stored jobs are not in the file any more",
                            lost.len(),
                            old_keys.len()
                        ));
                        changes.extend(recomputed(&lost, jobs));
                        changes.extend(changed_defaults(&mut tx, id, jobs).await);
                        return Err(StoreError::CampaignChanged {
                            path: self.path.clone(),
                            name: campaign.name.clone(),
                            changes,
                        });
                    }
                    let new_jobs: Vec<&Job> = jobs
                        .iter()
                        .filter(|j| !old_keys.contains(&j.key.0))
                        .collect();
                    if !new_jobs.is_empty() || !changes.is_empty() {
                        sqlx::query(&format!(
                            "UPDATE campaigns SET source_path = ?, source_text = ?, spec_json = ?, solver_version = ?, updated_at = {NOW} WHERE id = ?"
                        ))
                        .bind(source_path(campaign))
                        .bind(&campaign.text)
                        .bind(&spec_text)
                        .bind(SOLVER_VERSION)
                        .bind(id)
                        .execute(&mut *tx)
                        .await
                        .map_err(self.db("register"))?;
                    }
                    (id, false, changes, new_jobs)
                }
            };
        let reused = insert_jobs(&mut tx, campaign_id, &new_jobs)
            .await
            .map_err(self.db("register"))?;
        tx.commit().await.map_err(self.db("register"))?;
        let total: i64 = sqlx::query("SELECT COUNT(*) FROM jobs WHERE campaign_id = ?")
            .bind(campaign_id)
            .fetch_one(&self.pool)
            .await
            .map_err(self.db("register"))?
            .get(0);
        Ok(Registration {
            campaign_id,
            created,
            added: new_jobs.len(),
            total: total as usize,
            changes,
            reused,
        })
    }

    /// Adds the points of refinement wave `wave` to a campaign, in one transaction, unless a job
    /// of that wave or a later one is there already (another process derived the same wave from
    /// the same results first, or the campaign moved on): then nothing is added. Returns the jobs
    /// added and, of those, the ones that took a stored result of another campaign.
    pub async fn add_wave(
        &self,
        campaign_id: i64,
        wave: u32,
        jobs: &[Job],
    ) -> Result<(usize, usize), StoreError> {
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("add wave"))?;
        let there: i64 =
            sqlx::query("SELECT COUNT(*) FROM jobs WHERE campaign_id = ? AND wave >= ?")
                .bind(campaign_id)
                .bind(wave as i64)
                .fetch_one(&mut *tx)
                .await
                .map_err(self.db("add wave"))?
                .get(0);
        if there > 0 {
            tx.rollback().await.map_err(self.db("add wave"))?;
            return Ok((0, 0));
        }
        let old: HashSet<String> = sqlx::query("SELECT key FROM jobs WHERE campaign_id = ?")
            .bind(campaign_id)
            .fetch_all(&mut *tx)
            .await
            .map_err(self.db("add wave"))?
            .iter()
            .map(|r| r.get::<String, _>(0))
            .collect();
        let new: Vec<&Job> = jobs.iter().filter(|j| !old.contains(&j.key.0)).collect();
        let reused = insert_jobs(&mut tx, campaign_id, &new)
            .await
            .map_err(self.db("add wave"))?;
        sqlx::query(&format!(
            "UPDATE campaigns SET updated_at = {NOW} WHERE id = ?"
        ))
        .bind(campaign_id)
        .execute(&mut *tx)
        .await
        .map_err(self.db("add wave"))?;
        tx.commit().await.map_err(self.db("add wave"))?;
        Ok((new.len(), reused))
    }

    /// Every job of a campaign with what refinement needs of it, in run order.
    pub async fn refine_state(&self, campaign_id: i64) -> Result<Vec<RefineRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT j.key, j.params_json, j.status, j.failures, r.outcome, r.split_kind, j.wave, \
             j.result_of IS NOT NULL, j.material, j.gamma0_over_mu_xi, j.w_over_gamma0 \
             FROM jobs j LEFT JOIN results r ON r.job_id = j.id \
             WHERE j.campaign_id = ? ORDER BY j.ordinal",
        )
        .bind(campaign_id)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("refine"))?;
        rows.iter()
            .map(|r| -> Result<RefineRow, StoreError> {
                Ok(RefineRow {
                    key: r.get(0),
                    params: serde_json::from_str(&r.get::<String, _>(1)).unwrap_or(Value::Null),
                    status: JobStatus::parse(&r.get::<String, _>(2)).unwrap_or(JobStatus::Pending),
                    failures: r.get(3),
                    outcome: self.named(r, 4)?,
                    split_kind: self.named(r, 5)?,
                    wave: r.get::<i64, _>(6) as u32,
                    reused: r.get(7),
                    material: r.get(8),
                    gamma0_over_mu_xi: r.get(9),
                    w_over_gamma0: r.get(10),
                })
            })
            .collect()
    }

    /// The axis values and wave of the jobs that refinement added to the campaign called `name`
    /// (wave ≥ 1); none for a campaign the store does not hold.
    pub async fn refined_points(&self, name: &str) -> Result<Vec<(Value, u32)>, StoreError> {
        let rows = sqlx::query(
            "SELECT j.params_json, j.wave FROM jobs j JOIN campaigns c ON c.id = j.campaign_id \
             WHERE c.name = ? AND j.wave > 0 ORDER BY j.ordinal",
        )
        .bind(name)
        .fetch_all(&self.pool)
        .await
        .map_err(self.db("refine"))?;
        Ok(rows
            .iter()
            .map(|r| {
                (
                    serde_json::from_str(&r.get::<String, _>(0)).unwrap_or(Value::Null),
                    r.get::<i64, _>(1) as u32,
                )
            })
            .collect())
    }

    /// The stored spec of a campaign (`{"base", "axes", "refine"}`), as its last registration wrote it.
    pub async fn spec(&self, campaign_id: i64) -> Result<Value, StoreError> {
        let r = sqlx::query("SELECT spec_json FROM campaigns WHERE id = ?")
            .bind(campaign_id)
            .fetch_one(&self.pool)
            .await
            .map_err(self.db("campaign"))?;
        Ok(serde_json::from_str(&r.get::<String, _>(0)).unwrap_or(Value::Null))
    }
}

/// Inserts `jobs` into a campaign after its last ordinal (inside the caller's transaction). A job
/// whose key has a result in another campaign of the store takes a copy of that result (row and
/// tip series) and its final status instead of being run: the key is the scene and the solver, so
/// the run would give the same result. `result_of` names the job it came from. Returns how many
/// took one.
pub(super) async fn insert_jobs(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    campaign_id: i64,
    jobs: &[&Job],
) -> Result<usize, sqlx::Error> {
    let base_ordinal: i64 =
        sqlx::query("SELECT COALESCE(MAX(ordinal) + 1, 0) FROM jobs WHERE campaign_id = ?")
            .bind(campaign_id)
            .fetch_one(&mut **tx)
            .await?
            .get(0);
    let insert = format!(
        "INSERT INTO jobs (campaign_id, key, ordinal, params_json, scene_json, material, e_c, \
         gamma0_over_mu_xi, w_over_gamma0, beta, seed, t_end, h, dt_factor, lx, ly, \
         solver_version, wave, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, {NOW}) \
         RETURNING id"
    );
    let columns = ["status", "host", "threads", "result_json", "finished_at"]
        .into_iter()
        .chain(RESULT_COLUMNS.iter().map(|(c, _)| *c))
        .collect::<Vec<_>>()
        .join(", ");
    let copy_result = format!(
        "INSERT INTO results (job_id, {columns}) SELECT ?, {columns} FROM results WHERE job_id = ?"
    );
    let mut reused = 0;
    for (i, j) in jobs.iter().enumerate() {
        let s = &j.scene;
        let id: i64 = sqlx::query(&insert)
            .bind(campaign_id)
            .bind(&j.key.0)
            .bind(base_ordinal + i as i64)
            .bind(j.point_json().to_string())
            .bind(s.canonical_json())
            .bind(s.material.name())
            .bind(s.e_c)
            .bind(s.gamma0())
            .bind(s.w_over_gamma0)
            .bind(s.beta)
            .bind(s.seed as i64)
            .bind(s.t_end)
            .bind(s.h)
            .bind(s.dt_factor)
            .bind(s.lx)
            .bind(s.ly)
            .bind(pfrac_solver::results_version(s))
            .bind(j.wave as i64)
            .fetch_one(&mut **tx)
            .await?
            .get(0);
        let twin = sqlx::query(
            "SELECT j.id, j.status, j.host, j.finished_at, COALESCE(j.result_of, j.id) FROM jobs j \
             JOIN results r ON r.job_id = j.id WHERE j.key = ? AND j.campaign_id != ? \
             AND j.status IN ('completed', 'diverged') ORDER BY j.id LIMIT 1",
        )
        .bind(&j.key.0)
        .bind(campaign_id)
        .fetch_optional(&mut **tx)
        .await?;
        let Some(twin) = twin else { continue };
        let from: i64 = twin.get(0);
        sqlx::query(&copy_result)
            .bind(id)
            .bind(from)
            .execute(&mut **tx)
            .await?;
        sqlx::query(
            "INSERT INTO tip_series (job_id, csv) SELECT ?, csv FROM tip_series WHERE job_id = ?",
        )
        .bind(id)
        .bind(from)
        .execute(&mut **tx)
        .await?;
        sqlx::query(
            "UPDATE jobs SET status = ?, host = ?, finished_at = ?, result_of = ? WHERE id = ?",
        )
        .bind(twin.get::<String, _>(1))
        .bind(twin.get::<Option<String>, _>(2))
        .bind(twin.get::<Option<String>, _>(3))
        .bind(twin.get::<i64, _>(4))
        .bind(id)
        .execute(&mut **tx)
        .await?;
        reused += 1;
    }
    Ok(reused)
}

/// What the store keeps of a campaign file to say later what was edited.
pub(super) fn spec_json(c: &Campaign) -> Value {
    let axes: serde_json::Map<String, Value> = c
        .axes
        .iter()
        .map(|a| {
            (
                a.key.clone(),
                Value::Array(a.values.iter().map(toml_to_json).collect()),
            )
        })
        .collect();
    let mut spec = json!({
        "base": toml_to_json(&toml::Value::Table(c.base.clone())),
        "axes": axes,
    });
    if let Some(r) = &c.refine {
        spec["refine"] = json!({
            "axis": r.axis, "from": r.from, "to": r.to, "start": r.start, "tol": r.tol,
        });
    }
    spec
}

/// Human-readable differences between two stored specs.
pub(super) fn spec_changes(old: &Value, new: &Value) -> Vec<String> {
    let mut out = Vec::new();
    let mut ob = Vec::new();
    let mut nb = Vec::new();
    flatten("", &old["base"], &mut ob);
    flatten("", &new["base"], &mut nb);
    let ob: BTreeMap<String, Value> = ob.into_iter().filter(|(k, _)| !k.is_empty()).collect();
    let nb: BTreeMap<String, Value> = nb.into_iter().filter(|(k, _)| !k.is_empty()).collect();
    let same = |a: &Value, b: &Value| match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    };
    for (k, v) in &ob {
        match nb.get(k) {
            None => out.push(format!("scene: {k} = {v} removed")),
            Some(w) if !same(v, w) => out.push(format!("scene: {k} = {v} → {w}")),
            Some(_) => {}
        }
    }
    for (k, w) in &nb {
        if !ob.contains_key(k) {
            out.push(format!("scene: {k} = {w} added"));
        }
    }
    let empty = serde_json::Map::new();
    let oa = old["axes"].as_object().unwrap_or(&empty);
    let na = new["axes"].as_object().unwrap_or(&empty);
    let list = |v: &[&Value]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (k, v) in oa {
        let ov: Vec<&Value> = v.as_array().map(|a| a.iter().collect()).unwrap_or_default();
        match na.get(k) {
            None => out.push(format!("axis {k} removed (was [{}])", list(&ov))),
            Some(w) => {
                let nv: Vec<&Value> = w.as_array().map(|a| a.iter().collect()).unwrap_or_default();
                let added: Vec<&Value> = nv
                    .iter()
                    .copied()
                    .filter(|x| !ov.iter().any(|y| same(x, y)))
                    .collect();
                let removed: Vec<&Value> = ov
                    .iter()
                    .copied()
                    .filter(|x| !nv.iter().any(|y| same(x, y)))
                    .collect();
                if !added.is_empty() {
                    out.push(format!("axis {k}: added [{}]", list(&added)));
                }
                if !removed.is_empty() {
                    out.push(format!("axis {k}: removed [{}]", list(&removed)));
                }
            }
        }
    }
    for (k, w) in na {
        if !oa.contains_key(k) {
            let nv: Vec<&Value> = w.as_array().map(|a| a.iter().collect()).unwrap_or_default();
            out.push(format!("axis {k} added ([{}])", list(&nv)));
        }
    }
    let (or, nr) = (&old["refine"], &new["refine"]);
    match (or.is_null(), nr.is_null()) {
        (true, true) => {}
        (true, false) => out.push(format!("[refine] added ({nr})")),
        (false, true) => out.push(format!("[refine] removed (was {or})")),
        (false, false) => {
            for k in ["axis", "from", "to", "start", "tol"] {
                if !same(&or[k], &nr[k]) {
                    out.push(format!("refine {k} = {} → {}", or[k], nr[k]));
                }
            }
        }
    }
    out
}

/// Why stored jobs that the file still holds lost their keys: this build computes their
/// scenes differently ([`pfrac_solver::results_version`]), so their results are not this build's.
fn recomputed(lost: &[&(String, String, String)], jobs: &[Job]) -> Vec<String> {
    // The file's scenes, each serialised once, with the version this build computes them at.
    let now_of: std::collections::HashMap<String, &'static str> = jobs
        .iter()
        .map(|j| {
            (
                j.scene.canonical_json(),
                pfrac_solver::results_version(&j.scene),
            )
        })
        .collect();
    let mut by_version: BTreeMap<(&str, &'static str), usize> = BTreeMap::new();
    for (_, scene, version) in lost {
        if let Some(&now) = now_of.get(scene) {
            *by_version.entry((version.as_str(), now)).or_default() += 1;
        }
    }
    by_version
        .into_iter()
        .map(|((old, now), n)| {
            format!(
                "{n} of them are in the file with the same scene, which this build computes \
                 differently (results version {old} → {now}, CHANGELOG.md): resume the campaign \
                 with the build that ran them, or run the file under a new `name` (or another \
                 --db) to compute them again"
            )
        })
        .collect()
}

/// The campaign file's absolute path, as the store records it.
pub(super) fn source_path(c: &Campaign) -> String {
    std::fs::canonicalize(&c.path)
        .unwrap_or_else(|_| c.path.clone())
        .display()
        .to_string()
}

impl Store {
    /// Removes a campaign that holds no result: its jobs, their Slurm records and the
    /// checkpoints no job left in the store shares (`pfrac sweep forget`), so that a file started
    /// by mistake can be edited and run again under its name. Jobs of processes that are gone
    /// are reclaimed first. Refused, with nothing removed, when any of its jobs has a result (a
    /// store never drops a finished run: run the edited file under a new `name`), runs in a live
    /// process, or is out with Slurm. Returns the number of jobs removed.
    pub async fn forget(&self, name: &str, stale_after: Duration) -> Result<usize, StoreError> {
        let c = self.campaign(name).await?;
        self.reclaim(c.id, &Owner::this_process(), stale_after)
            .await?;
        let refused = |why: String| StoreError::Refused {
            path: self.path.clone(),
            why: format!("campaign {name}: {why}"),
        };
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("forget"))?;
        let on_campaign = |sql: &'static str| sqlx::query(sql).bind(c.id);
        let r = on_campaign(
            "SELECT (SELECT COUNT(*) FROM results r JOIN jobs j ON j.id = r.job_id \
                     WHERE j.campaign_id = ?1), \
                    (SELECT COUNT(*) FROM jobs WHERE campaign_id = ?1 AND status = 'running'), \
                    (SELECT COUNT(*) FROM slurm_tasks t JOIN jobs j ON j.id = t.job_id \
                     WHERE j.campaign_id = ?1 AND t.active = 1)",
        )
        .fetch_one(&mut *tx)
        .await
        .map_err(self.db("forget"))?;
        let (results, running, submitted): (i64, i64, i64) = (r.get(0), r.get(1), r.get(2));
        if results > 0 {
            return Err(refused(format!(
                "{results} of its jobs have results, and a store never drops a finished run; \
                 run the edited file under a new `name` (or another --db) instead"
            )));
        }
        if running > 0 {
            return Err(refused(format!(
                "{running} of its jobs are running in a live process; stop it first"
            )));
        }
        if submitted > 0 {
            return Err(refused(format!(
                "{submitted} of its jobs are out with Slurm; `sweep collect` them first"
            )));
        }
        let keys: Vec<String> = on_campaign("SELECT key FROM jobs WHERE campaign_id = ?")
            .fetch_all(&mut *tx)
            .await
            .map_err(self.db("forget"))?
            .iter()
            .map(|r| r.get(0))
            .collect();
        for sql in [
            "DELETE FROM slurm_tasks WHERE job_id IN (SELECT id FROM jobs WHERE campaign_id = ?)",
            "DELETE FROM jobs WHERE campaign_id = ?",
            "DELETE FROM campaigns WHERE id = ?",
        ] {
            on_campaign(sql)
                .execute(&mut *tx)
                .await
                .map_err(self.db("forget"))?;
        }
        let mut shared = HashSet::new();
        for k in &keys {
            let other: Option<i64> = sqlx::query("SELECT 1 FROM jobs WHERE key = ? LIMIT 1")
                .bind(k)
                .fetch_optional(&mut *tx)
                .await
                .map_err(self.db("forget"))?
                .map(|r| r.get(0));
            if other.is_some() {
                shared.insert(k.clone());
            }
        }
        tx.commit().await.map_err(self.db("forget"))?;
        let ck = checkpoint_dir(&self.path);
        for k in keys.iter().filter(|k| !shared.contains(*k)) {
            let _ = std::fs::remove_file(ck.join(format!("{k}.pfck")));
        }
        Ok(keys.len())
    }
}
