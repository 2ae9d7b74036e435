//! `sweep reclassify`: a store classified again from its stored tip series and thresholds.

use super::*;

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
