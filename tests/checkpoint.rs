//! Checkpoints with real processes: a run killed with SIGKILL and started again resumes from its
//! checkpoint and ends bit for bit as the uninterrupted run, its movie frames and snapshots
//! included; a corrupt or foreign checkpoint is refused and left alone unless `--fresh` asks to
//! start over; `pfrac peek` classifies a checkpoint as if its run ended there and leaves it.

use crate::common::pfrac;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SCENE: &str = "lx = 30\nly = 16\nt_end = 60\nw_over_gamma0 = 2.5\n";

/// The movie and snapshots that the killed-and-resumed run and its clean twin both write.
const PICTURES: [&str; 6] = ["--movie", "5", "--movie-field", "phi", "--snapshots", "10"];

/// `pfrac run SCENE --out OUT`, to add flags to.
fn run_cmd(scene: &Path, out: &Path) -> Command {
    let mut c = Command::new(pfrac());
    c.args([
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    c
}

fn run_to_end(scene: &Path, out: &Path) -> std::process::Output {
    run_to_end_with(scene, out, &[])
}

fn run_to_end_with(scene: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    run_cmd(scene, out)
        .args(["--threads", "1", "--checkpoint-steps", "20"])
        .args(extra)
        .output()
        .expect("pfrac runs")
}

/// The t of the "t = T/T_END: stepping" line a run writes at its first tip sample when stderr is
/// not a terminal.
fn first_progress_t(stderr: &[u8]) -> f64 {
    let err = String::from_utf8_lossy(stderr);
    let line = err
        .lines()
        .find(|l| l.starts_with("t = ") && l.ends_with(": stepping"))
        .unwrap_or_else(|| panic!("no first progress line in: {err}"));
    line["t = ".len()..line.find('/').unwrap()].parse().unwrap()
}

/// result.json without its wall time.
fn result_without_wall(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_seconds");
    v
}

#[test]
fn a_run_killed_twice_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("s.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let clean = tmp.path().join("clean");
    let out = run_to_end_with(&scene, &clean, &PICTURES);
    assert!(out.status.success());
    let clean_start = first_progress_t(&out.stderr);

    let killed = tmp.path().join("killed");
    let ck = killed.join("checkpoint.pfck");
    for round in 0..2 {
        let mut child = run_cmd(&scene, &killed)
            .args(["--threads", "1", "--checkpoint-steps", "20"])
            .args(PICTURES)
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Wait for a (new) checkpoint, let it run on a little, then SIGKILL mid-step.
        let before = std::fs::metadata(&ck).and_then(|m| m.modified()).ok();
        let t0 = Instant::now();
        loop {
            let now = std::fs::metadata(&ck).and_then(|m| m.modified()).ok();
            if now.is_some() && now != before {
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "round {round}: no checkpoint appeared"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(150 * (round + 1)));
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(child.id() as i32),
            nix::sys::signal::Signal::SIGKILL,
        );
        let status = child.wait().unwrap();
        assert!(
            !status.success(),
            "round {round}: the run finished before it was killed"
        );
        assert!(!killed.join("result.json").exists());
    }
    resumes_as_clean(&scene, &killed, &clean, clean_start, &PICTURES);
    assert!(!ck.exists(), "a finished run removes its checkpoint");
    // The frames written before each kill stay, the resumed run adds the rest: the same frames,
    // byte for byte, as the clean run's (a frame counter that restarted at 0 overwrote them).
    // The same holds for the snapshots, numbered by their own counter.
    let pngs = |d: &Path| {
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read(&p).unwrap())
            })
            .collect();
        v.sort();
        v
    };
    let frames = |d: &Path| pngs(&d.join("movie"));
    let (a, b) = (frames(&clean), frames(&killed));
    // A frame each time the clock passes a multiple of 5 ξ/c_s, up to where the run ended.
    let t_final = result_without_wall(&clean)["t_final"].as_f64().unwrap();
    let due = (t_final / 5.0).floor() as usize;
    assert!(due >= 11, "the run ended at t = {t_final}");
    assert_eq!(a.len(), due, "a frame every 5 ξ/c_s to t = {t_final}");
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    assert!(
        a == b,
        "the resumed run's frames differ from the clean run's"
    );
    assert!(killed.join("movie/movie.gif").exists());
    let (a, b) = (
        pngs(&clean.join("snapshots")),
        pngs(&killed.join("snapshots")),
    );
    let looks = a.iter().filter(|f| f.0.starts_with("phi_0")).count();
    assert_eq!(
        looks,
        (t_final / 10.0).floor() as usize,
        "a snapshot every 10 ξ/c_s to t = {t_final}"
    );
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "the resumed run's {name} differs from the clean run's"
        );
    }
}

