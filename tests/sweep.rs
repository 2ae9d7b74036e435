//! Campaigns end to end, with the real `pfrac` binary as child processes: expansion and job
//! identity, kill -9 and resume, two runners on one store, Ctrl-C, refusal of foreign files and of
//! edited campaigns, query output, the diagram as SVG and PNG, and consistent copies of a live
//! store.
//!
//! The binary is found beside this test executable's folder (`target/<profile>/pfrac`).
//! `cargo test` at the workspace root builds it first, because crates/cli has an integration test
//! of its own (Cargo builds a package's binaries for its integration tests). Jobs here are tiny
//! boxes with φ frozen, so their run time is predictable whatever the solver's crack numerics do;
//! statuses and counts are pinned, never the solver's numbers.
//!
//! This file holds what the topics share; the tests sit in sweep/, one file a topic.

use crate::common::{pfrac, sql, sql_write, text};
use pfrac_sweep::{expand, Campaign, JobKey};
use sqlx::sqlite::SqliteConnectOptions;
use sqlx::{ConnectOptions, Row};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod campaign;
mod cli;
mod query;
mod reclassify;
mod resume;
mod snapshot;
mod store_files;
mod upgrade;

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

pub(crate) fn spawn(args: &[&str], dir: &Path, log: &str) -> Child {
    Command::new(pfrac())
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(dir.join(format!("{log}.out"))).unwrap())
        .stderr(std::fs::File::create(dir.join(format!("{log}.err"))).unwrap())
        .spawn()
        .expect("spawn pfrac")
}

pub(crate) fn run(args: &[&str], dir: &Path) -> Output {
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
