//! Runs that stop and go on: kill -9 and resume, two runners on one store, Ctrl-C, how far a
//! running job has got, and forgetting a campaign started by mistake.

use super::*;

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
    let ckpt_dir = d.join("i.db.checkpoints");
    assert_eq!(ckpts(&ckpt_dir) as i64, interrupted);
    // Status says where each will go on from.
    let said = text(&run(&["sweep", "status", "--db", dbs], d).stdout);
    let lines: Vec<&str> = said
        .lines()
        .filter(|l| l.contains("interrupted: "))
        .collect();
    assert_eq!(lines.len() as i64, interrupted, "{said}");
    assert!(
        lines.iter().all(|l| l.contains("checkpoint at t ")),
        "{said}"
    );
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

#[test]
fn status_and_peek_read_a_running_jobs_checkpoint_by_its_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (db, mut child) = one_long_job_with_a_checkpoint(d, "far");
    let dbs = db.to_str().unwrap();
    // The file is renamed into place whole, so once it is there its head reads.
    let out = run(&["sweep", "status", "--db", dbs], d);
    // The job by a prefix of its key: peek classifies it from that checkpoint; tips, which
    // reads finished series, points there.
    let key: String = sql(&db, |c| {
        Box::pin(async move {
            sqlx::query("SELECT key FROM jobs")
                .fetch_one(c)
                .await
                .unwrap()
                .get(0)
        })
    });
    let peeked = run(&["peek", &key[..10], "--db", dbs], d);
    let tips = run(&["tips", &key[..10], "--db", dbs], d);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(peeked.status.success(), "{}", text(&peeked.stderr));
    assert!(
        text(&peeked.stdout).contains("peeked at t = "),
        "{}",
        text(&peeked.stdout)
    );
    assert_eq!(tips.status.code(), Some(2));
    assert!(
        text(&tips.stderr).contains("pfrac peek"),
        "{}",
        text(&tips.stderr)
    );
    let said = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let line = said
        .lines()
        .find(|l| l.contains("running:"))
        .unwrap_or_else(|| panic!("no running line: {said}"));
    let t: f64 = line
        .split("checkpoint at t ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no checkpoint time: {line}"));
    assert!(t > 0.0 && line.contains("of 1000000"), "{line}");
}

/// The checkpoints (`.pfck` files) in a folder.
fn ckpts(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .map(|r| {
            r.flatten()
                .filter(|e| e.path().extension().is_some_and(|x| x == "pfck"))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn forget_removes_a_campaign_without_results_and_refuses_one_with_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A campaign started by mistake: its one long job, with a checkpoint.
    let (db, mut child) = one_long_job_with_a_checkpoint(d, "oops");
    let dbs = db.to_str().unwrap();
    let ck = d.join("oops.db.checkpoints");
    let forget = || run(&["sweep", "forget", "oops", "--db", dbs], d);
    let out = forget();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("running in a live process"), "{err}");
    child.kill().unwrap();
    child.wait().unwrap();
    // The edited file is refused, and the refusal names the way out.
    let edited = tiny_campaign(d, "oops", 2, 10.0);
    let out = run(&["sweep", "run", edited.to_str().unwrap(), "--db", dbs], d);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("pfrac sweep forget oops"), "{err}");
    // Killed, its job is reclaimed, and the campaign goes with its checkpoint.
    let out = forget();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(ckpts(&ck), 0);
    assert_eq!(one(&db, "SELECT COUNT(*) FROM campaigns"), 0);
    assert_eq!(one(&db, "SELECT COUNT(*) FROM jobs"), 0);
    // Now the edited file runs under the same name.
    let out = run(&["sweep", "run", edited.to_str().unwrap(), "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 2);
    // A campaign with results is refused and keeps them.
    let out = forget();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("have results"), "{err}");
    assert_eq!(one(&db, "SELECT COUNT(*) FROM results"), 2);
}

/// A campaign `name` of one job that runs for ever, started with checkpoints every 0.3 s into
/// `name.db`; returns once its first checkpoint is there, with the running process.
fn one_long_job_with_a_checkpoint(d: &Path, name: &str) -> (PathBuf, Child) {
    let c = tiny_campaign(d, name, 1, 1e6);
    let db = d.join(format!("{name}.db"));
    let args = [
        "sweep",
        "run",
        c.to_str().unwrap(),
        "--db",
        db.to_str().unwrap(),
        "--checkpoint-minutes",
        "0.005",
    ];
    let child = spawn(&args, d, name);
    let ck = d.join(format!("{name}.db.checkpoints"));
    wait_until("a checkpoint", Duration::from_secs(60), || ckpts(&ck) == 1);
    (db, child)
}
