//! `pfrac run`: one scene, one result directory, a progress bar on a terminal.

use crate::BadInput;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pfrac_solver::simulation::CheckpointPolicy;
use pfrac_solver::{output, Outcome, RunOptions, Scene, Status};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Run one scene and write scene.toml, tip.csv and result.json to --out
#[derive(Args)]
#[command(long_about = long_about())]
pub struct RunArgs {
    /// The scene file (TOML). Unknown keys are refused.
    scene: PathBuf,
    /// Directory for scene.toml, tip.csv and result.json.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (results are bit-identical for any count).
    #[arg(long)]
    threads: Option<usize>,
    /// Override a key: --set w_over_gamma0=2.5 --set observe.tip_every=5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Minutes of wall time between checkpoints (DIR/checkpoint.pfck); 0 turns time-based
    /// checkpoints off. SIGTERM or Ctrl-C stops the run at the next step and writes one too.
    /// Running the same command again resumes from the checkpoint, bit for bit.
    #[arg(long, default_value_t = 10.0)]
    checkpoint_minutes: f64,
    /// Steps between checkpoints; 0 (the default) checkpoints by time only.
    #[arg(long, default_value_t = 0)]
    checkpoint_steps: u64,
    /// Start over: delete OUT/checkpoint.pfck instead of resuming from it. Without it, a
    /// checkpoint this run cannot resume (another scene or solver, or not a checkpoint) is
    /// refused and left alone, never overwritten.
    #[arg(long)]
    fresh: bool,
    /// Snapshots of every field every EVERY (ξ/c_s) and at the end, in OUT/snapshots/.
    #[arg(long, value_name = "EVERY")]
    snapshots: Option<f64>,
    /// Movie frames every EVERY (ξ/c_s) in OUT/movie/, assembled into OUT/movie/movie.gif.
    #[arg(long, value_name = "EVERY")]
    movie: Option<f64>,
    /// The field of the movie: e, log-e, phi, r or j (J = det F).
    #[arg(long, default_value = "e")]
    movie_field: String,
    /// When stderr is not a terminal (nohup, a batch job's log), a line with t, the share done
    /// and the ETA at the start and every this many minutes of wall time; 0 turns it off. On a
    /// terminal a progress bar shows the same.
    #[arg(long, default_value_t = 5.0)]
    progress_minutes: f64,
}

/// What a run writes, after the key table; `--help` prints both.
const RESULT_HELP: &str = "\
result.json: status, and the observables (null where they do not exist): outcome (arrested,
straight, oscillatory, tip-split, inconclusive; null when the run diverged), split_kind,
v_steady, v_onset, wavelength, amplitude, periods, ell_05, ell_03, gamma_measured, distance,
onset_distance, outcome_reason, split, energy, and the [classify] thresholds used. For a
tip-split run, v_steady, v_onset, wavelength, amplitude, periods and onset_distance are those of
the crack before the split (distance is the whole run's).

Pictures on request: --snapshots EVERY writes PNGs of g(φ)e/e_c, log₁₀ of it, φ, the r ≥ 0.5
region and J = det F every EVERY ξ/c_s and at the end into OUT/snapshots/, with trace.png
(v(d), y_tip(x_tip)); --movie EVERY writes frames of --movie-field (e, log-e, phi, r, j) into
OUT/movie/ and movie.gif.";

fn long_about() -> String {
    format!(
        "Run one scene and write scene.toml, tip.csv and result.json to --out\n\n{}\n{RESULT_HELP}",
        crate::scene_keys::help_text()
    )
}

/// With `fresh`, deletes the checkpoint at `path`; otherwise refuses one this scene cannot resume
/// from (bad input, the file untouched), so that a changed default or a typo in `--set` never
/// costs a long run's checkpoint.
fn resumable_or_fresh(scene: &Scene, path: &std::path::Path, fresh: bool) -> anyhow::Result<()> {
    if !path.exists() {
        return Ok(());
    }
    if fresh {
        std::fs::remove_file(path)?;
        return Ok(());
    }
    let bytes = std::fs::read(path)?;
    pfrac_solver::simulation::checkpoint_fits(scene, &bytes).map_err(|e| {
        BadInput(format!(
            "{}: {e}; this run cannot resume from it. Run it with the settings the checkpoint was \
             written with, or add --fresh to delete it and start over",
            path.display()
        ))
    })?;
    Ok(())
}

pub fn main(a: RunArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&a.scene)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    let scene = Scene::from_toml_with_sets(&text, &a.sets)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    pfrac_solver::Setup::new(&scene)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    for (flag, minutes) in [
        ("--progress-minutes", a.progress_minutes),
        ("--checkpoint-minutes", a.checkpoint_minutes),
    ] {
        if !(minutes >= 0.0 && minutes.is_finite()) {
            return Err(BadInput(format!("{flag} {minutes}: allowed ≥ 0")).into());
        }
    }
    let checkpoint =
        (a.checkpoint_minutes > 0.0 || a.checkpoint_steps > 0).then(|| CheckpointPolicy {
            path: a.out.join("checkpoint.pfck"),
            every_steps: a.checkpoint_steps,
            every_seconds: 60.0 * a.checkpoint_minutes,
        });
    // SIGTERM or Ctrl-C: stop at the next step, write the checkpoint (when there is a policy).
    let rt = crate::stop::runtime()?;
    let mut opts = RunOptions {
        threads: a.threads,
        checkpoint,
        cancel: Some(crate::stop::on_signal(&rt)),
        ..Default::default()
    };
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template("{bar:40} t = {msg} [{elapsed_precise} / ETA {eta}]")
                .expect("template"),
        );
        Some(b)
    } else {
        None
    };
    if let Some(b) = bar.clone() {
        opts.progress = Some(Box::new(move |t, t_end| {
            b.set_position((1000.0 * t / t_end) as u64);
            b.set_message(format!("{t:.1}/{t_end}"));
        }));
    } else if a.progress_minutes > 0.0 {
        opts.progress = Some(progress_lines(a.progress_minutes));
    }
    let mut extra: Vec<Box<dyn pfrac_solver::observers::observe::Observer>> = Vec::new();
    for (flag, every) in [("--snapshots", a.snapshots), ("--movie", a.movie)] {
        if let Some(e) = every {
            if !(e > 0.0 && e.is_finite()) {
                return Err(BadInput(format!("{flag} {e}: expected a time > 0 (ξ/c_s)")).into());
            }
        }
    }
    if let Some(every) = a.snapshots {
        extra.push(Box::new(crate::snapshot::SnapshotObserver::new(
            every,
            a.out.join("snapshots"),
        )));
    }
    if let Some(every) = a.movie {
        let field = crate::snapshot::Field::parse(&a.movie_field).ok_or_else(|| {
            BadInput(format!(
                "--movie-field {}: allowed e, log-e, phi, r, j",
                a.movie_field
            ))
        })?;
        extra.push(Box::new(crate::snapshot::MovieObserver::new(
            every,
            field,
            a.out.join("movie"),
        )));
    }
    if let Some(p) = &opts.checkpoint {
        resumable_or_fresh(&scene, &p.path, a.fresh)?;
    }
    std::fs::create_dir_all(&a.out)?;
    extra.push(Box::new(output::TipStream::new(
        &a.out.join("tip.csv"),
        100 * scene.observe.tip_every as u64,
    )));
    let out = pfrac_solver::run(&scene, opts, extra).map_err(|e| BadInput(e.to_string()))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    output::write_run_dir(&a.out, &scene, &out.result, &out.tips)?;
    let r = &out.result;
    if let Some(o) = &r_outcome(&out.result) {
        eprintln!("{o}");
    }
    eprintln!(
        "{}: {} steps, {} cells, {:.1} s, tip at x = {:.2}, y = {:.3}{}",
        r.status.as_str(),
        r.steps,
        r.cells,
        r.wall_seconds,
        r.x_tip.unwrap_or(f64::NAN),
        r.y_tip.unwrap_or(f64::NAN),
        r.reason
            .as_ref()
            .map(|s| format!(" ({s})"))
            .unwrap_or_default()
    );
    Ok(match r.status {
        Status::Completed => ExitCode::SUCCESS,
        Status::Diverged | Status::Interrupted => ExitCode::from(1),
    })
}

