//! Campaigns end to end, with the real `pfrac` binary as child processes: expansion and job
//! identity, kill -9 and resume, two runners on one store, Ctrl-C, refusal of foreign files and of
//! edited campaigns, query output, and the diagram as SVG and PNG.
//!
//! The binary is found beside this test executable's folder (`target/<profile>/pfrac`).
//! `cargo test` at the workspace root builds it first, because crates/cli has an integration test
//! of its own (Cargo builds a package's binaries for its integration tests). Jobs here are tiny
//! boxes with φ frozen, so their run time is predictable whatever the solver's crack numerics do;
//! statuses and counts are pinned, never the solver's numbers.

use crate::common::{pfrac, sql, sql_write, text};
use pfrac_sweep::{expand, Campaign, JobKey};
use sqlx::sqlite::SqliteConnectOptions;
use sqlx::{ConnectOptions, Row};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A campaign of `seeds` jobs on a 16×8 ξ² box with φ frozen (about 0.2 ms per ξ/c_s of t_end).
fn tiny_campaign(dir: &Path, name: &str, seeds: usize, t_end: f64) -> PathBuf {
    let seeds: Vec<String> = (1..=seeds).map(|s| s.to_string()).collect();
    let text = format!(
        // SPEC §9's drag instead of the default mass floor: in a 16×8 box with φ frozen the
        // undamped broken seed rings for thousands of time units, and the floor's energy drifts
        // past the blow-up tolerance by t ≈ 2900 for two seeds in six (docs/validation.md).
        "name = \"{name}\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = {t_end}\nfreeze_phi = true\n\
         g_floor = 1e-4\ndrag_gamma = 20\n\
         [scene.observe]\ntip_every = 100\n[axes]\nseed = [{}]\n",
        seeds.join(", ")
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// `pfrac sweep run` of the campaign `c` to the end into the store `dir/<db>`, which it returns.
fn run_into(c: &Path, dir: &Path, db: &str) -> PathBuf {
    let db = dir.join(db);
    let out = run(
        &[
            "sweep",
            "run",
            c.to_str().unwrap(),
            "--db",
            db.to_str().unwrap(),
        ],
        dir,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    db
}

/// [`tiny_campaign`] run to the end into the store `dir/<name>.db`: (the campaign, the store).
fn tiny_store(dir: &Path, name: &str, seeds: usize, t_end: f64) -> (PathBuf, PathBuf) {
    let c = tiny_campaign(dir, name, seeds, t_end);
    let db = run_into(&c, dir, &format!("{name}.db"));
    (c, db)
}

fn spawn(args: &[&str], dir: &Path, log: &str) -> Child {
    Command::new(pfrac())
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(dir.join(format!("{log}.out"))).unwrap())
        .stderr(std::fs::File::create(dir.join(format!("{log}.err"))).unwrap())
        .spawn()
        .expect("spawn pfrac")
}

fn run(args: &[&str], dir: &Path) -> Output {
    Command::new(pfrac())
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run pfrac")
}

/// Job status counts.
fn statuses(db: &Path) -> BTreeMap<String, i64> {
    if !db.exists() {
        return BTreeMap::new();
    }
    sql(db, |c| {
        Box::pin(async move {
            sqlx::query("SELECT status, COUNT(*) FROM jobs GROUP BY status")
                .fetch_all(c)
                .await
                .map(|rows| {
                    rows.iter()
                        .map(|r| (r.get::<String, _>(0), r.get::<i64, _>(1)))
                        .collect()
                })
                .unwrap_or_default()
        })
    })
}

/// Finished results: job key → (finished_at, wall_seconds), and the total row count.
fn results(db: &Path) -> (BTreeMap<String, (String, f64)>, i64) {
    sql(db, |c| {
        Box::pin(async move {
            let rows = sqlx::query(
                "SELECT j.key, r.finished_at, r.wall_seconds FROM results r JOIN jobs j ON j.id = r.job_id",
            )
            .fetch_all(&mut *c)
            .await
            .unwrap();
            let n: i64 = sqlx::query("SELECT COUNT(*) FROM results")
                .fetch_one(&mut *c)
                .await
                .unwrap()
                .get(0);
            (
                rows.iter()
                    .map(|r| (r.get(0), (r.get(1), r.get(2))))
                    .collect(),
                n,
            )
        })
    })
}

fn one(db: &Path, q: &'static str) -> i64 {
    sql(db, move |c| {
        Box::pin(async move { sqlx::query(q).fetch_one(c).await.unwrap().get::<i64, _>(0) })
    })
}

/// Runs one statement on the store with a connection of its own.
fn exec(db: &Path, q: &'static str) {
    sql_write(db, move |c| {
        Box::pin(async move {
            sqlx::query(q).execute(&mut *c).await.unwrap();
        })
    });
}

fn finished(db: &Path) -> i64 {
    let s = statuses(db);
    s.get("completed").unwrap_or(&0) + s.get("diverged").unwrap_or(&0)
}

fn wait_until(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn expansion_keys_ignore_number_spelling_and_key_order() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("base.toml"),
        "t_end = 3e1\nlx = 20\nly = 10\nh = 0.5\n",
    )
    .unwrap();
    let a = Campaign::from_toml(
        "name = \"a\"\nscene = \"base.toml\"\n[axes]\nw_over_gamma0 = [1.5, 2.0, 2.5]\n\
         e_c = { from = 0.02, to = 0.1, count = 3 }\nmaterial = [\"neo-hookean\", \"saint-venant-kirchhoff\"]\n",
        &dir.path().join("a.toml"),
    )
    .unwrap();
    let b = Campaign::from_toml(
        "[axes]\nmaterial = [\"nh\", \"svk\"]\ne_c = [2e-2, 0.06, 0.10]\nw_over_gamma0 = [1.5, 2, 2.50]\n\
         [scene]\nh = 0.5\nly = 10.0\nlx = 20\nt_end = 30\n\nname = \"b\"\n",
        &dir.path().join("b.toml"),
    );
    // `name` after a table belongs to it: the file is refused, naming the key.
    let err = b.unwrap_err().to_string();
    assert!(err.contains("name"), "{err}");
    let b = Campaign::from_toml(
        "name = \"b\"\n[axes]\nmaterial = [\"nh\", \"svk\"]\ne_c = [2e-2, 0.06, 0.10]\n\
         w_over_gamma0 = [1.5, 2, 2.50]\n[scene]\nh = 0.5\nly = 10.0\nlx = 20\nt_end = 30\n",
        &dir.path().join("b.toml"),
    )
    .unwrap();
    let ka: std::collections::BTreeSet<JobKey> = expand(&a)
        .unwrap()
        .jobs
        .into_iter()
        .map(|j| j.key)
        .collect();
    let kb: std::collections::BTreeSet<JobKey> = expand(&b)
        .unwrap()
        .jobs
        .into_iter()
        .map(|j| j.key)
        .collect();
    assert_eq!(ka.len(), 18);
    assert_eq!(ka, kb);
    // Γ0/μξ stands in for e_c.
    let g = Campaign::from_toml(
        "name = \"g\"\nscene = \"base.toml\"\n[axes]\ngamma0_over_mu_xi = [0.5]\n",
        &dir.path().join("g.toml"),
    )
    .unwrap();
    let s = &expand(&g).unwrap().jobs[0].scene;
    assert!((s.gamma0() - 0.5).abs() < 1e-12);
}

#[test]
fn kill_9_twice_then_resume_loses_and_duplicates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = tiny_campaign(d, "kill", 8, 3000.0);
    let c = c.to_str().unwrap();
    let db = d.join("k.db");
    let dbs = db.to_str().unwrap();
    let args = ["--db", dbs, "--jobs", "2", "--threads-per-job", "1"];

    let mut child = spawn(&[&["sweep", "run", c][..], &args].concat(), d, "run1");
    wait_until("a first result", Duration::from_secs(120), || {
        finished(&db) >= 1
    });
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let (first, n1) = results(&db);
    assert_eq!(first.len() as i64, n1);
    assert!(n1 < 8, "the kill came too late to test anything");

    let mut child = spawn(&[&["sweep", "resume", c][..], &args].concat(), d, "run2");
    wait_until("two more results", Duration::from_secs(120), || {
        finished(&db) >= n1 + 2
    });
    child.kill().unwrap();
    child.wait().unwrap();
    let (second, n2) = results(&db);
    assert!(n2 < 8, "the second kill came too late to test anything");
    for (k, v) in &first {
        assert_eq!(
            second.get(k),
            Some(v),
            "result of {k} changed after the second run"
        );
    }

    let out = run(&[&["sweep", "resume", c][..], &args].concat(), d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("reclaimed"), "{err}");
    let (last, n3) = results(&db);
    assert_eq!(n3, 8);
    assert_eq!(last.len(), 8);
    for (k, v) in &second {
        assert_eq!(last.get(k), Some(v), "finished job {k} was run again");
    }
    let s = statuses(&db);
    assert_eq!(
        s.get("completed").unwrap_or(&0) + s.get("diverged").unwrap_or(&0),
        8,
        "{s:?}"
    );
    assert_eq!(one(&db, "SELECT COUNT(*) FROM tip_series"), 8);
    assert_eq!(
        one(&db, "SELECT COUNT(*) FROM jobs j LEFT JOIN results r ON r.job_id = j.id WHERE r.job_id IS NULL"),
        0
    );
    // Both kills hit running jobs, which ran again.
    assert!(one(&db, "SELECT SUM(attempts) FROM jobs") > 8);
    // And a run on a finished campaign runs nothing.
    let out = run(&["sweep", "run", c, "--db", dbs], d);
    assert!(out.status.success());
    assert!(
        text(&out.stderr).contains("0 started"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn two_runners_on_one_store_never_run_a_job_twice() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = tiny_campaign(d, "pair", 10, 800.0);
    let c = c.to_str().unwrap();
    let db = d.join("pair.db");
    let dbs = db.to_str().unwrap();
    let args = [
        "sweep",
        "run",
        c,
        "--db",
        dbs,
        "--jobs",
        "1",
        "--threads-per-job",
        "1",
    ];
    // Both start before the store exists: creating it is raced too.
    let mut a = spawn(&args, d, "a");
    let mut b = spawn(&args, d, "b");
    let sa = a.wait().unwrap();
    let sb = b.wait().unwrap();
    let ea = std::fs::read_to_string(d.join("a.err")).unwrap();
    let eb = std::fs::read_to_string(d.join("b.err")).unwrap();
    assert!(sa.success(), "{ea}");
    assert!(sb.success(), "{eb}");
    for e in [&ea, &eb] {
        assert!(!e.to_lowercase().contains("locked"), "{e}");
    }
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 10);
    assert_eq!(one(&db, "SELECT MAX(attempts) FROM jobs"), 1);
    assert_eq!(one(&db, "SELECT COUNT(*) FROM campaigns"), 1);
    let started = |e: &str| -> usize {
        e.lines()
            .find_map(|l| {
                l.split(" started here")
                    .next()
                    .filter(|_| l.contains(" started here"))
            })
            .and_then(|s| s.rsplit(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap()
    };
    assert_eq!(started(&ea) + started(&eb), 10, "{ea}\n{eb}");
}

/// `sweep run CAMPAIGN --db DB --jobs 2`, stopped with SIGINT (Ctrl-C) once two jobs run; it
/// must exit with 130.
fn interrupt_with_two_running(campaign: &str, db: &Path, d: &Path) {
    use nix::sys::signal::{kill, Signal};
    use nix::unistd::Pid;
    let dbs = db.to_str().unwrap();
    let mut child = spawn(
        &["sweep", "run", campaign, "--db", dbs, "--jobs", "2"],
        d,
        "int",
    );
    wait_until("two running jobs", Duration::from_secs(60), || {
        statuses(db).get("running").copied().unwrap_or(0) == 2
    });
    kill(Pid::from_raw(child.id() as i32), Signal::SIGINT).unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(130));
}

#[test]
fn ctrl_c_marks_running_jobs_interrupted_and_resume_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = tiny_campaign(d, "int", 6, 3000.0);
    let c = c.to_str().unwrap();
    let db = d.join("i.db");
    let dbs = db.to_str().unwrap();
    interrupt_with_two_running(c, &db, d);
    let s = statuses(&db);
    assert_eq!(s.get("running"), None, "{s:?}");
    let interrupted = s.get("interrupted").copied().unwrap_or(0);
    assert!(interrupted >= 1, "{s:?}");
    // Each interrupted job left a checkpoint to resume from.
    let ckpts = |dir: &Path| -> usize {
        std::fs::read_dir(dir)
            .map(|r| {
                r.flatten()
                    .filter(|e| e.path().extension().is_some_and(|x| x == "pfck"))
                    .count()
            })
            .unwrap_or(0)
    };
    let ckpt_dir = d.join("i.db.checkpoints");
    assert_eq!(ckpts(&ckpt_dir) as i64, interrupted);
    let out = run(&["sweep", "resume", c, "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(finished(&db), 6);
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 6);
    assert_eq!(ckpts(&ckpt_dir), 0, "finished jobs keep no checkpoint");
    // Resumed from their checkpoints, the interrupted jobs logged the same tip series as an
    // uninterrupted run of the same campaign.
    let fresh = d.join("fresh.db");
    let out = run(&["sweep", "run", c, "--db", fresh.to_str().unwrap()], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(tip_series(&db), tip_series(&fresh));
    let out = run(&["sweep", "status", "int", "--db", dbs], d);
    assert!(out.status.success());
    assert!(
        text(&out.stdout).contains("completed 6"),
        "{}",
        text(&out.stdout)
    );
}

/// Every job's tip series in a store, by job key.
fn tip_series(db: &Path) -> BTreeMap<String, String> {
    sql(db, |c| {
        Box::pin(async move {
            sqlx::query("SELECT j.key, t.csv FROM tip_series t JOIN jobs j ON j.id = t.job_id")
                .fetch_all(c)
                .await
                .unwrap()
                .iter()
                .map(|r| (r.get(0), r.get(1)))
                .collect()
        })
    })
}

/// The checkpoints (`.pfck` stems: job keys) in a store's checkpoint folder.
fn checkpoint_keys(db: &Path) -> std::collections::BTreeSet<String> {
    std::fs::read_dir(pfrac_sweep::checkpoint_dir(db))
        .map(|r| {
            r.flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "pfck"))
                .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// An interrupted job of a store written before a default changed keeps its checkpoint through
/// the upgrade that re-keys the job: the file is renamed to the new key, and the job resumes and
/// ends as an uninterrupted run does. The store is made old as in
/// `an_old_store_reads_its_old_defaults_and_resumes_with_the_keys_given`, for
/// `observe.stop_at_grip` (session 24): the campaign runs with the key at 0, is stopped with
/// SIGINT, and then the key is stripped from its scenes, its jobs keyed by the old build's hash
/// and its checkpoints named by those keys.
#[test]
fn an_upgrade_that_re_keys_an_interrupted_job_renames_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = tiny_campaign(d, "rk", 4, 3000.0);
    let plain = std::fs::read_to_string(&c).unwrap();
    let as_then = plain.replace("[scene.observe]\n", "[scene.observe]\nstop_at_grip = 0\n");
    std::fs::write(&c, &as_then).unwrap();
    let cs = c.to_str().unwrap();
    let db = d.join("rk.db");
    let dbs = db.to_str().unwrap();
    interrupt_with_two_running(cs, &db, d);
    let keys_now = checkpoint_keys(&db);
    assert!(!keys_now.is_empty(), "an interrupted job left a checkpoint");

    let old_of: BTreeMap<String, String> = sql_write(&db, |c| {
        Box::pin(async move {
            sqlx::query("DELETE FROM _sqlx_migrations WHERE version >= 6")
                .execute(&mut *c)
                .await
                .unwrap();
            let rows = sqlx::query("SELECT id, scene_json, solver_version, key FROM jobs")
                .fetch_all(&mut *c)
                .await
                .unwrap();
            let mut old_of = BTreeMap::new();
            for r in rows {
                let (id, json, version, key): (i64, String, String, String) =
                    (r.get(0), r.get(1), r.get(2), r.get(3));
                let old = json.replace("\"stop_at_grip\":0.0,", "");
                assert!(!old.contains("stop_at_grip"), "{old}");
                let old_key = JobKey::of_canonical(&old, &version).0;
                sqlx::query("UPDATE jobs SET scene_json = ?, key = ? WHERE id = ?")
                    .bind(&old)
                    .bind(&old_key)
                    .bind(id)
                    .execute(&mut *c)
                    .await
                    .unwrap();
                old_of.insert(key, old_key);
            }
            old_of
        })
    });
    let ck = pfrac_sweep::checkpoint_dir(&db);
    for k in &keys_now {
        std::fs::rename(
            ck.join(format!("{k}.pfck")),
            ck.join(format!("{}.pfck", old_of[k])),
        )
        .unwrap();
    }
    let old_keys: std::collections::BTreeSet<String> =
        keys_now.iter().map(|k| old_of[k].clone()).collect();
    assert!(
        old_keys.is_disjoint(&keys_now),
        "the old build's keys are other keys"
    );
    assert_eq!(checkpoint_keys(&db), old_keys);

    // Opening the store (here for its status) upgrades the scenes and renames the checkpoints.
    let out = run(&["sweep", "status", "rk", "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(checkpoint_keys(&db), keys_now);
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        !err.contains("starting from scratch"),
        "a checkpoint was refused: {err}"
    );
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 4);
    assert!(
        checkpoint_keys(&db).is_empty(),
        "finished jobs keep no checkpoint"
    );
    let fresh = run_into(&c, d, "fresh.db");
    assert_eq!(tip_series(&db), tip_series(&fresh));
}

#[test]
fn foreign_and_corrupt_files_are_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = tiny_campaign(d, "f", 2, 10.0);
    let c = c.to_str().unwrap();

    let garbage = d.join("garbage.db");
    std::fs::write(&garbage, "these are my notes, not a database\n".repeat(50)).unwrap();
    let foreign = d.join("foreign.db");
    tokio::runtime::Runtime::new().unwrap().block_on(async {
        let mut conn = SqliteConnectOptions::new()
            .filename(&foreign)
            .create_if_missing(true)
            .connect()
            .await
            .unwrap();
        sqlx::query("CREATE TABLE people (name TEXT)")
            .execute(&mut conn)
            .await
            .unwrap();
        sqlx::query("INSERT INTO people VALUES ('ada')")
            .execute(&mut conn)
            .await
            .unwrap();
    });
    // A real store, cut in half.
    let cut = d.join("cut.db");
    let out = run(&["sweep", "run", c, "--db", cut.to_str().unwrap()], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let bytes = std::fs::read(&cut).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();

    for (db, says) in [
        (&garbage, "not an SQLite database"),
        (&foreign, "another program"),
        (&cut, "damaged"),
    ] {
        let before = std::fs::read(db).unwrap();
        for args in [
            vec!["sweep", "run", c, "--db", db.to_str().unwrap()],
            vec!["sweep", "status", "--db", db.to_str().unwrap()],
            vec!["query", "--db", db.to_str().unwrap()],
        ] {
            let out = run(&args, d);
            let err = text(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
            assert!(
                err.contains(says) && err.contains("left as it is"),
                "{args:?}: {err}"
            );
        }
        assert_eq!(
            std::fs::read(db).unwrap(),
            before,
            "{} was modified",
            db.display()
        );
        let wal = PathBuf::from(format!("{}-wal", db.display()));
        assert!(!wal.exists() || db == &cut, "{} was created", wal.display());
    }
}

#[test]
fn campaign_file_errors_are_named_and_create_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        ("syntax", "name = \"x\"\n[axes\nseed = [1]\n", "line 2"),
        (
            "unknown",
            "name = \"x\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\n[axes]\nw_over_gamma00 = [1.5]\n",
            "w_over_gamma00",
        ),
        (
            "range",
            "name = \"x\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\n[axes]\ne_c = [0.1, 2.0]\n",
            "e_c",
        ),
        (
            "scene",
            "name = \"x\"\nscene = \"missing.toml\"\n",
            "missing.toml",
        ),
    ];
    for (name, body, says) in cases {
        let f = d.join(format!("{name}.toml"));
        std::fs::write(&f, body).unwrap();
        let db = d.join(format!("{name}.db"));
        let out = run(
            &[
                "sweep",
                "run",
                f.to_str().unwrap(),
                "--db",
                db.to_str().unwrap(),
            ],
            d,
        );
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(says), "{name}: {err}");
        assert!(
            !db.exists(),
            "{name}: a store was created for a bad campaign"
        );
    }
}

#[test]
fn a_store_from_a_newer_pfrac_is_refused_and_left_alone() {
    // A later build adds a migration; this one must not write to what it cannot read the rules
    // of. The same refusal keeps a pfrac from before migration 0004 (scenes without `grips`)
    // away from an upgraded store.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (c, db) = tiny_store(d, "n", 1, 10.0);
    let (cs, dbs) = (c.to_str().unwrap(), db.to_str().unwrap());
    sql_write(&db, |c| {
        Box::pin(async move {
            sqlx::query(
                "INSERT INTO _sqlx_migrations (version, description, success, checksum, execution_time) \
                 VALUES (99, 'from a later pfrac', 1, x'00', 0)",
            )
            .execute(&mut *c)
            .await
            .unwrap();
            // Into the main file now, so that what follows can be compared byte for byte.
            sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
                .execute(&mut *c)
                .await
                .unwrap();
        })
    });
    let before = std::fs::read(&db).unwrap();
    for args in [
        vec!["sweep", "resume", cs, "--db", dbs],
        vec!["sweep", "status", "--db", dbs],
    ] {
        let out = run(&args, d);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("newer pfrac") && err.contains("migration 99"),
            "{args:?}: {err}"
        );
    }
    assert!(
        std::fs::read(&db).unwrap() == before,
        "the store was modified"
    );
}

