//! Campaigns that refine themselves ([refine]), with the real `pfrac` binary: the arrested →
//! propagating threshold of a small box and the straight → tip-split boundary of the demo's strip
//! found by refinement, k-section with more slots than brackets, SIGKILL at random moments then
//! resume, a finer tol that runs only the new points, a column with inconclusive points, and
//! `pfrac boundaries --format json`.
//!
//! The small box is NH on a 24×12 ξ² strip at h = 0.25 to t = 50 (about 1 s a job); with the
//! classifier's v_arrest at 0.2 c_s and its final window needing 0.5 ξ of advance, its slow cracks
//! near the threshold are classified (arrested or straight); with the window at 4 ξ they are
//! inconclusive. The tests pin classes and bracket positions against the stored results, not the
//! solver's numbers.

use crate::common::{sql, text};
use crate::sweep::{run, spawn};
use pfrac_solver::{Outcome, SplitKind};
use serde_json::Value;
use sqlx::Row;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The small box's scene (e_c 0.1 unless an axis sets it), with the classifier's `v_arrest` and
/// its final window needing `window` ξ of advance.
fn small_box(v_arrest: f64, window: f64) -> String {
    format!(
        "[scene]\nlx = 24.0\nly = 12.0\nh = 0.25\nt_end = 50.0\nmaterial = \"neo-hookean\"\n\
         e_c = 0.1\n[scene.classify]\nmin_window_distance = {window:?}\nv_arrest = {v_arrest:?}\n"
    )
}

/// A record's column as [`stored`] keys it: its e_c, the small box's 0.1 where no axis sets it.
fn column_of(r: &Value) -> String {
    format!("{}", r.get("e_c").and_then(Value::as_f64).unwrap_or(0.1))
}

/// The threshold box: slow cracks classified.
fn threshold_box() -> String {
    small_box(0.2, 0.5)
}

fn refine_table(from: f64, to: f64, start: usize, tol: f64) -> String {
    format!(
        "[refine]\naxis = \"w_over_gamma0\"\nfrom = {from:?}\nto = {to:?}\nstart = {start}\n\
         tol = {tol:?}\n"
    )
}

fn write_campaign(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, format!("name = \"{name}\"\n{body}")).unwrap();
    p
}

/// `pfrac ARGS` in `dir`, which must succeed; its stderr.
fn ok(args: &[&str], dir: &Path) -> String {
    let out = run(args, dir);
    assert!(
        out.status.success(),
        "pfrac {}: {}\n{}",
        args.join(" "),
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stderr)
}

fn sweep_run(c: &Path, db: &str, jobs: usize, dir: &Path) -> String {
    let j = jobs.to_string();
    ok(
        &[
            "sweep",
            "run",
            c.to_str().unwrap(),
            "--db",
            db,
            "--jobs",
            &j,
        ],
        dir,
    )
}

/// One stored job of a campaign.
#[derive(Clone, Debug, PartialEq)]
struct Stored {
    wave: i64,
    status: String,
    outcome: Option<Outcome>,
    split_kind: Option<SplitKind>,
    attempts: i64,
    finished_at: Option<String>,
    reused: bool,
}