/// Progress for a log file: a line at the first tip sample (its t says whether the run resumed)
/// and then every `minutes` of wall time, the ETA from this process's own rate.
fn progress_lines(minutes: f64) -> Box<dyn Fn(f64, f64) + Send + Sync> {
    let every = std::time::Duration::from_secs_f64(60.0 * minutes);
    let start = std::time::Instant::now();
    // (t at the first sample, when the next line is due)
    let due: std::sync::Mutex<Option<(f64, std::time::Instant)>> = std::sync::Mutex::new(None);
    let hms = |s: f64| {
        let s = s.round() as u64;
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    };
    Box::new(move |t, t_end| {
        let now = std::time::Instant::now();
        let mut due = due.lock().unwrap_or_else(|e| e.into_inner());
        let t0 = match *due {
            None => {
                eprintln!("t = {t:.1}/{t_end}: stepping");
                *due = Some((t, now + every));
                return;
            }
            Some((_, next)) if now < next => return,
            Some((t0, _)) => t0,
        };
        *due = Some((t0, now + every));
        let el = (now - start).as_secs_f64();
        let eta = if t > t0 {
            hms(el * (t_end - t) / (t - t0))
        } else {
            "unknown".into()
        };
        eprintln!(
            "t = {t:.1}/{t_end} ({:.0}%), {} in this process, ETA {eta}",
            100.0 * t / t_end,
            hms(el)
        );
    })
}

/// One line on what the run became, for the terminal.
pub(crate) fn r_outcome(r: &pfrac_solver::RunResult) -> Option<String> {
    let o = &r.observables;
    let f = |v: Option<f64>| v.map_or("null".to_string(), |x| format!("{x:.3}"));
    Some(format!(
        "outcome: {}{} ({}); v_steady = {}, amplitude = {}, λ = {}, periods = {}, ℓ0.5 = {}, ℓ0.3 = {}, Γ = {}, d = {}",
        o.outcome.map_or("none", Outcome::as_str),
        o.split_kind.as_ref().map(|k| format!(" {k}")).unwrap_or_default(),
        o.outcome_reason.as_deref()?,
        f(o.v_steady),
        f(o.amplitude),
        f(o.wavelength),
        f(o.periods),
        f(o.ell_05),
        f(o.ell_03),
        f(o.gamma_measured),
        f(o.distance),
    ))
}
