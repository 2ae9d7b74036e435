//! The store file: foreign and corrupt files and a newer pfrac's store refused, and processes
//! opening one store at once (migrations, the switch into WAL).

use super::*;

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

/// Four `sweep resume` of the finished campaign `cs` on one store started at once (each opens
/// the store to change it, and runs nothing); each must succeed (logs `tag-k.err`).
fn four_opens_at_once(d: &Path, cs: &str, dbs: &str, tag: &str) {
    let children: Vec<Child> = (0..4)
        .map(|k| {
            spawn(
                &["sweep", "resume", cs, "--db", dbs],
                d,
                &format!("{tag}-{k}"),
            )
        })
        .collect();
    for (k, mut ch) in children.into_iter().enumerate() {
        let ok = ch.wait().unwrap().success();
        let err = std::fs::read_to_string(d.join(format!("{tag}-{k}.err"))).unwrap();
        assert!(ok, "{tag}, process {k}: {err}");
    }
}

#[test]
fn processes_opening_a_store_that_needs_a_migration_at_once_all_succeed() {
    // The first open by a new build applies its migrations. Two processes doing that at once
    // race, and a loser that took its failure at face value would fail on a UNIQUE constraint of
    // _sqlx_migrations; each loser must find the winner's migration applied and go on.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (c, db) = tiny_store(d, "race", 1, 10.0);
    let (cs, dbs) = (c.to_str().unwrap(), db.to_str().unwrap());
    for round in 0..6 {
        // A store from before migration 0005 (its scenes already hold the key: nothing to upgrade);
        // 0008 adds columns, which applying it again would refuse, and is kept.
        exec(
            &db,
            "DELETE FROM _sqlx_migrations WHERE version BETWEEN 5 AND 7",
        );
        four_opens_at_once(d, cs, dbs, &format!("s{round}"));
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
    // for: an open that asked for it while another process held the store open would fail with
    // "database is locked" (two runners on a new store). So new stores are made in WAL before
    // they are linked into place; one that is not (copied back from a rollback-journal backup,
    // say) is switched by whichever opener gets the lock, and the others wait for it.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (c, db) = tiny_store(d, "jm", 1, 10.0);
    assert!(in_wal(&db), "a new store is made in WAL mode");
    let (cs, dbs) = (c.to_str().unwrap(), db.to_str().unwrap());
    for round in 0..4 {
        exec(&db, "PRAGMA journal_mode = DELETE");
        assert!(!in_wal(&db), "round {round}: the store was left in WAL");
        four_opens_at_once(d, cs, dbs, &format!("j{round}"));
        assert!(in_wal(&db), "round {round}: nobody put the store into WAL");
    }
}
