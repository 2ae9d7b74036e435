//! Stores from an older pfrac: their old defaults read back, their jobs re-keyed, and their
//! checkpoints renamed with them.

use super::*;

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
/// `observe.stop_at_grip`, a key older stores lack: the campaign runs with the key at 0, is
/// stopped with SIGINT, and then the key is stripped from its scenes, its jobs keyed by the old build's hash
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
            // Migrations 6 and 7 only ask for an upgrade; 8 adds columns, which applying it again
            // would refuse, and is kept.
            sqlx::query("DELETE FROM _sqlx_migrations WHERE version BETWEEN 6 AND 7")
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

    // A status only reads (through a migrated copy): the old build's checkpoints stay as they are.
    let out = run(&["sweep", "status", "rk", "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(checkpoint_keys(&db), old_keys);
    // Opening the store to resume it upgrades the scenes and renames the checkpoints, and the
    // interrupted jobs go on from them.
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
fn an_old_store_reads_its_old_defaults_and_resumes_with_the_keys_given() {
    // An older store's canonical scenes lack four keys that pfrac now writes out: `grips` (left
    // out at its then default, sliding; the default is clamped now), `observe.stop_after_split`
    // (runs went on after a split: 0; the default is 20 now), `observe.stop_at_grip` (runs went
    // on past a crack at a grip: 0; the default is 1 now) and, in an SVK scene, `svk_j_barrier`
    // (the bare law: 0; the default is 0.6 now). Make such a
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
            // A store of then had migrations 1–3 only, and so no request to upgrade (0008 adds
            // columns, which applying it again would refuse, and is kept).
            sqlx::query("DELETE FROM _sqlx_migrations WHERE version BETWEEN 4 AND 7")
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
const THEN: &str =
    "name = \"then\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 5\nfreeze_phi = true\n\
                    g_floor = 1e-4\ndrag_gamma = 20\n[scene.observe]\ntip_every = 100\n[axes]\n\
                    material = [\"nh\", \"svk\"]\n";

/// The store of tests/fixtures/store-0.1.0.sql, as `dir/then.db`.
/// The number of this build's newest store migration (the highest `NNNN_` in migrations/).
fn newest_migration() -> i64 {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../migrations");
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.get(..4)?.parse().ok())
        .max()
        .unwrap()
}

fn store_0_1_0(dir: &Path) -> PathBuf {
    let db = dir.join("then.db");
    sql_write(&db, |c| {
        Box::pin(async move {
            sqlx::Executor::execute(&mut *c, include_str!("../fixtures/store-0.1.0.sql"))
                .await
                .unwrap();
        })
    });
    db
}

#[test]
fn a_store_written_by_pfrac_0_1_0_opens_upgrades_and_resumes() {
    // A real store of pfrac 0.1.0: its migrations 0004-0007 were applied from their old texts
    // (sqlx refuses a store whose applied checksum differs from the text's, unless the store
    // brings them to the reworded texts' first), its neo-Hookean scene has no `quadrature`,
    // which meant the Gauss points then and means the expanded quadrature now, and neither
    // scene has `phi_tail`, which meant 10⁻⁹ then and means 10⁻⁶ now; both hold
    // `classify.asymmetric_min_periods` 1, which a file that leaves it out means 2 by now.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = store_0_1_0(d);
    assert_eq!(one(&db, "SELECT MAX(version) FROM _sqlx_migrations"), 7);
    let c = d.join("then.toml");
    let (cs, dbs) = (c.to_str().unwrap(), db.to_str().unwrap());

    // The file as it was written then now means the expanded quadrature for the NH job and
    // phi_tail 10⁻⁶ for both: refused, with each cure and its version.
    std::fs::write(&c, THEN).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("add quadrature = \"gauss\" to the file's scene"),
        "{err}"
    );
    assert!(err.contains("before pfrac 0.2.0"), "{err}");
    assert!(
        err.contains("add phi_tail = 1e-9 to the file's scene"),
        "{err}"
    );
    assert!(err.contains("before pfrac 0.3.0"), "{err}");
    assert!(
        err.contains("add asymmetric_min_periods = 1 under the scene's [classify]"),
        "{err}"
    );
    assert!(err.contains("before pfrac 0.4.0"), "{err}");
    assert!(err.contains("2 of its 2 stored jobs"), "{err}");
    assert!(!err.contains("add svk_j_barrier"), "{err}");
    // Opened: the reworded migrations were accepted, the new one applied, and the NH scene
    // holds what it meant.
    assert_eq!(
        one(&db, "SELECT MAX(version) FROM _sqlx_migrations"),
        newest_migration()
    );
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
            "SELECT COUNT(*) FROM jobs WHERE material = 'neo-hookean' \
             AND scene_json LIKE '%\"quadrature\":\"gauss\"%'"
        ),
        1
    );
    assert_eq!(
        one(
            &db,
            "SELECT COUNT(*) FROM jobs WHERE scene_json LIKE '%quadrature%'"
        ),
        1
    );
    assert_eq!(
        one(
            &db,
            "SELECT COUNT(*) FROM jobs WHERE scene_json LIKE '%\"phi_tail\":1e-9%'"
        ),
        2
    );

    // With the key given, the campaign resumes: nothing added, nothing run again; the solver
    // version is noted once and then stored.
    let gauss = THEN
        .replace(
            "[scene]\n",
            "[scene]\nquadrature = \"gauss\"\nphi_tail = 1e-9\n",
        )
        .replace(
            "[axes]\n",
            "[scene.classify]\nasymmetric_min_periods = 1\n[axes]\n",
        );
    std::fs::write(&c, &gauss).unwrap();
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    let noted = format!("solver version 0.1.0 → {}", env!("CARGO_PKG_VERSION"));
    assert!(err.contains(&noted), "{err}");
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

