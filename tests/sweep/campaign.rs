//! Campaign files: expansion and job identity, files refused with their errors named, an edited
//! campaign refused and an extended axis added, and the scale of a 10,000-job campaign.

use super::*;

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