/// Four `sweep status` on one store started at once; each must succeed (logs `tag-k.err`).
fn four_statuses_at_once(d: &Path, dbs: &str, tag: &str) {
    let children: Vec<Child> = (0..4)
        .map(|k| spawn(&["sweep", "status", "--db", dbs], d, &format!("{tag}-{k}")))
        .collect();
    for (k, mut ch) in children.into_iter().enumerate() {
        let ok = ch.wait().unwrap().success();
        let err = std::fs::read_to_string(d.join(format!("{tag}-{k}.err"))).unwrap();
        assert!(ok, "{tag}, process {k}: {err}");
    }
}

#[test]
fn processes_opening_a_store_that_needs_a_migration_at_once_all_succeed() {
    // The first open by a new build applies its migrations. Before session 20 two processes doing
    // that at once raced (7 of 24 `sweep status` failed on a UNIQUE constraint of
    // _sqlx_migrations, four at a time on a store from before migration 0005); each loser now
    // finds the winner's migration applied and goes on.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, db) = tiny_store(d, "race", 1, 10.0);
    let dbs = db.to_str().unwrap();
    for round in 0..6 {
        // A store from before migration 0005 (its scenes already hold the key: nothing to upgrade).
        exec(&db, "DELETE FROM _sqlx_migrations WHERE version >= 5");
        four_statuses_at_once(d, dbs, &format!("s{round}"));
        assert_eq!(
            one(
                &db,
                "SELECT COUNT(*) FROM _sqlx_migrations WHERE version = 5"
            ),
            1
        );
    }
}

