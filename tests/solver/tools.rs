//! What the repository ships around the solver: the committed scene and campaign files, and
//! `pfrac bench`.

use super::*;

#[test]
fn committed_scene_files_parse_and_validate() {
    // The scene and campaign files under sweeps/ are run by hand from the docs, and demo.toml by
    // the README's main job: they must stay valid as keys change. A file with a `[scene]` table
    // (and `[axes]`, where it has several jobs) is a campaign: every job of it must expand.
    // stability.toml is a suite (`[[case]]`), which `pfrac study stability` reads.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sweeps");
    let mut n = 0;
    for dir in [".", "convergence", "validation", "paper"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap().flatten() {
            let p = e.path();
            if p.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            let table = text.parse::<toml::Table>().unwrap();
            if table.contains_key("case") {
                continue;
            }
            if table.contains_key("scene") || table.contains_key("axes") {
                let c = pfrac_sweep::Campaign::from_file(&p)
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                let jobs = pfrac_sweep::expand(&c)
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
                    .jobs;
                assert_eq!(jobs.len(), c.size(), "{}", p.display());
                continue;
            }
            let scene = Scene::from_toml_with_sets(&text, &[])
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            scene
                .validate()
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 9, "found only {n} scene files");
}

/// `pfrac bench` (issue 6) prints one JSON line per material and thread count with the fields the
/// issue names, and refuses to report a run that stopped before its timed steps were done (each
/// step after the stop returns at once: the figure would be the speed of doing nothing).
#[test]
fn bench_prints_one_line_per_case_and_never_times_a_stopped_run() {
    let bench = |extra: &[&str]| {
        std::process::Command::new(crate::common::pfrac())
            .args(["bench", "--material", "nh", "--material", "linear"])
            .args(["--threads", "1", "--nx", "33", "--ny", "33"])
            .args([
                "--steps",
                "5",
                "--repeats",
                "2",
                "--warmup",
                "1",
                "--no-stream",
                "--no-peak",
            ])
            .args(extra)
            .output()
            .expect("pfrac runs")
    };
    let out = bench(&[]);
    assert!(out.status.success(), "{}", crate::common::text(&out.stderr));
    let lines: Vec<serde_json::Value> = crate::common::text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert_eq!(lines.len(), 2);
    // The default expansion is named where it acts (NH on Q1), and only there.
    for ((l, m), q) in lines
        .iter()
        .zip(["neo-hookean", "linear"])
        .zip(["expanded", "gauss"])
    {
        assert_eq!(l["material"], m);
        assert_eq!(l["quadrature"], q, "the default, {m}");
        assert_eq!(
            (l["threads"].as_u64(), l["nx"].as_u64()),
            (Some(1), Some(33))
        );
        assert_eq!((l["ny"].as_u64(), l["steps"].as_u64()), (Some(33), Some(5)));
        let (s, rate) = (
            l["seconds"].as_f64().unwrap(),
            l["mcells_per_s"].as_f64().unwrap(),
        );
        assert!(
            s > 0.0 && (rate - 32.0 * 32.0 * 5.0 / s / 1e6).abs() < 1e-9 * rate,
            "{l}"
        );
    }
    // The Gauss points on request, for every law.
    let out = bench(&["--set", "quadrature=gauss"]);
    assert!(out.status.success(), "{}", crate::common::text(&out.stderr));
    let q: Vec<String> = crate::common::text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["quadrature"].to_string())
        .collect();
    assert_eq!(q, ["\"gauss\"", "\"gauss\""]);
    // t_end inside the timed steps: refused, with when and why.
    let out = bench(&["--set", "t_end=1.2"]);
    let err = crate::common::text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("the run stopped at t = 1.2 (t_end)"), "{err}");
    assert!(out.stdout.is_empty(), "no figure for a stopped run");
}
/// `pfrac bench --scene FILE --pair-uniform` steps a graded scene and the same on uniform rows,
/// one line each and their ratios, with the lane throughputs and each line's arithmetic bound;
/// `--pair-set` pairs it with itself under other settings; the built-in box checks `--set` keys
/// against the box it runs (a band wider than the default 40 ξ box allows is fine in a taller
/// one).
#[test]
fn bench_pairs_a_graded_scene_with_its_uniform_rows() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("graded.toml");
    std::fs::write(
        &file,
        "lx = 30.0\nly = 40.0\nh = 0.5\nh_far = 1.0\ngrading = 1.1\nfine_band = 10.0\n\
         w_over_gamma0 = 2.5\nt_end = 800.0\n",
    )
    .unwrap();
    let run = |args: &[&str]| {
        let out = std::process::Command::new(crate::common::pfrac())
            .arg("bench")
            .args(["--threads", "1", "--steps", "3", "--repeats", "2"])
            .args(["--warmup", "0.5", "--no-stream"])
            .args(args)
            .output()
            .expect("pfrac runs");
        assert!(out.status.success(), "{}", crate::common::text(&out.stderr));
        crate::common::text(&out.stdout)
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("a JSON line"))
            .collect::<Vec<_>>()
    };
    let lines = run(&["--scene", file.to_str().unwrap(), "--pair-uniform"]);
    assert_eq!(lines.len(), 4, "{lines:?}");
    let peak = &lines[0]["lane_ops_per_s"];
    for k in ["add", "mul", "add_mul", "div", "sqrt"] {
        assert!(peak[k].as_f64().unwrap() > 1e6, "{peak}");
    }
    let (g, u, r) = (&lines[1], &lines[2], &lines[3]);
    assert_eq!(
        (g["variant"].as_str(), u["variant"].as_str()),
        (Some("graded"), Some("uniform"))
    );
    let cells = |l: &serde_json::Value| l["cells"].as_f64().unwrap();
    assert_eq!(cells(u), 60.0 * 80.0);
    assert!(cells(g) < cells(u), "{g}");
    assert_eq!(r["cells"].as_f64(), Some(cells(u) / cells(g)));
    for l in [g, u] {
        let per_time = l["wall_s_per_time"].as_f64().unwrap();
        assert_eq!(l["wall_s_to_t_end"].as_f64(), Some(per_time * 800.0));
        let share = l["share_of_bound"].as_f64().unwrap();
        assert!(share > 0.0 && share < 1.5, "{l}");
    }
    // `--pair-set`: any setting against the scene as it is, here the band's width.
    let lines = run(&[
        "--scene",
        file.to_str().unwrap(),
        "--no-peak",
        "--pair-set",
        "fine_band=5",
    ]);
    assert_eq!(lines.len(), 3, "{lines:?}");
    let (b, n, r) = (&lines[0], &lines[1], &lines[2]);
    assert_eq!(
        (
            b["variant"].as_str(),
            n["variant"].as_str(),
            r["pair"].as_str()
        ),
        (Some("base"), Some("set"), Some("set/base"))
    );
    assert!(cells(n) < cells(b), "a narrower band: {n}");
    assert_eq!(r["cells"].as_f64(), Some(cells(n) / cells(b)));
    // A 25 ξ band needs ly ≥ 58 at h_far 1 (ly/2 − 4 h_far ≥ 25): refused against the default box, not in this one.
    let lines = run(&[
        "--material",
        "nh",
        "--nx",
        "41",
        "--ny",
        "281",
        "--no-peak",
        "--set",
        "h_far=1",
        "--set",
        "grading=1.1",
        "--set",
        "fine_band=25",
    ]);
    assert_eq!(lines.len(), 1);
    assert!(cells(&lines[0]) < 40.0 * 280.0, "graded: {}", lines[0]);
}