/// The SIGTERM test's scene: long enough (≈ 6000 steps, seconds) to be stopped halfway.
fn long_scene(tmp: &Path) -> std::path::PathBuf {
    let scene = tmp.join("s.toml");
    std::fs::write(&scene, SCENE.replace("t_end = 60", "t_end = 400")).unwrap();
    scene
}

/// Starts `scene` in `dir` with no checkpoint due, stops it with SIGTERM a while after its first
/// tip sample, and checks that it ended `interrupted` (exit 1) with a checkpoint written.
fn stop_with_sigterm(scene: &Path, dir: &Path) {
    use std::io::{BufRead, Read};
    let mut child = run_cmd(scene, dir)
        .args(["--threads", "1", "--checkpoint-minutes", "1000"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Its first progress line comes at the first tip sample; let it step a while after that.
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.trim_end().ends_with(": stepping") {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "no progress line");
    }
    std::thread::sleep(Duration::from_millis(400));
    assert!(
        !dir.join("checkpoint.pfck").exists(),
        "no checkpoint was due yet"
    );
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .unwrap();
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1), "{rest}");
    assert!(rest.contains("interrupted"), "{rest}");
    assert!(
        dir.join("checkpoint.pfck").exists(),
        "SIGTERM left no checkpoint: {rest}"
    );
}

/// SIGTERM (a batch system's time limit, `kill`) stops `pfrac run` at the next step with its
/// checkpoint written, though none was due (checkpoints every 1000 minutes), and the same command
/// resumes from it to the clean run's result. Without that, the signal would kill the process and
/// lose everything since the last periodic checkpoint.
#[test]
fn sigterm_writes_a_checkpoint_and_the_run_resumes_from_it() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = long_scene(tmp.path());
    let clean = tmp.path().join("clean");
    let out = run_to_end(&scene, &clean);
    assert!(out.status.success());
    let clean_start = first_progress_t(&out.stderr);
    let dir = tmp.path().join("termed");
    stop_with_sigterm(&scene, &dir);
    resumes_as_clean(
        &scene,
        &dir,
        &clean,
        clean_start,
        &["--checkpoint-minutes", "1000"],
    );
}