/// The commands that only read (`query`, `diagram`, `tips`, `sweep status`, `sweep snapshot`) never write the
/// store they read. A store of pfrac 0.1.0, three migrations and a scene upgrade behind this
/// build, is read through a migrated copy: its rows read as this build reads them (the NH scene
/// with the Gauss points it meant), and its file stays byte for byte as it was, at its old
/// schema. A snapshot of it is a store of this build's schema.
#[test]
fn reading_an_old_store_leaves_its_file_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = store_0_1_0(d);
    let before = std::fs::read(&db).unwrap();
    let dbs = db.to_str().unwrap();
    let out = run(&["query", "--db", dbs, "--format", "json"], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(rows.len(), 2, "{rows:?}");
    let nh = rows
        .iter()
        .find(|r| r["material"] == "neo-hookean")
        .expect("the NH row");
    assert_eq!(nh["quadrature"], "gauss", "{nh}");
    let key = nh["job"].as_str().unwrap();
    let out = run(&["tips", key, "--db", dbs, "--csv", "-"], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).starts_with("t,"), "{}", text(&out.stdout));
    let svg = d.join("then.svg");
    let out = run(
        &[
            "diagram",
            "--db",
            dbs,
            "--campaign",
            "then",
            "--out",
            svg.to_str().unwrap(),
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = run(&["sweep", "status", "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("then ("),
        "{}",
        text(&out.stdout)
    );
    let copy = d.join("copy.db");
    let out = run(
        &[
            "sweep",
            "snapshot",
            "--db",
            dbs,
            "--out",
            copy.to_str().unwrap(),
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        std::fs::read(&db).unwrap() == before,
        "the old store was written"
    );
    assert_eq!(one(&db, "SELECT MAX(version) FROM _sqlx_migrations"), 7);
    assert_eq!(
        one(&copy, "SELECT MAX(version) FROM _sqlx_migrations"),
        newest_migration()
    );
    assert_eq!(
        one(
            &copy,
            "SELECT COUNT(*) FROM jobs WHERE scene_json LIKE '%\"quadrature\":\"gauss\"%'"
        ),
        1
    );
}

/// result.json and the `results` columns hold an outcome and a split kind as text; in between
/// they are enums. Each stored result of the 0.1.0 store, read into a [`pfrac_solver::RunResult`]
/// and written again as the store writes it, is its stored bytes (but for fields results gained
/// later), with every outcome and split kind in it; its `outcome` column is its outcome's name;
/// and the store's own typed reads of the column count them under it.
#[test]
fn stored_outcomes_round_trip_through_the_enums_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = store_0_1_0(d);
    let rows: Vec<(Option<String>, Option<String>, String)> = sql(&db, |c| {
        Box::pin(async move {
            sqlx::query("SELECT outcome, split_kind, result_json FROM results ORDER BY job_id")
                .fetch_all(c)
                .await
                .unwrap()
                .iter()
                .map(|r| (r.get(0), r.get(1), r.get(2)))
                .collect()
        })
    });
    assert_eq!(rows.len(), 2);
    let again = |json: &str| -> String {
        let r: pfrac_solver::RunResult = serde_json::from_str(json).unwrap();
        let stored: serde_json::Value = serde_json::from_str(json).unwrap();
        let mut v = serde_json::to_value(&r).unwrap();
        v.as_object_mut()
            .unwrap()
            .retain(|k, _| stored.get(k).is_some());
        v.to_string()
    };
    for (outcome, split_kind, json) in &rows {
        let r: pfrac_solver::RunResult = serde_json::from_str(json).unwrap();
        assert_eq!(outcome.as_deref(), Some("inconclusive"));
        assert_eq!(
            r.observables.outcome,
            Some(pfrac_solver::Outcome::Inconclusive)
        );
        assert_eq!(r.observables.outcome.map(|o| o.to_string()), *outcome);
        assert_eq!(*split_kind, None);
        assert_eq!(again(json), *json);
    }
    let json = &rows[0].2;
    for o in pfrac_solver::Outcome::ALL {
        for k in [None, Some("symmetric"), Some("asymmetric")] {
            let k = k.map_or("null".to_string(), |k| format!("\"{k}\""));
            let text = json
                .replace(
                    "\"outcome\":\"inconclusive\"",
                    &format!("\"outcome\":\"{o}\""),
                )
                .replace("\"split_kind\":null", &format!("\"split_kind\":{k}"));
            assert!(text.contains(&format!("\"split_kind\":{k}")), "{text}");
            assert_eq!(again(&text), text);
        }
    }
    let out = run(&["sweep", "status", "--db", db.to_str().unwrap()], d);
    let said = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(said.contains("outcome: inconclusive 2"), "{said}");
}

/// A campaign whose graded NH jobs an earlier build ran (results version 0.1.0, when the
/// stretched cells took the Gauss points) is refused by this build, and the refusal says why:
/// the file holds the same scenes, which this build computes differently.
#[test]
fn a_campaign_of_an_earlier_results_version_is_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let c = d.join("rv.toml");
    std::fs::write(
        &c,
        "name = \"rv\"\n[scene]\nlx = 16\nly = 16\nh = 0.5\nh_far = 1.0\nfine_band = 3.5\n\
         t_end = 1\nfreeze_phi = true\ng_floor = 1e-4\ndrag_gamma = 20\n[axes]\nseed = [1, 2]\n",
    )
    .unwrap();
    let db = run_into(&c, d, "rv.db");
    // The jobs as an earlier build stored them: keyed with results version 0.1.0.
    sql_write(&db, |c| {
        Box::pin(async move {
            let rows = sqlx::query("SELECT id, scene_json FROM jobs")
                .fetch_all(&mut *c)
                .await
                .unwrap();
            for r in rows {
                let (id, json): (i64, String) = (r.get(0), r.get(1));
                sqlx::query("UPDATE jobs SET key = ?, solver_version = '0.1.0' WHERE id = ?")
                    .bind(JobKey::of_canonical(&json, "0.1.0").0)
                    .bind(id)
                    .execute(&mut *c)
                    .await
                    .unwrap();
            }
        })
    });
    let (cs, dbs) = (c.to_str().unwrap(), db.to_str().unwrap());
    let out = run(&["sweep", "resume", cs, "--db", dbs], d);
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains(
            "2 of them are in the file with the same scene, which this build computes \
             differently (results version 0.1.0 → 0.5.0"
        ),
        "{err}"
    );
}