/// The jobs of `campaign` by (column as e_c, W/Γ0 as text) → what is stored, and the result rows.
fn stored(db: &Path, campaign: &str) -> (BTreeMap<(String, String), Stored>, i64) {
    let campaign = campaign.to_string();
    sql(db, move |c| {
        Box::pin(async move {
            let rows = sqlx::query(
                "SELECT j.e_c, j.w_over_gamma0, j.wave, j.status, r.outcome, r.split_kind, \
                 j.attempts, r.finished_at, j.result_of IS NOT NULL FROM jobs j \
                 JOIN campaigns c ON c.id = j.campaign_id LEFT JOIN results r ON r.job_id = j.id \
                 WHERE c.name = ?",
            )
            .bind(&campaign)
            .fetch_all(&mut *c)
            .await
            .unwrap();
            let n: i64 = sqlx::query(
                "SELECT COUNT(*) FROM results r JOIN jobs j ON j.id = r.job_id \
                 JOIN campaigns c ON c.id = j.campaign_id WHERE c.name = ?",
            )
            .bind(&campaign)
            .fetch_one(&mut *c)
            .await
            .unwrap()
            .get(0);
            let m = rows
                .iter()
                .map(|r| {
                    (
                        (
                            format!("{}", r.get::<f64, _>(0)),
                            format!("{}", r.get::<f64, _>(1)),
                        ),
                        Stored {
                            wave: r.get(2),
                            status: r.get(3),
                            outcome: r.get::<Option<String>, _>(4).map(|o| o.parse().unwrap()),
                            split_kind: r.get::<Option<String>, _>(5).map(|k| k.parse().unwrap()),
                            attempts: r.get(6),
                            finished_at: r.get(7),
                            reused: r.get(8),
                        },
                    )
                })
                .collect::<BTreeMap<_, _>>();
            assert_eq!(m.len(), rows.len(), "two jobs at one point");
            (m, n)
        })
    })
}

/// The label refinement gives a stored job.
fn label(s: &Stored) -> String {
    match (s.status.as_str(), s.outcome, s.split_kind) {
        ("completed", Some(o), Some(k)) => format!("{o} ({k})"),
        ("completed", Some(o), None) => o.to_string(),
        ("completed", None, _) => "unclassified".into(),
        (st, _, _) => st.to_string(),
    }
}

fn boundaries(db: &str, campaign: &str, dir: &Path) -> Vec<Value> {
    let out = run(
        &[
            "boundaries",
            "--db",
            db,
            "--campaign",
            campaign,
            "--format",
            "json",
        ],
        dir,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    serde_json::from_slice::<Value>(&out.stdout)
        .unwrap()
        .as_array()
        .unwrap()
        .clone()
}

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// Every bracket's ends carry the stored classes of the jobs there, every stored job between the
/// column's brackets agrees with its neighbours, and the classes of one column read along the
/// axis change exactly at the brackets.
fn assert_consistent(records: &[Value], jobs: &BTreeMap<(String, String), Stored>) {
    for r in records {
        let e_c = column_of(r);
        let at = |x: f64| &jobs[&(e_c.clone(), format!("{x}"))];
        assert_eq!(label(at(num(r, "lo"))), r["below"].as_str().unwrap(), "{r}");
        assert_eq!(label(at(num(r, "hi"))), r["above"].as_str().unwrap(), "{r}");
        let inside = jobs
            .keys()
            .filter(|(e, w)| {
                *e == e_c && {
                    let w: f64 = w.parse().unwrap();
                    w > num(r, "lo") && w < num(r, "hi")
                }
            })
            .count();
        assert_eq!(inside, 0, "a stored point inside bracket {r}");
    }
    let mut columns: BTreeMap<&str, Vec<(f64, String)>> = BTreeMap::new();
    for ((e, w), s) in jobs {
        columns
            .entry(e)
            .or_default()
            .push((w.parse().unwrap(), label(s)));
    }
    for (e, mut col) in columns {
        col.sort_by(|a, b| a.0.total_cmp(&b.0));
        let changes = col.windows(2).filter(|w| w[0].1 != w[1].1).count();
        let here = records.iter().filter(|r| column_of(r) == e).count();
        assert_eq!(changes, here, "column e_c={e}: {col:?}");
    }
}

#[test]
fn refinement_finds_the_arrested_to_propagating_threshold_and_reuses_a_uniform_grid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A uniform grid over the same scene first: its 4 points are the refinement's start points.
    let grid = write_campaign(
        d,
        "grid",
        &format!(
            "{}[axes]\nw_over_gamma0 = {{ from = 0.6, to = 1.8, count = 4 }}\n",
            threshold_box()
        ),
    );
    sweep_run(&grid, "t.db", 2, d);
    let c = write_campaign(
        d,
        "thr",
        &format!("{}{}", threshold_box(), refine_table(0.6, 1.8, 4, 0.05)),
    );
    let err = sweep_run(&c, "t.db", 2, d);
    assert!(
        err.contains("4 of the 4 jobs added took the stored result"),
        "{err}"
    );
    let (jobs, n) = stored(&d.join("t.db"), "thr");
    assert_eq!(n as usize, jobs.len(), "every job has one result");
    let reused: Vec<_> = jobs.values().filter(|s| s.reused).collect();
    assert_eq!(reused.len(), 4);
    assert!(reused.iter().all(|s| s.wave == 0 && s.attempts == 0));
    assert!(
        err.contains(&format!("{} started here", jobs.len() - 4)),
        "only the refined points ran: {err}"
    );
    let b = boundaries("t.db", "thr", d);
    assert_eq!(b.len(), 1, "{b:?}");
    let r = &b[0];
    assert_eq!(r["below"], "arrested");
    assert_eq!(r["above"], "straight");
    assert_eq!(r["state"], "resolved");
    assert!(num(r, "hi") - num(r, "lo") <= 0.05 + 1e-9, "{r}");
    // Propagation starts near W/Γ0 = 1 (SPEC §8); the seed of a small box may need a little more.
    assert!(num(r, "lo") >= 0.8 && num(r, "hi") <= 1.3, "{r}");
    assert_eq!(r["runs"].as_u64().unwrap() as usize, jobs.len());
    assert_consistent(&b, &jobs);
}