/// `pfrac peek` of the checkpoint an interrupted run left: the interrupted run's own result.json
/// (its measurements at that step, no class) with the class added, as a completed run; the
/// checkpoint untouched, and a snapshot of the state drawn on request.
#[test]
fn peek_classifies_a_checkpoint_as_if_the_run_ended_there_and_leaves_it() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = long_scene(tmp.path());
    let dir = tmp.path().join("termed");
    stop_with_sigterm(&scene, &dir);
    let ck = dir.join("checkpoint.pfck");
    let before = std::fs::read(&ck).unwrap();
    let pics = tmp.path().join("pics");
    let out = Command::new(pfrac())
        .args(["peek", dir.to_str().unwrap(), "--snapshots"])
        .arg(&pics)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("outcome: "), "{err}");
    assert_eq!(
        std::fs::read(&ck).unwrap(),
        before,
        "peek changed the checkpoint"
    );
    let mut peeked: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut termed = result_without_wall(&dir);
    assert_eq!(termed["status"], "interrupted");
    assert_eq!(peeked["status"], "completed");
    assert!(
        peeked["reason"]
            .as_str()
            .unwrap()
            .starts_with("peeked at t = "),
        "{}",
        peeked["reason"]
    );
    let class = peeked["outcome"].as_str().unwrap().to_string();
    assert!(
        [
            "arrested",
            "straight",
            "oscillatory",
            "tip-split",
            "inconclusive"
        ]
        .contains(&class.as_str()),
        "{class}"
    );
    assert!(peeked["v_steady"].as_f64().unwrap() > 0.0);
    for v in [&mut peeked, &mut termed] {
        // The observables are flattened into result.json's top level.
        let o = v.as_object_mut().unwrap();
        for k in [
            "status",
            "reason",
            "wall_seconds",
            "outcome",
            "split_kind",
            "outcome_reason",
        ] {
            o.remove(k);
        }
    }
    assert_eq!(peeked, termed);
    for f in ["phi_final.png", "e_final.png", "trace.png"] {
        let png = std::fs::read(pics.join(f)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{f}");
    }
    let foreign = tmp.path().join("not-a-checkpoint");
    std::fs::write(&foreign, b"hello").unwrap();
    let out = Command::new(pfrac())
        .args(["peek", foreign.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a pfrac checkpoint"));
}

/// Runs `scene` on to its end in `dir`, which holds a checkpoint: its log's first line (stderr is
/// not a terminal here) must say it took up later than a fresh run's did (`clean_start`), and it
/// must end with the clean run's result.json and tip.csv, bit for bit.
fn resumes_as_clean(scene: &Path, dir: &Path, clean: &Path, clean_start: f64, extra: &[&str]) {
    let out = run_to_end_with(scene, dir, extra);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let resumed_start = first_progress_t(&out.stderr);
    assert!(
        resumed_start > clean_start,
        "resumed at t = {resumed_start}, a fresh run's first line is at t = {clean_start}"
    );
    assert_eq!(result_without_wall(clean), result_without_wall(dir));
    assert_eq!(
        std::fs::read_to_string(clean.join("tip.csv")).unwrap(),
        std::fs::read_to_string(dir.join("tip.csv")).unwrap()
    );
}

/// A checkpoint the run cannot resume is refused (exit 2, the reason and the cure named) and left
/// byte for byte as it was; with `--fresh` the run deletes it and ends as a clean run does.
fn refused_then_fresh(scene: &Path, dir: &Path, clean: &Path, name: &str, why: &str) {
    let ck = dir.join("checkpoint.pfck");
    let before = std::fs::read(&ck).unwrap();
    let out = run_to_end(scene, dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    assert!(
        err.contains(why) && err.contains("--fresh"),
        "{name}: {err}"
    );
    assert_eq!(
        std::fs::read(&ck).unwrap(),
        before,
        "{name}: the checkpoint was touched"
    );
    assert!(!dir.join("result.json").exists(), "{name}");
    let out = run_to_end_with(scene, dir, &["--fresh"]);
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        result_without_wall(clean),
        result_without_wall(dir),
        "{name}"
    );
}

#[test]
fn corrupt_or_foreign_checkpoints_are_refused_and_kept_unless_fresh() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("s.toml");
    std::fs::write(&scene, "lx = 20\nly = 10\nt_end = 2\n").unwrap();
    let clean = tmp.path().join("clean");
    assert!(run_to_end(&scene, &clean).status.success());
    for (name, bytes, why) in [
        (
            "garbage",
            b"not a checkpoint".to_vec(),
            "not a pfrac checkpoint",
        ),
        (
            "truncated",
            b"PFRACCKP\x01\0\0\0\xff\xff".to_vec(),
            "not a pfrac checkpoint",
        ),
    ] {
        let dir = tmp.path().join(name);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("checkpoint.pfck"), bytes).unwrap();
        refused_then_fresh(&scene, &dir, &clean, name, why);
    }
    // A checkpoint of another scene (other W/Γ0), left by a run that was killed.
    let other = tmp.path().join("other.toml");
    std::fs::write(&other, "lx = 20\nly = 10\nt_end = 2\nw_over_gamma0 = 2.2\n").unwrap();
    let dir = tmp.path().join("foreign");
    let mut child = run_cmd(&other, &dir)
        .args(["--checkpoint-steps", "5"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !dir.join("checkpoint.pfck").exists() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        dir.join("checkpoint.pfck").exists(),
        "the other scene left no checkpoint"
    );
    refused_then_fresh(
        &scene,
        &dir,
        &clean,
        "foreign",
        "checkpoint is of another scene (w_over_gamma0: 2.2 → 2.0)",
    );
}