/// The journal mode the store's header records: bytes 18–19 are 2 in WAL mode, 1 otherwise.
fn in_wal(db: &Path) -> bool {
    let head = std::fs::read(db).unwrap();
    head[18] == 2 && head[19] == 2
}

#[test]
fn a_store_in_rollback_journal_mode_is_put_into_wal_by_processes_opening_it_at_once() {
    // Switching a file into WAL takes an exclusive lock that SQLite's busy timeout does not wait
    // for: before session 23 every open asked for it, and a process that did so while another held
    // the store open failed with "database is locked" (two runners on a new store, in CI). New
    // stores are made in WAL before they are linked into place; one that is not (copied back
    // from a rollback-journal backup, say) is switched by whichever opener gets the lock, and the
    // others wait for it.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, db) = tiny_store(d, "jm", 1, 10.0);
    assert!(in_wal(&db), "a new store is made in WAL mode");
    let dbs = db.to_str().unwrap();
    for round in 0..4 {
        exec(&db, "PRAGMA journal_mode = DELETE");
        assert!(!in_wal(&db), "round {round}: the store was left in WAL");
        four_statuses_at_once(d, dbs, &format!("j{round}"));
        assert!(in_wal(&db), "round {round}: nobody put the store into WAL");
    }
}

#[test]
fn edited_campaign_is_refused_but_an_extended_axis_adds_points() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (c, db) = tiny_store(d, "ed", 2, 20.0);
    let (cs, dbs) = (c.to_str().unwrap(), db.to_str().unwrap());
    let original = std::fs::read_to_string(&c).unwrap();

    std::fs::write(&c, original.replace("t_end = 20", "t_end = 25")).unwrap();
    let out = run(&["sweep", "run", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("t_end") && err.contains("20") && err.contains("25"),
        "{err}"
    );
    assert_eq!(one(&db, "SELECT COUNT(*) FROM jobs"), 2);

    std::fs::write(&c, original.replace("seed = [1, 2]", "seed = [1, 2, 3]")).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("extended by 1"), "{err}");
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 3);
    assert_eq!(one(&db, "SELECT MAX(attempts) FROM jobs"), 1);

    // Resuming a campaign the store does not hold says so.
    let other = tiny_campaign(d, "other", 1, 10.0);
    let out = run(
        &["sweep", "resume", other.to_str().unwrap(), "--db", dbs],
        d,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("no campaign `other`"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn an_old_store_reads_its_old_defaults_and_resumes_with_the_keys_given() {
    // Before session 18 the canonical scene left `grips` out at its then default, sliding (the
    // default is clamped now), before session 20 it had no `observe.stop_after_split` (runs went
    // on after a split: 0; the default is 20 now) and before session 24 no `observe.stop_at_grip`
    // (runs went on past a crack at a grip: 0; the default is 1 now), and before session 25 an
    // SVK scene had no `svk_j_barrier` (the bare law: 0; the default is 0.6 now). Make such a
    // store: run a sliding SVK campaign, then strip the four keys from its stored scenes and give
    // the jobs the keys the old build hashed.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = tiny_campaign(d, "old", 2, 10.0);
    let cs = c.to_str().unwrap();
    let plain = std::fs::read_to_string(&c).unwrap().replace(
        "[scene]\n",
        "[scene]\nmaterial = \"saint-venant-kirchhoff\"\n",
    );
    let sliding = plain.replace("[scene]\n", "[scene]\ngrips = \"sliding\"\n");
    let as_then = sliding
        .replace("[scene]\n", "[scene]\nsvk_j_barrier = 0\n")
        .replace(
            "[scene.observe]\n",
            "[scene.observe]\nstop_after_split = 0\nstop_at_grip = 0\n",
        );
    std::fs::write(&c, &sliding).unwrap();
    let db = run_into(&c, d, "old.db");
    let dbs = db.to_str().unwrap();
    std::fs::write(&c, &as_then).unwrap();
    let keys_then: Vec<String> = expand(&Campaign::from_file(&c).unwrap())
        .unwrap()
        .jobs
        .iter()
        .map(|j| j.key.0.clone())
        .collect();
    sql_write(&db, |c| {
        Box::pin(async move {
            let rows = sqlx::query("SELECT id, scene_json, solver_version FROM jobs")
                .fetch_all(&mut *c)
                .await
                .unwrap();
            // A store of then had migrations 1–3 only, and so no request to upgrade.
            sqlx::query("DELETE FROM _sqlx_migrations WHERE version >= 4")
                .execute(&mut *c)
                .await
                .unwrap();
            for r in rows {
                let (id, json, version): (i64, String, String) = (r.get(0), r.get(1), r.get(2));
                let old = json
                    .replace("\"grips\":\"sliding\",", "")
                    .replace("\"stop_after_split\":20.0,", "")
                    .replace("\"stop_at_grip\":1.0,", "")
                    .replace("\"svk_j_barrier\":0.6,", "");
                assert!(!old.contains("svk_j_barrier"), "{old}");
                assert!(!old.contains("grips"), "{old}");
                assert!(!old.contains("stop_after_split"), "{old}");
                assert!(!old.contains("stop_at_grip"), "{old}");
                sqlx::query("UPDATE jobs SET scene_json = ?, key = ? WHERE id = ?")
                    .bind(&old)
                    .bind(JobKey::of_canonical(&old, &version).0)
                    .bind(id)
                    .execute(&mut *c)
                    .await
                    .unwrap();
            }
        })
    });

    // The file as it was written then (neither key) now means clamped grips and stopping after
    // a split: refused, with both cures.
    std::fs::write(&c, &plain).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("add grips = \"sliding\""), "{err}");
    assert!(
        err.contains("add stop_after_split = 0 under the scene's [observe]"),
        "{err}"
    );
    assert!(
        err.contains("add stop_at_grip = 0 under the scene's [observe]"),
        "{err}"
    );
    assert!(
        err.contains("add svk_j_barrier = 0 to the file's scene"),
        "{err}"
    );
    // Opening the store upgraded its scenes and keys to what the explicit keys expand to, once.
    assert_eq!(
        one(
            &db,
            "SELECT COUNT(*) FROM meta WHERE key = 'upgrade_scenes'"
        ),
        0
    );
    assert_eq!(
        one(
            &db,
            "SELECT COUNT(*) FROM jobs WHERE scene_json LIKE '%\"grips\":\"sliding\"%' \
             AND scene_json LIKE '%\"stop_after_split\":0.0%' \
             AND scene_json LIKE '%\"stop_at_grip\":0.0%' \
             AND scene_json LIKE '%\"svk_j_barrier\":0.0%'"
        ),
        2
    );
    let mut stored: Vec<String> = sql(&db, |c| {
        Box::pin(async move {
            sqlx::query("SELECT key FROM jobs")
                .fetch_all(&mut *c)
                .await
                .unwrap()
                .iter()
                .map(|r| r.get::<String, _>(0))
                .collect()
        })
    });
    let mut want = keys_then.clone();
    stored.sort();
    want.sort();
    assert_eq!(stored, want);

    // With grips given but not the stop, only the stop's cure is asked for.
    std::fs::write(&c, &sliding).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(!err.contains("add grips"), "{err}");
    assert!(err.contains("add stop_after_split = 0"), "{err}");

    // With both keys given, the campaign resumes: nothing added, nothing run again.
    std::fs::write(&c, &as_then).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(one(&db, "SELECT COUNT(*) FROM jobs"), 2);
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 2);
    assert_eq!(one(&db, "SELECT MAX(attempts) FROM jobs"), 1);
}

