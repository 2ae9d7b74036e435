//! Campaigns on a real Slurm: `sweep submit --slurm`, the workers, `sweep collect`, against the
//! single-node cluster that `.ci/slurm.sh start` runs (slurmctld + slurmd + munge on 127.0.0.1).
//! The results must equal those of the same campaign run locally, field for field (wall time
//! aside), tip series included; a task killed with scancel is put back by `collect`, submitted
//! again, resumes from its checkpoint and completes, and no job ever gets two results.
//!
//! Without a Slurm that answers (`sinfo`), these tests print why and pass: the README's test
//! command must pass on a machine without Slurm. `.ci/run` starts one, so CI runs them for real.
//! `SLURM_CONF` is taken from the environment, or from `.ci/slurm.sh`'s state dir
//! (`$SLURM_TEST_DIR`, default /tmp/slurm-local).

use crate::common::{pfrac, sql};
use serde_json::Value;
use sqlx::Row;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The slurm.conf to use, if a controller answers with it. Where Slurm is required
/// (`PFRAC_REQUIRE_SLURM=1`, which `.ci/run` sets after starting one) a missing or silent
/// controller fails the test instead of skipping it.
fn slurm() -> Option<String> {
    let conf = find_slurm();
    if conf.is_none() && std::env::var("PFRAC_REQUIRE_SLURM").as_deref() == Ok("1") {
        panic!("PFRAC_REQUIRE_SLURM=1 but no Slurm controller answers (see the message above)");
    }
    conf
}

fn find_slurm() -> Option<String> {
    let dir = std::env::var("SLURM_TEST_DIR").unwrap_or_else(|_| "/tmp/slurm-local".into());
    let in_dir = Path::new(&dir).join("slurm.conf");
    let conf = std::env::var("SLURM_CONF")
        .ok()
        .or_else(|| in_dir.exists().then(|| in_dir.display().to_string()));
    let Some(conf) = conf else {
        eprintln!(
            "skipping: no Slurm here (no SLURM_CONF, no {}); \
             `.ci/slurm.sh install && .ci/slurm.sh start` makes one",
            in_dir.display()
        );
        return None;
    };
    let ok = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .env("SLURM_CONF", &conf)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        eprintln!("skipping: sinfo does not answer with SLURM_CONF={conf} (is slurmctld running? `.ci/slurm.sh start`)");
        return None;
    }
    Some(conf)
}

fn pf(conf: &str, args: &[&str], dir: &Path) -> Output {
    Command::new(pfrac())
        .args(args)
        .current_dir(dir)
        .env("SLURM_CONF", conf)
        .output()
        .expect("run pfrac")
}

fn ok(o: Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        o.status.success(),
        "{what}: {}\nstdout: {}\nstderr: {err}",
        o.status,
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stdout).into_owned() + &err
}

