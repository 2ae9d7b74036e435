//! The commands beside `sweep`: `study convergence` and `pfrac run --help`.

use super::*;

#[test]
fn convergence_study_writes_its_report_and_ladder_campaigns() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = d.join("conv.toml");
    std::fs::write(&scene, "lx = 16\nly = 8\nh = 0.5\nt_end = 4\n").unwrap();
    let out = run(
        &[
            "study",
            "convergence",
            scene.to_str().unwrap(),
            "--out",
            "rep",
            "--ladder",
            "h=0.5,0.35",
            "--ladder",
            "box=1,1.5",
        ],
        d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(d.join("rep/report.md")).unwrap();
    assert!(
        md.contains("### Ladder `h`") && md.contains("### Ladder `box`"),
        "{md}"
    );
    assert!(md.contains("Fitted orders"), "{md}");
    let csv = std::fs::read_to_string(d.join("rep/report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    assert!(image::open(d.join("rep/work_precision.png")).is_ok());
    // Each ladder is a campaign that expands to its rungs; the box ladder moves lx, ly and t_end
    // together.
    for (key, n) in [("h", 2), ("box", 2)] {
        let c = Campaign::from_file(&d.join(format!("rep/ladder-{key}.toml"))).unwrap();
        let jobs = expand(&c).unwrap().jobs;
        assert_eq!(jobs.len(), n, "ladder {key}");
        if key == "box" {
            let big = jobs.iter().map(|j| j.scene.ly).fold(0.0, f64::max);
            assert_eq!(big, 12.0);
            let t = jobs.iter().map(|j| j.scene.t_end).fold(0.0, f64::max);
            assert_eq!(t, 6.0);
        }
    }
}

#[test]
fn run_help_lists_every_scene_key() {
    // `pfrac run --help` is where a physicist learns the scene file: every key of a scene must be
    // in it (nested tables by their keys).
    let out = Command::new(pfrac())
        .args(["run", "--help"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let help = text(&out.stdout);
    let v = serde_json::to_value(pfrac_solver::Scene::default()).unwrap();
    let mut missing = vec![];
    for (k, x) in v.as_object().unwrap() {
        let keys: Vec<String> = match x.as_object() {
            Some(t) => t.keys().cloned().collect(),
            None => vec![k.clone()],
        };
        for key in keys {
            if key != "schema_version" && !help.contains(&key) {
                missing.push(key);
            }
        }
    }
    assert!(missing.is_empty(), "not in `pfrac run --help`: {missing:?}");
}