/// The campaign that made tests/fixtures/store-0.1.0.sql, as written then.
const THEN: &str = "name = \"then\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 5\nfreeze_phi = true\n\
                    g_floor = 1e-4\ndrag_gamma = 20\n[scene.observe]\ntip_every = 100\n[axes]\n\
                    material = [\"nh\", \"svk\"]\n";

#[test]
fn a_store_written_by_pfrac_0_1_0_opens_upgrades_and_resumes() {
    // A real store of pfrac 0.1.0: its migrations 0004-0007 were applied from their old texts
    // (sqlx refuses a store whose applied checksum differs from the text's, unless the store
    // brings them to the reworded texts' first), and its neo-Hookean scene has no `quadrature`,
    // which meant the Gauss points then and means the expanded quadrature now.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = d.join("then.db");
    let dump = include_str!("fixtures/store-0.1.0.sql");
    let path = db.clone();
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
        .block_on(async move {
            let mut c = SqliteConnectOptions::new()
                .filename(&path)
                .create_if_missing(true)
                .connect()
                .await
                .unwrap();
            sqlx::raw_sql(dump).execute(&mut c).await.unwrap();
        });
    assert_eq!(one(&db, "SELECT MAX(version) FROM _sqlx_migrations"), 7);
    let c = d.join("then.toml");
    let (cs, dbs) = (c.to_str().unwrap(), db.to_str().unwrap());

    // The file as it was written then now means the expanded quadrature for the NH job: refused,
    // with the cure, the version and the one job it concerns.
    std::fs::write(&c, THEN).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("add quadrature = \"gauss\" to the file's scene"), "{err}");
    assert!(err.contains("before pfrac 0.2.0"), "{err}");
    assert!(err.contains("1 of its 2 stored jobs"), "{err}");
    assert!(!err.contains("add svk_j_barrier"), "{err}");
    // Opened: the reworded migrations were accepted, the new one applied, and the NH scene
    // holds what it meant.
    assert_eq!(one(&db, "SELECT MAX(version) FROM _sqlx_migrations"), 9);
    assert_eq!(
        one(&db, "SELECT COUNT(*) FROM meta WHERE key = 'upgrade_scenes'"),
        0
    );
    assert_eq!(
        one(
            &db,
            "SELECT COUNT(*) FROM jobs WHERE material = 'neo-hookean' \
             AND scene_json LIKE '%\"quadrature\":\"gauss\"%'"
        ),
        1
    );
    assert_eq!(
        one(&db, "SELECT COUNT(*) FROM jobs WHERE scene_json LIKE '%quadrature%'"),
        1
    );

    // With the key given, the campaign resumes: nothing added, nothing run again; the solver
    // version is noted once and then stored.
    let gauss = THEN.replace("[scene]\n", "[scene]\nquadrature = \"gauss\"\n");
    std::fs::write(&c, &gauss).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("solver version 0.1.0 → 0.2.0"), "{err}");
    assert_eq!(one(&db, "SELECT COUNT(*) FROM jobs"), 2);
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 2);
    assert_eq!(one(&db, "SELECT MAX(attempts) FROM jobs"), 1);
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("solver version"), "{err}");

    // An extended axis runs its new point with this build's defaults beside the old results.
    let more = gauss.replace("[\"nh\", \"svk\"]", "[\"nh\", \"svk\", \"linear\"]");
    std::fs::write(&c, &more).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 3);
}