#[test]
fn refinement_finds_straight_to_tip_split_in_the_demo_strip() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sweeps/base.toml");
    let c = write_campaign(
        d,
        "strip",
        &format!(
            "scene = {:?}\n[axes]\nmaterial = \"neo-hookean\"\ne_c = 0.1\n{}",
            base.canonicalize().unwrap().display().to_string(),
            refine_table(2.0, 2.5, 2, 0.25)
        ),
    );
    sweep_run(&c, "s.db", 2, d);
    let b = boundaries("s.db", "strip", d);
    assert_eq!(b.len(), 1, "{b:?}");
    assert_eq!(b[0]["below"], "straight");
    assert!(
        b[0]["above"].as_str().unwrap().starts_with("tip-split ("),
        "the class names the split kind: {}",
        b[0]
    );
    assert_eq!(b[0]["state"], "resolved");
    assert!(num(&b[0], "hi") - num(&b[0], "lo") <= 0.25 + 1e-9);
    let (jobs, _) = stored(&d.join("s.db"), "strip");
    assert_eq!(jobs.len(), 3, "one bisection: {jobs:?}");
    assert_consistent(&b, &jobs);
}

#[test]
fn k_section_gives_every_slot_a_point_while_brackets_are_fewer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = write_campaign(
        d,
        "k",
        &format!("{}{}", threshold_box(), refine_table(0.6, 1.8, 2, 0.05)),
    );
    sweep_run(&c, "k.db", 4, d);
    let (jobs, _) = stored(&d.join("k.db"), "k");
    let mut waves: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
    for ((_, w), s) in &jobs {
        waves.entry(s.wave).or_default().push(w.parse().unwrap());
    }
    for v in waves.values_mut() {
        v.sort_by(f64::total_cmp);
    }
    assert_eq!(waves[&0], vec![0.6, 1.8]);
    // One bracket, four slots: four points cut it into five equal parts.
    assert_eq!(waves[&1], vec![0.84, 1.08, 1.32, 1.56], "{waves:?}");
    // Every wave but the start gave each of the four slots a job, and the last left the
    // bracket at most tol wide.
    let b = boundaries("k.db", "k", d);
    assert_eq!(b.len(), 1, "{b:?}");
    assert_eq!(b[0]["state"], "resolved");
    for (w, xs) in &waves {
        if *w > 0 {
            assert_eq!(xs.len(), 4, "wave {w}: {xs:?}");
            let step = xs[1] - xs[0];
            assert!(
                xs.windows(2).all(|p| ((p[1] - p[0]) - step).abs() < 1e-9),
                "wave {w} is evenly spaced: {xs:?}"
            );
        }
    }
    assert!(waves.len() >= 3, "{waves:?}");
    assert_consistent(&b, &jobs);
}

