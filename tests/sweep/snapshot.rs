//! `sweep snapshot`: a consistent copy of a store that a real `sweep run` is writing, which opens,
//! passes integrity_check, answers `query`, and resumes without redoing a finished job.

use super::*;

fn integrity(db: &Path) -> String {
    sql(db, |c| {
        Box::pin(async move {
            sqlx::query("PRAGMA integrity_check")
                .fetch_one(c)
                .await
                .unwrap()
                .get::<String, _>(0)
        })
    })
}

/// The first job's tip series in a store, as lines.
fn first_tips(db: &Path) -> Vec<String> {
    let t = tip_series(db);
    let (_, csv) = t.iter().next().expect("a tip series");
    csv.lines().map(str::to_string).collect()
}

#[test]
fn a_snapshot_of_a_running_campaign_is_consistent_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = tiny_campaign(d, "snap", 12, 3000.0);
    let c = c.to_str().unwrap();
    let live = d.join("live.db");
    let lives = live.to_str().unwrap();
    let copy = d.join("results").join("paper.db");
    let copys = copy.to_str().unwrap();
    let args = ["--db", lives, "--jobs", "1", "--threads-per-job", "1"];
    let mut child = spawn(&[&["sweep", "run", c][..], &args].concat(), d, "live");
    wait_until("two results", Duration::from_secs(120), || {
        finished(&live) >= 2
    });

    let snap = |extra: &[&str]| {
        let out = run(
            &[
                &["sweep", "snapshot", "--db", lives, "--out", copys][..],
                extra,
            ]
            .concat(),
            d,
        );
        assert!(out.status.success(), "{}", text(&out.stderr));
    };
    snap(&[]);
    let (first, n1) = results(&copy);
    // A second copy replaces the first while the campaign goes on.
    snap(&[]);
    assert!(
        child.try_wait().unwrap().is_none(),
        "the campaign ended before the copies were taken: nothing was tested"
    );
    let (second, n2) = results(&copy);
    assert!(n1 >= 2 && n2 >= n1 && n2 < 12, "{n1} then {n2}");
    for (k, v) in &first {
        assert_eq!(second.get(k), Some(v), "{k} changed between copies");
    }
    assert_eq!(integrity(&copy), "ok");
    let s = statuses(&copy);
    assert_eq!(
        s.get("running"),
        None,
        "no process runs a job of the copy: {s:?}"
    );
    assert_eq!(s.values().sum::<i64>(), 12, "{s:?}");
    let wal = copy.with_file_name("paper.db-wal");
    assert!(
        std::fs::metadata(&wal).map_or(true, |m| m.len() == 0),
        "a copy carries no -wal"
    );

    let out = run(&["query", "--db", copys, "--format", "json"], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = rows.as_array().expect("a JSON array");
    assert_eq!(rows.len(), 12);
    assert!(rows.iter().all(|r| r["campaign"] == "snap"));

    // The copy is never the live file itself, under any spelling of its name.
    for other in [lives, "./live.db"] {
        let out = run(&["sweep", "snapshot", "--db", lives, "--out", other], d);
        assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    }

    // Resuming from the copy runs what it lacks and nothing it holds.
    let out = run(
        &[
            "sweep",
            "resume",
            c,
            "--db",
            copys,
            "--jobs",
            "1",
            "--threads-per-job",
            "1",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (after, n3) = results(&copy);
    assert_eq!(n3, 12);
    for (k, v) in &second {
        assert_eq!(after.get(k), Some(v), "finished job {k} was run again");
    }
    assert_eq!(child.wait().unwrap().code(), Some(0));

    // Thinned tips: every 3rd row and the last, the header kept; results untouched.
    let full = first_tips(&live);
    let thin = d.join("thin.db");
    let out = run(
        &[
            "sweep",
            "snapshot",
            "--db",
            lives,
            "--out",
            thin.to_str().unwrap(),
            "--thin-tips",
            "3",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let kept = first_tips(&thin);
    let rows = full.len() - 1;
    assert_eq!(
        kept.len(),
        1 + rows.div_ceil(3) + usize::from(!(rows - 1).is_multiple_of(3))
    );
    assert_eq!((kept.first(), kept.last()), (full.first(), full.last()));
    assert_eq!(results(&thin), results(&live));
    assert_eq!(integrity(&thin), "ok");
}