/// A campaign on 16×8 ξ² boxes with φ frozen (about 0.2 ms per ξ/c_s of t_end).
fn campaign(dir: &Path, name: &str, t_end: &[f64], seeds: &[u32]) -> PathBuf {
    let list = |v: Vec<String>| v.join(", ");
    let text = format!(
        "name = \"{name}\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nfreeze_phi = true\n\
         [scene.observe]\ntip_every = 100\n[axes]\nt_end = [{}]\nseed = [{}]\n",
        list(t_end.iter().map(|t| format!("{t:?}")).collect()),
        list(seeds.iter().map(|s| s.to_string()).collect()),
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// `sweep submit CAMPAIGN --slurm` on slurm.db with checkpoints every 0.2 minutes; its stdout.
fn submit_with_checkpoints(conf: &str, campaign: &str, dir: &Path, what: &str) -> String {
    let args = [
        "sweep",
        "submit",
        campaign,
        "--db",
        "slurm.db",
        "--slurm",
        "--checkpoint-every",
        "0.2",
    ];
    ok(pf(conf, &args, dir), what)
}

/// Job key → (result.json without wall_seconds, tip.csv), and the number of result rows.
fn stored(db: &Path) -> (BTreeMap<String, (Value, String)>, i64) {
    sql(db, |c| {
        Box::pin(async move {
            let rows = sqlx::query(
                "SELECT j.key, r.result_json, t.csv FROM results r JOIN jobs j ON j.id = r.job_id \
                 JOIN tip_series t ON t.job_id = r.job_id",
            )
            .fetch_all(&mut *c)
            .await
            .unwrap();
            let n: i64 = sqlx::query("SELECT COUNT(*) FROM results")
                .fetch_one(&mut *c)
                .await
                .unwrap()
                .get(0);
            let m = rows
                .iter()
                .map(|r| {
                    let mut v: Value = serde_json::from_str(&r.get::<String, _>(1)).unwrap();
                    v.as_object_mut().unwrap().remove("wall_seconds");
                    (r.get::<String, _>(0), (v, r.get::<String, _>(2)))
                })
                .collect();
            (m, n)
        })
    })
}

fn job_status(db: &Path, key: &str) -> String {
    let key = key.to_string();
    sql(db, move |c| {
        Box::pin(async move {
            sqlx::query("SELECT status FROM jobs WHERE key = ?")
                .bind(key)
                .fetch_one(c)
                .await
                .unwrap()
                .get(0)
        })
    })
}

/// Runs `collect` until every job of `db` has a result.
fn collect_until_done(conf: &str, camp: &Path, db: &Path, jobs: usize, timeout: Duration) {
    let t0 = Instant::now();
    let dbs = db.display().to_string();
    let cs = camp.display().to_string();
    loop {
        ok(
            pf(
                conf,
                &["sweep", "collect", &cs, "--db", &dbs],
                camp.parent().unwrap(),
            ),
            "collect",
        );
        if stored(db).0.len() == jobs {
            return;
        }
        assert!(
            t0.elapsed() < timeout,
            "timed out waiting for {jobs} results; status:\n{}",
            ok(
                pf(
                    conf,
                    &["sweep", "status", &cs, "--db", &dbs],
                    camp.parent().unwrap()
                ),
                "status"
            )
        );
        std::thread::sleep(Duration::from_millis(300));
    }
}

fn assert_same_results(local: &Path, remote: &Path, jobs: usize) {
    let (a, na) = stored(local);
    let (b, nb) = stored(remote);
    assert_eq!(na as usize, jobs);
    assert_eq!(nb as usize, jobs, "one result per job, never two");
    assert_eq!(a.len(), b.len());
    for (key, (ra, ta)) in &a {
        let (rb, tb) = b
            .get(key)
            .unwrap_or_else(|| panic!("job {key}: no Slurm result"));
        assert_eq!(ra, rb, "job {key}: result.json differs");
        assert_eq!(ta, tb, "job {key}: tip.csv differs");
    }
}

#[test]
fn slurm_campaign_round_trip_equals_local_run() {
    let Some(conf) = slurm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let camp = campaign(d, "slurm-rt", &[2.0], &[1, 2, 3]);
    let cs = camp.display().to_string();
    ok(
        pf(&conf, &["sweep", "run", &cs, "--db", "local.db"], d),
        "local run",
    );

    // The dry run prints the script and submits nothing.
    let dry = ok(
        pf(
            &conf,
            &[
                "sweep",
                "submit",
                &cs,
                "--db",
                "slurm.db",
                "--slurm",
                "--max-parallel",
                "2",
                "--dry-run",
            ],
            d,
        ),
        "dry run",
    );
    assert!(dry.contains("#SBATCH --array=0-2%2"), "{dry}");
    assert!(dry.contains(" worker "), "{dry}");

    let t0 = Instant::now();
    let out = ok(
        pf(
            &conf,
            &[
                "sweep",
                "submit",
                &cs,
                "--db",
                "slurm.db",
                "--slurm",
                "--max-parallel",
                "2",
            ],
            d,
        ),
        "submit",
    );
    assert!(out.contains("submitted 3 jobs"), "{out}");
    // Queued or running: a second submit sends nothing.
    let again = ok(
        pf(
            &conf,
            &["sweep", "submit", &cs, "--db", "slurm.db", "--slurm"],
            d,
        ),
        "second submit",
    );
    assert!(again.contains("nothing to submit"), "{again}");
    let st = ok(
        pf(&conf, &["sweep", "status", &cs, "--db", "slurm.db"], d),
        "status",
    );
    // A short job can finish between the submit and this status (seen once on an idle machine:
    // "completed 1" and "2 jobs submitted"): every job is either still with Slurm or done.
    let count = |pat: &str, end: &[&str]| -> usize {
        st.split(pat)
            .nth(1)
            .and_then(|r| end.iter().try_fold(r, |r, e| r.split(e).next()))
            .and_then(|n| n.trim().parse().ok())
            .unwrap_or(0)
    };
    let (with_slurm, done) = (
        count("slurm:", &["jobs submitted"]),
        count("completed", &[",", "\n"]),
    );
    assert_eq!(with_slurm + done, 3, "{st}");
    assert!(with_slurm >= 1, "{st}");
    collect_until_done(
        &conf,
        &camp,
        &d.join("slurm.db"),
        3,
        Duration::from_secs(300),
    );
    eprintln!(
        "slurm round trip (submit, 3 tasks of 16x8 xi^2 to t_end = 2, collect): {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    assert_same_results(&d.join("local.db"), &d.join("slurm.db"), 3);
    // Collecting again changes nothing.
    let again = ok(
        pf(&conf, &["sweep", "collect", &cs, "--db", "slurm.db"], d),
        "collect",
    );
    assert!(
        again.contains("0 results collected (0 were already in)"),
        "{again}"
    );
    assert_eq!(stored(&d.join("slurm.db")).1, 3);
}

#[test]
fn scancelled_slurm_task_is_resubmitted_resumes_and_completes() {
    let Some(conf) = slurm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // One short job and one of several seconds, checkpointed every 0.2 s of wall time.
    let camp = campaign(d, "slurm-cancel", &[2.0, 10000.0], &[1]);
    let cs = camp.display().to_string();
    let c = pfrac_sweep::Campaign::from_file(&camp).unwrap();
    let jobs = pfrac_sweep::expand(&c).unwrap().jobs;
    let long = jobs
        .iter()
        .find(|j| j.scene.t_end > 100.0)
        .unwrap()
        .key
        .0
        .clone();

    let out = submit_with_checkpoints(&conf, &cs, d, "submit");
    let array = out.lines().next().unwrap().trim().to_string();
    let results = d.join("slurm.db.results/slurm-cancel");
    let ck = results.join(format!("{long}.pfck"));
    let long_index = 1; // the expansion order: t_end = 2 first
    let task = format!("{array}_{long_index}");
    let t0 = Instant::now();
    while !ck.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoint of the long job"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let sc = Command::new("scancel")
        .arg(&task)
        .env("SLURM_CONF", &conf)
        .output()
        .unwrap();
    assert!(sc.status.success(), "scancel {task}");
    // Wait until Slurm has ended it, then collect puts it back.
    let t0 = Instant::now();
    loop {
        let q = Command::new("squeue")
            .args(["--json"])
            .env("SLURM_CONF", &conf)
            .output()
            .unwrap();
        let states =
            pfrac_sweep::slurm::parse_squeue_json(&String::from_utf8_lossy(&q.stdout)).unwrap();
        let st = states.get(&(array.clone(), long_index)).cloned();
        if st.as_deref().map(pfrac_sweep::slurm::phase) != Some(pfrac_sweep::slurm::Phase::Live) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{task} still {st:?}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let col = ok(
        pf(&conf, &["sweep", "collect", &cs, "--db", "slurm.db"], d),
        "collect",
    );
    assert!(
        col.contains(&format!("slurm task {task}")) && col.contains("CANCELLED"),
        "{col}"
    );
    assert_eq!(job_status(&d.join("slurm.db"), &long), "interrupted");
    assert!(ck.exists(), "the cancelled task kept its checkpoint");

    let out = submit_with_checkpoints(&conf, &cs, d, "resubmit");
    assert!(out.contains("submitted 1 jobs"), "{out}");
    collect_until_done(
        &conf,
        &camp,
        &d.join("slurm.db"),
        2,
        Duration::from_secs(300),
    );
    let array2 = out.lines().next().unwrap().trim().to_string();
    let log = std::fs::read_to_string(results.join(format!("slurm-{array2}_0.log"))).unwrap();
    assert!(log.contains("resuming from"), "{log}");

    // The same campaign run locally, without interruption.
    ok(
        pf(&conf, &["sweep", "run", &cs, "--db", "local.db"], d),
        "local run",
    );
    assert_same_results(&d.join("local.db"), &d.join("slurm.db"), 2);
}

#[test]
fn a_submission_made_before_an_upgrade_re_keyed_its_jobs_is_still_collected() {
    // An upgrade that re-keys stored jobs (`Store::upgrade_scenes`: a key a newer pfrac writes
    // out, read as what old scenes meant) can come while a submission is out. Its manifest, and
    // so its workers' result files, keep the keys of then, while the store's jobs now have new
    // ones. Make that state from a real submission: run the campaign on Slurm with
    // `stop_at_grip = 0` written out (keys K), then turn store and spool into what a pfrac from
    // before that key would have left: the key stripped from the stored and manifest scenes, jobs,
    // manifest tasks and result files keyed by the old form's hash, the upgrade pending.
    // `collect` upgrades the store (K again) and must still find every result, rerunning nothing.
    let Some(conf) = slurm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let camp = campaign(d, "slurm-rekey", &[2.0], &[1, 2]);
    let text = std::fs::read_to_string(&camp)
        .unwrap()
        .replace("[scene.observe]\n", "[scene.observe]\nstop_at_grip = 0\n");
    std::fs::write(&camp, text).unwrap();
    let cs = camp.display().to_string();
    ok(
        pf(&conf, &["sweep", "run", &cs, "--db", "local.db"], d),
        "local run",
    );
    let out = ok(
        pf(
            &conf,
            &["sweep", "submit", &cs, "--db", "slurm.db", "--slurm"],
            d,
        ),
        "submit",
    );
    assert!(out.contains("submitted 2 jobs"), "{out}");
    let spool = d.join("slurm.db.results").join("slurm-rekey");
    let results = || {
        std::fs::read_dir(&spool)
            .map(|r| {
                r.filter_map(|e| e.ok())
                    .filter(|e| e.file_name().to_string_lossy().ends_with(".result.json"))
                    .count()
            })
            .unwrap_or(0)
    };
    let t0 = Instant::now();
    while results() < 2 {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no results in {}",
            spool.display()
        );
        std::thread::sleep(Duration::from_millis(300));
    }

    let old_form = |json: &str| {
        let old = json.replace("\"stop_at_grip\":0.0,", "");
        assert!(!old.contains("stop_at_grip"), "{old}");
        let key = pfrac_sweep::JobKey::of_canonical(&old, pfrac_solver::RESULTS_VERSION).0;
        (old, key)
    };
    let mut renamed = 0;
    for e in std::fs::read_dir(&spool).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if !(name.starts_with("array-") && name.ends_with(".json")) {
            continue;
        }
        let mut m: Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        for t in m["tasks"].as_array_mut().unwrap() {
            let (new_key, json) = (
                t["key"].as_str().unwrap().to_string(),
                t["scene_json"].as_str().unwrap().to_string(),
            );
            let (old, key) = old_form(&json);
            assert_ne!(key, new_key);
            t["key"] = Value::from(key.clone());
            t["scene_json"] = Value::from(old);
            let res = spool.join(format!("{new_key}.result.json"));
            let mut r: Value =
                serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
            r["key"] = Value::from(key.clone());
            std::fs::write(spool.join(format!("{key}.result.json")), r.to_string()).unwrap();
            std::fs::remove_file(&res).unwrap();
            std::fs::rename(
                spool.join(format!("{new_key}.tip.csv")),
                spool.join(format!("{key}.tip.csv")),
            )
            .unwrap();
            renamed += 1;
        }
        std::fs::write(&p, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    }
    assert_eq!(renamed, 2);
    let db = d.join("slurm.db");
    let rows: Vec<(i64, String)> = sql(&db, |c| {
        Box::pin(async move {
            sqlx::query("SELECT id, scene_json FROM jobs")
                .fetch_all(&mut *c)
                .await
                .unwrap()
                .iter()
                .map(|r| (r.get(0), r.get(1)))
                .collect()
        })
    });
    assert_eq!(rows.len(), 2);
    crate::common::sql_write(&db, move |c| {
        Box::pin(async move {
            for (id, json) in rows {
                let (old, key) = old_form(&json);
                sqlx::query("UPDATE jobs SET scene_json = ?, key = ? WHERE id = ?")
                    .bind(old)
                    .bind(key)
                    .bind(id)
                    .execute(&mut *c)
                    .await
                    .unwrap();
            }
            sqlx::query(
                "INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'test')",
            )
            .execute(&mut *c)
            .await
            .unwrap();
        })
    });

    collect_until_done(&conf, &camp, &db, 2, Duration::from_secs(60));
    assert_same_results(&d.join("local.db"), &db, 2);
    let submissions = sql(&db, |c| {
        Box::pin(async move {
            sqlx::query("SELECT COUNT(*) FROM slurm_tasks")
                .fetch_one(c)
                .await
                .unwrap()
                .get::<i64, _>(0)
        })
    });
    assert_eq!(submissions, 2, "nothing was submitted again");
}

#[test]
fn a_refining_campaign_goes_one_wave_per_array_and_equals_a_local_run() {
    let Some(conf) = slurm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // tests/refine.rs's threshold box: NH 24×12 ξ² at h = 0.25 to t = 50, about 1 s a job.
    let camp = d.join("slurm-refine.toml");
    std::fs::write(
        &camp,
        "name = \"slurm-refine\"\n[scene]\nlx = 24.0\nly = 12.0\nh = 0.25\nt_end = 50.0\n\
         material = \"neo-hookean\"\ne_c = 0.1\n[scene.classify]\nmin_window_distance = 0.5\n\
         v_arrest = 0.2\n[refine]\naxis = \"w_over_gamma0\"\nfrom = 0.6\nto = 1.8\nstart = 4\n\
         tol = 0.1\n",
    )
    .unwrap();
    let cs = camp.display().to_string();
    ok(
        pf(
            &conf,
            &["sweep", "run", &cs, "--db", "local.db", "--jobs", "2"],
            d,
        ),
        "local run",
    );
    let jobs = stored(&d.join("local.db")).0.len();
    assert!(jobs > 4, "the local run refined nothing");
    let out = ok(
        pf(
            &conf,
            &[
                "sweep", "submit", &cs, "--db", "slurm.db", "--slurm", "--slots", "2",
            ],
            d,
        ),
        "submit",
    );
    assert!(out.contains("submitted 4 jobs"), "the start points: {out}");
    let db = d.join("slurm.db");
    let active = |db: &Path| -> i64 {
        sql(db, |c| {
            Box::pin(async move {
                sqlx::query("SELECT COUNT(*) FROM slurm_tasks WHERE active = 1")
                    .fetch_one(c)
                    .await
                    .unwrap()
                    .get(0)
            })
        })
    };
    let t0 = Instant::now();
    // Each collect that finds its wave complete submits the next.
    while !(stored(&db).0.len() == jobs && active(&db) == 0) {
        assert!(t0.elapsed() < Duration::from_secs(600), "timed out");
        std::thread::sleep(Duration::from_millis(500));
        ok(
            pf(
                &conf,
                &["sweep", "collect", &cs, "--db", "slurm.db", "--slots", "2"],
                d,
            ),
            "collect",
        );
    }
    assert_same_results(&d.join("local.db"), &db, jobs);
    // One array per wave, each holding that wave alone.
    let (arrays, waves, mixed): (i64, i64, i64) = sql(&db, |c| {
        Box::pin(async move {
            let r = sqlx::query(
                "SELECT (SELECT COUNT(DISTINCT slurm_job_id) FROM slurm_tasks), \
                 (SELECT COUNT(DISTINCT wave) FROM jobs), \
                 (SELECT COUNT(*) FROM (SELECT t.slurm_job_id FROM slurm_tasks t \
                  JOIN jobs j ON j.id = t.job_id GROUP BY t.slurm_job_id \
                  HAVING COUNT(DISTINCT j.wave) > 1))",
            )
            .fetch_one(c)
            .await
            .unwrap();
            (r.get(0), r.get(1), r.get(2))
        })
    });
    assert_eq!(
        (arrays, mixed),
        (waves, 0),
        "arrays {arrays}, waves {waves}"
    );
    let again = ok(
        pf(&conf, &["sweep", "collect", &cs, "--db", "slurm.db"], d),
        "collect",
    );
    assert!(
        !again.contains("submitted"),
        "a finished campaign submits nothing: {again}"
    );
}