/// A small xorshift, seeded from the clock and printed, for the kill times.
fn delays(n: usize) -> Vec<Duration> {
    let mut x = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64
        | 1;
    eprintln!("kill delays seed {x}");
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            Duration::from_millis(300 + x % 2500)
        })
        .collect()
}

#[test]
fn kill_9_at_random_moments_then_resume_goes_on_with_the_same_refinement() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let body = format!(
        "{}[axes]\ne_c = [0.05, 0.1]\n{}",
        threshold_box(),
        refine_table(0.6, 1.8, 4, 0.05)
    );
    let c = write_campaign(d, "kr", &body);
    let cs = c.to_str().unwrap();
    sweep_run(&c, "ref.db", 2, d);
    let (reference, _) = stored(&d.join("ref.db"), "kr");
    let args = ["--db", "kill.db", "--jobs", "2"];
    let mut kills = 0;
    for wait in delays(4) {
        let mut child = spawn(&[&["sweep", "run", cs][..], &args].concat(), d, "kill");
        std::thread::sleep(wait);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        child.wait().unwrap();
    }
    ok(&[&["sweep", "resume", cs][..], &args].concat(), d);
    let (after, n) = stored(&d.join("kill.db"), "kr");
    assert!(kills > 0, "every run ended before its kill");
    assert_eq!(n as usize, after.len(), "one result per job");
    let points = |m: &BTreeMap<(String, String), Stored>| {
        m.iter()
            .map(|(k, s)| (k.clone(), s.wave, label(s)))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        points(&after),
        points(&reference),
        "the same points, waves and classes as a run never killed"
    );
    let b = boundaries("kill.db", "kr", d);
    assert_eq!(b, boundaries("ref.db", "kr", d));
    assert_consistent(&b, &after);
}

#[test]
fn a_finer_tol_runs_only_the_new_points() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let body = |tol: f64| format!("{}{}", threshold_box(), refine_table(0.6, 1.8, 4, tol));
    let c = write_campaign(d, "tol", &body(0.2));
    sweep_run(&c, "tol.db", 2, d);
    let (coarse, _) = stored(&d.join("tol.db"), "tol");
    let b = boundaries("tol.db", "tol", d);
    assert!(b.iter().all(|r| num(r, "width") <= 0.2 + 1e-9), "{b:?}");
    write_campaign(d, "tol", &body(0.05));
    let err = sweep_run(&c, "tol.db", 2, d);
    let (fine, n) = stored(&d.join("tol.db"), "tol");
    assert_eq!(n as usize, fine.len());
    let new = fine.len() - coarse.len();
    assert!(new > 0, "a finer tol adds points");
    assert!(err.contains(&format!("{new} started here")), "{err}");
    for (k, s) in &coarse {
        assert_eq!(
            fine.get(k),
            Some(s),
            "the coarse run's job {k:?} was touched"
        );
    }
    let last = coarse.values().map(|s| s.wave).max().unwrap();
    assert!(fine
        .iter()
        .filter(|(k, _)| !coarse.contains_key(*k))
        .all(|(_, s)| s.wave > last && s.attempts == 1));
    let b = boundaries("tol.db", "tol", d);
    assert!(b.iter().all(|r| num(r, "width") <= 0.05 + 1e-9), "{b:?}");
    assert_consistent(&b, &fine);
    let out = run(&["sweep", "status", "tol", "--db", "tol.db"], d);
    let st = text(&out.stdout);
    assert!(
        st.contains("refine:  w_over_gamma0 over [0.6, 1.8]") && st.contains("to tol 0.05"),
        "{st}"
    );
    // The coarse file again is the same campaign: nothing to run.
    write_campaign(d, "tol", &body(0.2));
    let err = sweep_run(&c, "tol.db", 2, d);
    assert!(err.contains("0 started here"), "{err}");
}