fn two_material_campaign(d: &Path) -> PathBuf {
    let p = d.join("dia.toml");
    std::fs::write(
        &p,
        "name = \"dia\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 5\nfreeze_phi = true\n\
         [axes]\nmaterial = [\"nh\", \"svk\"]\nw_over_gamma0 = [1.5, 2.5]\ne_c = [0.05, 0.1]\n",
    )
    .unwrap();
    p
}

#[test]
fn query_gives_one_object_per_job_keyed_by_scene_and_result_fields() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = two_material_campaign(d);
    let db = run_into(&c, d, "q.db");
    let dbs = db.to_str().unwrap();
    let out = run(
        &[
            "query",
            "--db",
            dbs,
            "--campaign",
            "dia",
            "--format",
            "json",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 8);
    for r in rows {
        for k in [
            "w_over_gamma0",
            "e_c",
            "gamma0_over_mu_xi",
            "material",
            "h",
            "lx",
            "observe.tip_every",
            "status",
            "steps",
            "wall_seconds",
            "outcome",
            "job",
            "job_status",
        ] {
            assert!(r.get(k).is_some(), "no `{k}` in {r}");
        }
    }
    let out = run(
        &[
            "query",
            "--db",
            dbs,
            "--where",
            "material=svk",
            "--where",
            "w_over_gamma0>2",
            "--format",
            "csv",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = text(&out.stdout);
    assert_eq!(csv.lines().count(), 1 + 2, "{csv}");
    assert!(csv.lines().next().unwrap().contains("w_over_gamma0"));
    let out = run(&["query", "--db", dbs, "--where", "nonsense=1"], d);
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["query", "--db", dbs], d);
    assert_eq!(text(&out.stdout).lines().count(), 9);
}

#[test]
fn diagram_writes_valid_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = two_material_campaign(d);
    let db = run_into(&c, d, "dia.db");
    let dbs = db.to_str().unwrap();
    let svg = d.join("dia.svg");
    let png = d.join("dia.png");
    for f in [&svg, &png] {
        let out = run(
            &[
                "diagram",
                "--db",
                dbs,
                "--campaign",
                "dia",
                "--out",
                f.to_str().unwrap(),
            ],
            d,
        );
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(
        s.starts_with("<svg") && s.trim_end().ends_with("</svg>"),
        "{}",
        &s[..80]
    );
    assert!(
        s.contains("W/Γ₀") && s.contains("saint-venant-kirchhoff") && s.contains("neo-hookean")
    );
    let img = image::open(&png).unwrap().to_rgb8();
    // Two panels of 520 px, a legend strip under them.
    assert_eq!(img.width(), 1040);
    assert!(img.height() >= 480, "{:?}", img.dimensions());
    let white = img.pixels().filter(|p| p.0 == [255, 255, 255]).count();
    let total = (img.width() * img.height()) as usize;
    assert!(white < total * 99 / 100, "the PNG is blank");
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(
        colours.len() > 20,
        "only {} colours: no text or markers",
        colours.len()
    );
    let out = run(
        &[
            "diagram",
            "--db",
            dbs,
            "--campaign",
            "dia",
            "--out",
            "x.pdf",
        ],
        d,
    );
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn wavelength_and_tips_read_a_real_store() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = two_material_campaign(d);
    let db = run_into(&c, d, "w.db");
    let dbs = db.to_str().unwrap();
    // Frozen φ: nothing oscillates, so the figure is drawn with no points and says so.
    let png = d.join("w.png");
    let out = run(
        &[
            "wavelength",
            "--db",
            dbs,
            "--campaign",
            "dia",
            "--out",
            png.to_str().unwrap(),
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("0 oscillating runs, 8 jobs left out"), "{err}");
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.width(), 3 * 460, "three panels");
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(
        colours.len() > 20,
        "no axes or text: {} colours",
        colours.len()
    );
    // One job's tip series, by a prefix of its key: the CSV as stored, and its trace picture.
    let rows: serde_json::Value = serde_json::from_str(&text(
        &run(&["query", "--db", dbs, "--format", "json"], d).stdout,
    ))
    .unwrap();
    let key = rows[0]["job"].as_str().unwrap().to_string();
    let (csv, trace) = (d.join("t.csv"), d.join("t.png"));
    let out = run(
        &[
            "tips",
            &key[..10],
            "--db",
            dbs,
            "--csv",
            csv.to_str().unwrap(),
            "--png",
            trace.to_str().unwrap(),
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let body = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        body.lines().next(),
        Some(pfrac_solver::observers::observe::TipSample::CSV_HEADER)
    );
    let tips = pfrac_solver::output::parse_tip_csv(&body).unwrap();
    assert!(tips.len() > 2, "{} samples", tips.len());
    assert_eq!(
        pfrac_solver::output::tip_csv(&tips),
        body,
        "reads back bit for bit"
    );
    assert_eq!(image::open(&trace).unwrap().width(), 900);
    // Without --csv or --png the CSV goes to stdout; an unknown or ambiguous key is bad input.
    let out = run(&["tips", &key, "--db", dbs], d);
    assert_eq!(text(&out.stdout), body);
    assert_eq!(run(&["tips", "zz", "--db", dbs], d).status.code(), Some(2));
    assert_eq!(run(&["tips", "", "--db", dbs], d).status.code(), Some(2));
}

#[test]
fn tips_reads_a_run_directory_even_halfway_through_a_line() {
    // `pfrac tips DIR` is how one looks at a `pfrac run` still going: its tip.csv as far as it
    // has been written, whose last line may be half-written.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), "lx = 20\nly = 10\nt_end = 5\n").unwrap();
    let out = run(&["run", "s.toml", "--out", "r", "--threads", "1"], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let whole = std::fs::read_to_string(d.join("r/tip.csv")).unwrap();
    assert!(whole.lines().count() > 3, "{whole}");
    let mut live = whole.clone();
    live.push_str("5.01,20.3,0.0");
    std::fs::write(d.join("r/tip.csv"), &live).unwrap();
    let out = run(&["tips", "r", "--png", "t.png", "--csv", "-"], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(text(&out.stdout), whole, "the whole lines, and only those");
    assert_eq!(image::open(d.join("t.png")).unwrap().width(), 900);
    // A file is read as a tip.csv too; a path that is neither file nor directory is a job key.
    let out = run(&["tips", "r/tip.csv"], d);
    assert_eq!(text(&out.stdout), whole);
    assert_eq!(run(&["tips", "r/none.csv"], d).status.code(), Some(2));
    // --analyse: the trace analysis of what was read, one JSON line, the CSV not repeated.
    let out = run(&["tips", "r", "--analyse"], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let a: serde_json::Value = serde_json::from_str(text(&out.stdout).trim()).unwrap();
    for k in [
        "v_steady",
        "amplitude",
        "wavelength",
        "periods",
        "distance",
        "window_start",
    ] {
        assert!(a.get(k).is_some(), "{k} missing from {a}");
    }
    // --after-x keeps the header and the rows past X, for every output.
    let xs: Vec<f64> = whole
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    let mid = (xs[0] + xs[xs.len() - 1]) / 2.0;
    let out = run(&["tips", "r", "--after-x", &mid.to_string()], d);
    let kept = text(&out.stdout);
    let want: Vec<&str> = whole
        .lines()
        .take(1)
        .chain(
            whole
                .lines()
                .skip(1)
                .filter(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap() > mid),
        )
        .collect();
    assert_eq!(kept.lines().collect::<Vec<_>>(), want);
    assert!(
        want.len() > 1 && want.len() < whole.lines().count(),
        "X = {mid} splits nothing"
    );
}

/// The scale figures of the README: expanding, registering and resuming 10,000 jobs, and the
/// store's cost per job (claim + finish). Timing, not a check: run it on purpose with
/// `cargo test --release -- --ignored --nocapture campaign_of_10000_jobs`.
#[test]
#[ignore]
fn campaign_of_10000_jobs_expands_registers_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = d.join("big.toml");
    std::fs::write(
        &c,
        "name = \"big\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 1\nfreeze_phi = true\n[axes]\n\
         material = [\"nh\", \"svk\"]\ne_c = { from = 0.005, to = 0.2, count = 20 }\n\
         w_over_gamma0 = { from = 1.0, to = 6.0, count = 25 }\nseed = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n",
    )
    .unwrap();
    let t = Instant::now();
    let campaign = Campaign::from_file(&c).unwrap();
    let e = expand(&campaign).unwrap();
    let t_expand = t.elapsed();
    assert_eq!(e.jobs.len(), 10_000);
    let db = d.join("big.db");
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (t_register, t_reregister, t_cycle) = rt.block_on(async {
        let store = pfrac_sweep::Store::open(&db).await.unwrap();
        let t = Instant::now();
        let reg = store.register(&campaign, &e.jobs, false).await.unwrap();
        let t_register = t.elapsed();
        let t = Instant::now();
        let again = store.register(&campaign, &e.jobs, true).await.unwrap();
        let t_reregister = t.elapsed();
        assert_eq!(again.added, 0);
        // Claim and finish 1000 jobs with a canned result: the store's cost per job.
        let me = pfrac_sweep::Owner::this_process();
        let scene = &e.jobs[0].scene;
        let out = pfrac_solver::run(scene, Default::default(), Vec::new()).unwrap();
        let csv = pfrac_solver::output::tip_csv(&out.tips);
        let t = Instant::now();
        for _ in 0..1000 {
            let j = store.claim(reg.campaign_id, &me, 3).await.unwrap().unwrap();
            let how = pfrac_sweep::store::Finish::Result {
                result: &out.result,
                tips_csv: &csv,
                threads: 1,
            };
            assert!(store.finish(j.id, &me, how).await.unwrap());
        }
        let t_cycle = t.elapsed() / 1000;
        store.close().await;
        (t_register, t_reregister, t_cycle)
    });
    // Resume through the CLI with nothing left to run but the other 9000: stop it at once.
    let t = Instant::now();
    let out = run(&["sweep", "status", "big", "--db", db.to_str().unwrap()], d);
    let t_status = t.elapsed();
    assert!(out.status.success());
    eprintln!(
        "10,000 jobs: parse + expand + validate + hash {:.3} s; register (insert) {:.3} s; \
         register again (resume check) {:.3} s; claim + finish {:.2} ms per job; \
         `pfrac sweep status` {:.3} s",
        t_expand.as_secs_f64(),
        t_register.as_secs_f64(),
        t_reregister.as_secs_f64(),
        t_cycle.as_secs_f64() * 1e3,
        t_status.as_secs_f64()
    );
}

#[test]
fn convergence_study_writes_its_report_and_ladder_campaigns() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = d.join("conv.toml");
    std::fs::write(&scene, "lx = 16\nly = 8\nh = 0.5\nt_end = 4\n").unwrap();
    let out = run(
        &[
            "study",
            "convergence",
            scene.to_str().unwrap(),
            "--out",
            "rep",
            "--ladder",
            "h=0.5,0.35",
            "--ladder",
            "box=1,1.5",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(d.join("rep/report.md")).unwrap();
    assert!(
        md.contains("### Ladder `h`") && md.contains("### Ladder `box`"),
        "{md}"
    );
    assert!(md.contains("Fitted orders"), "{md}");
    let csv = std::fs::read_to_string(d.join("rep/report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    assert!(image::open(d.join("rep/work_precision.png")).is_ok());
    // Each ladder is a campaign that expands to its rungs; the box ladder moves lx, ly and t_end
    // together.
    for (key, n) in [("h", 2), ("box", 2)] {
        let c = Campaign::from_file(&d.join(format!("rep/ladder-{key}.toml"))).unwrap();
        let jobs = expand(&c).unwrap().jobs;
        assert_eq!(jobs.len(), n, "ladder {key}");
        if key == "box" {
            let big = jobs.iter().map(|j| j.scene.ly).fold(0.0, f64::max);
            assert_eq!(big, 12.0);
            let t = jobs.iter().map(|j| j.scene.t_end).fold(0.0, f64::max);
            assert_eq!(t, 6.0);
        }
    }
}

#[test]
fn diagram_marks_points_whose_class_changes_with_resolution() {
    // The same physical point at two time-step factors: 0.3 runs, 1.0 (the bare wave limit, which
    // a running crack exceeds) diverges.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = d.join("mc.toml");
    std::fs::write(
        &c,
        "name = \"mc\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 30\nw_over_gamma0 = 3.0\n\
         [axes]\ndt_factor = [0.3, 1.0]\nw_over_gamma0 = [2.0, 3.0]\n",
    )
    .unwrap();
    let db = run_into(&c, d, "mc.db");
    let dbs = db.to_str().unwrap();
    let svg = d.join("mc.svg");
    let out = run(
        &[
            "diagram",
            "--db",
            dbs,
            "--campaign",
            "mc",
            "--out",
            svg.to_str().unwrap(),
            "--mark-changes",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    let changed: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("class changed"))
        .collect();
    assert!(
        changed
            .iter()
            .any(|l| l.contains("diverged at h=0.5 dt_factor=1")),
        "{err}"
    );
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(s.contains("ringed: class changed"), "no ring caption");
    assert!(
        s.contains(&format!("{} ringed", changed.len())),
        "caption count differs from the listed changes: {err}"
    );
}

#[test]
fn run_help_lists_every_scene_key() {
    // `pfrac run --help` is where a physicist learns the scene file: every key of a scene must be
    // in it (nested tables by their keys).
    let out = Command::new(pfrac())
        .args(["run", "--help"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let help = text(&out.stdout);
    let v = serde_json::to_value(pfrac_solver::Scene::default()).unwrap();
    let mut missing = vec![];
    for (k, x) in v.as_object().unwrap() {
        let keys: Vec<String> = match x.as_object() {
            Some(t) => t.keys().cloned().collect(),
            None => vec![k.clone()],
        };
        for key in keys {
            if key != "schema_version" && !help.contains(&key) {
                missing.push(key);
            }
        }
    }
    assert!(missing.is_empty(), "not in `pfrac run --help`: {missing:?}");
}

/// Writes `csv` as the stored tip series of job `key` (the test stands in for a run whose trace
/// a changed classifier would read differently).
fn plant_tip_series(db: &Path, key: &str, csv: &str) {
    let (key, csv) = (key.to_string(), csv.to_string());
    let n = sql_write(db, move |c| {
        Box::pin(async move {
            sqlx::query(
                "UPDATE tip_series SET csv = ? WHERE job_id = (SELECT id FROM jobs WHERE key = ?)",
            )
            .bind(csv)
            .bind(key)
            .execute(c)
            .await
            .unwrap()
            .rows_affected()
        })
    });
    assert_eq!(n, 1);
}

#[test]
fn reclassify_reproduces_a_store_and_follows_its_tip_series_and_thresholds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = two_material_campaign(d);
    let db = run_into(&c, d, "r.db");
    let dbs = db.to_str().unwrap();
    let query = || -> Vec<serde_json::Value> {
        let out = run(&["query", "--db", dbs, "--format", "json"], d);
        serde_json::from_slice::<serde_json::Value>(&out.stdout)
            .unwrap()
            .as_array()
            .unwrap()
            .clone()
    };
    let stored = query();
    // The same classifier on the stored series gives what the runs gave: nothing changes, bit
    // for bit (the tip series is stored at full precision).
    let out = run(&["sweep", "reclassify", "dia", "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("dia: 8 finished jobs classified again, 0 changed"),
        "{}",
        text(&out.stdout)
    );
    assert_eq!(query(), stored);
    // A job whose stored series oscillates (λ = 25 ξ, A = 2 ξ, at 0.9 c_s) is oscillatory after
    // reclassification, in the columns the diagram reads and in result_json; a dry run first
    // writes nothing.
    let key = stored[0]["job"].as_str().unwrap().to_string();
    let tips: Vec<pfrac_solver::observers::observe::TipSample> = (0..=300)
        .map(|k| {
            let t = k as f64;
            let x = 20.0 + 0.9 * t;
            pfrac_solver::observers::observe::TipSample {
                t,
                x_tip: x,
                y_tip: 2.0 * (2.0 * std::f64::consts::PI * x / 25.0).sin(),
                v: 0.9,
                ..Default::default()
            }
        })
        .collect();
    plant_tip_series(&db, &key, &pfrac_solver::output::tip_csv(&tips));
    let out = run(&["sweep", "reclassify", "dia", "--db", dbs, "--dry-run"], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let said = text(&out.stdout);
    assert!(
        said.contains(&key[..12]) && said.contains("→ oscillatory") && said.contains("1 changed"),
        "{said}"
    );
    assert_eq!(query(), stored, "a dry run writes nothing");
    let out = run(
        &["sweep", "reclassify", c.to_str().unwrap(), "--db", dbs],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let now = query();
    let row = now.iter().find(|r| r["job"] == key.as_str()).unwrap();
    assert_eq!(row["outcome"], "oscillatory");
    let l = row["wavelength"].as_f64().unwrap();
    assert!((l - 25.0).abs() < 1.5, "λ = {l}");
    let col: (String, f64) = {
        let key = key.clone();
        sql(&db, move |c| {
            Box::pin(async move {
                let r = sqlx::query(
                    "SELECT r.outcome, r.wavelength FROM results r JOIN jobs j ON j.id = r.job_id WHERE j.key = ?",
                )
                .bind(key)
                .fetch_one(c)
                .await
                .unwrap();
                (r.get(0), r.get(1))
            })
        })
    };
    assert_eq!(col, ("oscillatory".to_string(), l));
    let others = |rows: &[serde_json::Value]| -> Vec<serde_json::Value> {
        rows.iter()
            .filter(|r| r["job"] != key.as_str())
            .cloned()
            .collect()
    };
    assert_eq!(
        others(&now),
        others(&stored),
        "the other jobs are untouched"
    );
    // Another threshold reaches every job and is stored with the result; a threshold the store
    // cannot honour, or a key that is not the classifier's, is refused before anything is read.
    let out = run(
        &[
            "sweep",
            "reclassify",
            "dia",
            "--db",
            dbs,
            "--set",
            "classify.amp_threshold=3",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let row = query()
        .into_iter()
        .find(|r| r["job"] == key.as_str())
        .unwrap();
    assert_eq!(row["classify"]["amp_threshold"], 3.0);
    assert_eq!(row["outcome"], "straight", "A = 2 < 3");
    for bad in [
        "classify.min_branch_length=9",
        "classify.no_such_key=1",
        "amp_threshold=1",
        "classify.window_fraction=2",
    ] {
        let out = run(
            &["sweep", "reclassify", "dia", "--db", dbs, "--set", bad],
            d,
        );
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", text(&out.stderr));
    }
    assert_eq!(
        run(&["sweep", "reclassify", "nope", "--db", dbs], d)
            .status
            .code(),
        Some(2)
    );
}
