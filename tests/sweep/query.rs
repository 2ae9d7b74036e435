//! Reading a store back: `sweep query`, the diagram as SVG and PNG, `wavelength` and `tips`.

use super::*;

/// [`two_material_campaign`] run to the end into `dir/<db>`: (the folder, the store).
fn two_material_store(db: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let c = two_material_campaign(dir.path());
    let db = run_into(&c, dir.path(), db);
    (dir, db)
}

/// `pfrac <what> --db DB --campaign CAMPAIGN --out OUT` and any further arguments: a figure.
fn draw(what: &str, db: &Path, campaign: &str, out: &Path, more: &[&str], dir: &Path) -> Output {
    let args = [
        what,
        "--db",
        db.to_str().unwrap(),
        "--campaign",
        campaign,
        "--out",
        out.to_str().unwrap(),
    ];
    run(&[&args[..], more].concat(), dir)
}

/// Asserts that a PNG has more than 20 colours (axes, text, markers: not a blank or flat image);
/// returns it.
fn drawn(png: &Path) -> image::RgbImage {
    let img = image::open(png).unwrap().to_rgb8();
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(
        colours.len() > 20,
        "{}: only {} colours, no axes, text or markers",
        png.display(),
        colours.len()
    );
    img
}

#[test]
fn query_gives_one_object_per_job_keyed_by_scene_and_result_fields() {
    let (dir, db) = two_material_store("q.db");
    let d = dir.path();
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
    let (dir, db) = two_material_store("dia.db");
    let d = dir.path();
    let svg = d.join("dia.svg");
    let png = d.join("dia.png");
    for f in [&svg, &png] {
        let out = draw("diagram", &db, "dia", f, &[], d);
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
    let img = drawn(&png);
    // Two panels of 520 px, a legend strip under them.
    assert_eq!(img.width(), 1040);
    assert!(img.height() >= 480, "{:?}", img.dimensions());
    let white = img.pixels().filter(|p| p.0 == [255, 255, 255]).count();
    let total = (img.width() * img.height()) as usize;
    assert!(white < total * 99 / 100, "the PNG is blank");
    let out = draw("diagram", &db, "dia", Path::new("x.pdf"), &[], d);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn wavelength_and_tips_read_a_real_store() {
    let (dir, db) = two_material_store("w.db");
    let d = dir.path();
    let dbs = db.to_str().unwrap();
    // Frozen φ: nothing oscillates, so the figure is drawn with no points and says so.
    let png = d.join("w.png");
    let out = draw("wavelength", &db, "dia", &png, &[], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("0 oscillating runs, 8 jobs left out"), "{err}");
    assert_eq!(drawn(&png).width(), 3 * 460, "three panels");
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
fn wavelength_fit_prints_one_object_per_material() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = run_into(&two_material_campaign(d), d, "f.db");
    let dbs = db.to_str().unwrap();
    // Wavelengths written into result.json as another program could: NH λ = 13 + 14 Γ0/μξ ∓ 0.25
    // at W/Γ0 1.5 and 2.5 (four points, two Γ0/μξ), SVK one point per Γ0/μξ (W/Γ0 1.5 only).
    exec(
        &db,
        "UPDATE results SET result_json = json_set(result_json, '$.outcome', 'oscillatory', \
         '$.wavelength', 13.0 + 14.0 * (SELECT gamma0_over_mu_xi FROM jobs WHERE id = job_id) + \
         (CASE WHEN (SELECT w_over_gamma0 FROM jobs WHERE id = job_id) < 2 THEN -0.25 ELSE 0.25 END)) \
         WHERE job_id IN (SELECT id FROM jobs WHERE material = 'neo-hookean' \
         OR (material = 'saint-venant-kirchhoff' AND w_over_gamma0 < 2))",
    );
    let out = run(
        &[
            "wavelength",
            "--db",
            dbs,
            "--campaign",
            "dia",
            "--fit",
            "--format",
            "json",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let fits: Vec<serde_json::Value> = text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(fits.len(), 2, "{fits:?}");
    let (svk, nh) = (&fits[0], &fits[1]);
    assert_eq!(svk["material"], "saint-venant-kirchhoff");
    assert_eq!(svk["n"], 2);
    assert!(
        svk["alpha_err"].is_null() && svk["beta_err"].is_null(),
        "{svk}"
    );
    assert!(
        text(&out.stderr).contains("no error bars"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(nh["material"], "neo-hookean");
    assert_eq!(nh["n"], 4);
    let f = |k: &str| nh[k].as_f64().unwrap_or_else(|| panic!("{k} in {nh}"));
    assert!(
        (f("alpha") - 13.0).abs() < 1e-9 && (f("beta") - 14.0).abs() < 1e-9,
        "{nh}"
    );
    // Residuals ±0.25: s² = 4 · 0.25² / (4 − 2); two Γ0/μξ g1, g2 twice each: Sxx = (g2 − g1)².
    let g: Vec<f64> = [0.05, 0.1]
        .iter()
        .map(|e_c| {
            let rows = run(
                &[
                    "query",
                    "--db",
                    dbs,
                    "--where",
                    &format!("e_c={e_c}"),
                    "--format",
                    "json",
                ],
                d,
            );
            let rows: serde_json::Value = serde_json::from_slice(&rows.stdout).unwrap();
            rows[0]["gamma0_over_mu_xi"].as_f64().unwrap()
        })
        .collect();
    let (s2, dg, mean) = (0.125, g[1] - g[0], 0.5 * (g[0] + g[1]));
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9 * b;
    assert!(close(f("beta_err"), (s2 / (dg * dg)).sqrt()), "{nh}");
    assert!(
        close(
            f("alpha_err"),
            (s2 * (0.25 + mean * mean / (dg * dg))).sqrt()
        ),
        "{nh}"
    );
    // A second campaign holding dia's SVK scenes (their results copied, nothing run): given
    // both, the curves gather both, and a job they share counts once.
    std::fs::write(
        d.join("dia2.toml"),
        "name = \"dia2\"\n[scene]\nlx = 16\nly = 8\nh = 0.5\nt_end = 5\nfreeze_phi = true\n\
         [axes]\nmaterial = [\"svk\"]\nw_over_gamma0 = [1.5, 2.5]\ne_c = [0.05, 0.1]\n",
    )
    .unwrap();
    let out = run(&["sweep", "run", "dia2.toml", "--db", dbs], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let both = |names: &[&str]| -> Vec<i64> {
        let mut args = vec!["wavelength", "--db", dbs, "--fit", "--format", "json"];
        for n in names {
            args.extend(["--campaign", n]);
        }
        let out = run(&args, d);
        assert!(out.status.success(), "{}", text(&out.stderr));
        text(&out.stdout)
            .lines()
            .map(|l| {
                serde_json::from_str::<serde_json::Value>(l).unwrap()["n"]
                    .as_i64()
                    .unwrap()
            })
            .collect()
    };
    assert_eq!(
        both(&["dia2"]),
        vec![2],
        "dia2 alone: SVK's two oscillating runs"
    );
    assert_eq!(
        both(&["dia", "dia2"]),
        vec![2, 4],
        "SVK's shared jobs once, and NH's"
    );
    // Without --fit the figure is needed; --format belongs to --fit.
    let bare = run(&["wavelength", "--db", dbs, "--campaign", "dia"], d);
    assert_eq!(bare.status.code(), Some(2), "{}", text(&bare.stderr));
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
    let svg = d.join("mc.svg");
    let out = draw("diagram", &db, "mc", &svg, &["--mark-changes"], d);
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