#[test]
fn a_column_with_inconclusive_points_brackets_them_from_both_sides() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A window of 4 ξ: the slow cracks just above the threshold are inconclusive.
    let c = write_campaign(
        d,
        "inc",
        &format!(
            "{}{}",
            small_box(0.05, 4.0),
            refine_table(0.6, 1.8, 4, 0.05)
        ),
    );
    let err = sweep_run(&c, "inc.db", 2, d);
    assert!(err.contains("unresolved"), "{err}");
    let (jobs, _) = stored(&d.join("inc.db"), "inc");
    assert!(
        jobs.values()
            .any(|s| s.outcome == Some(Outcome::Inconclusive)),
        "the box gave no inconclusive point: {jobs:?}"
    );
    let b = boundaries("inc.db", "inc", d);
    assert_consistent(&b, &jobs);
    // The inconclusive stretch is bracketed from both sides, each bracket cut to tol and marked
    // unresolved; none pretends that arrested meets straight.
    let pairs: Vec<(&str, &str)> = b
        .iter()
        .map(|r| (r["below"].as_str().unwrap(), r["above"].as_str().unwrap()))
        .collect();
    assert!(pairs.contains(&("arrested", "inconclusive")), "{pairs:?}");
    assert!(pairs.contains(&("inconclusive", "straight")), "{pairs:?}");
    assert!(!pairs.contains(&("arrested", "straight")), "{pairs:?}");
    for r in &b {
        let no_class = [&r["below"], &r["above"]]
            .iter()
            .any(|c| c.as_str() == Some("inconclusive"));
        assert_eq!(
            r["state"],
            if no_class { "unresolved" } else { "resolved" },
            "{r}"
        );
        assert!(num(r, "width") <= 0.05 + 1e-9, "{r}");
    }
    // The diagram marks the unresolved brackets.
    let out = run(
        &[
            "diagram",
            "--db",
            "inc.db",
            "--campaign",
            "inc",
            "--out",
            "inc.svg",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let unresolved = b.iter().filter(|r| r["state"] == "unresolved").count();
    assert!(
        text(&out.stderr).contains(&format!("{unresolved} unresolved")),
        "{}",
        text(&out.stderr)
    );
    let svg = std::fs::read_to_string(d.join("inc.svg")).unwrap();
    // plotters writes a text element's content on a line of its own.
    let marks = svg.matches(">\n?\n</text>").count();
    assert_eq!(marks, unresolved, "one ? per unresolved bracket");
}

#[test]
fn boundaries_json_gives_one_record_per_boundary_of_each_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Start points only (tol as wide as their spacing): two columns of three jobs.
    let c = write_campaign(
        d,
        "bj",
        &format!(
            "{}[axes]\ne_c = [0.05, 0.1]\n{}",
            threshold_box(),
            refine_table(0.6, 1.8, 3, 0.6)
        ),
    );
    let err = sweep_run(&c, "bj.db", 2, d);
    assert!(!err.contains("wave 1"), "{err}");
    let b = boundaries("bj.db", "bj", d);
    assert_eq!(b.len(), 2, "{b:?}");
    let mut e_cs = Vec::new();
    for r in &b {
        let keys: Vec<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
        for k in ["e_c", "axis", "below", "above", "lo", "hi", "runs"] {
            assert!(keys.contains(&k), "{k} missing from {r}");
        }
        assert!(
            !keys.contains(&"w_over_gamma0"),
            "the axis is not a column key: {r}"
        );
        assert_eq!(r["axis"], "w_over_gamma0");
        assert_eq!((num(r, "lo"), num(r, "hi")), (0.6, 1.2), "{r}");
        assert_eq!(r["runs"], 3);
        e_cs.push(num(r, "e_c"));
    }
    assert_eq!(e_cs, vec![0.05, 0.1]);
    let (jobs, _) = stored(&d.join("bj.db"), "bj");
    assert_consistent(&b, &jobs);
    // The table and CSV carry the same records.
    let out = run(
        &[
            "boundaries",
            "--db",
            "bj.db",
            "--campaign",
            "bj",
            "--format",
            "csv",
        ],
        d,
    );
    let csv = text(&out.stdout);
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(head.contains(&"below") && head.contains(&"e_c"), "{csv}");
    assert_eq!(lines.count(), 2, "{csv}");
    let out = run(&["boundaries", "--db", "bj.db", "--campaign", "bj"], d);
    assert!(
        text(&out.stdout).contains("arrested"),
        "{}",
        text(&out.stdout)
    );
}
