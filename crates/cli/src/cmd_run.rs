//! `pfrac run`: one scene, one result directory, a progress bar on a terminal.

use crate::BadInput;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pfrac_solver::simulation::CheckpointPolicy;
use pfrac_solver::{output, RunOptions, Scene, Status};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Run one scene and write scene.toml, tip.csv and result.json to --out
///
/// Scene keys (TOML, top level; units ξ, ξ/c_s, μ):
///   material        neo-hookean | saint-venant-kirchhoff | truncated-neo-hookean | linear   [neo-hookean]
///   e_c             strain-energy threshold e_c/μ, Γ0/μξ = 2.86630 e_c, (0,1]              [0.1]
///   w_over_gamma0   loading W/Γ0, (0,20]                                                   [2.0]
///   beta            φ kinetic coefficient β = τc_s/ξ, (0,100]                               [0.3]
///   lx, ly          box in ξ, ≥ 8                                                           [80, 40]
///   h               grid spacing in ξ, [0.02, 0.5]                                          [0.25]
///   t_end           end time in ξ/c_s                                                       [200]
///   seed            seed of the symmetry-breaking noise                                     [1]
///   dt              "auto" or a fixed Δt ≤ the stability limit                              ["auto"]
///   dt_factor       fraction of the stability limit with dt = "auto", (0,1]                 [0.65]
///   seed_length     seed crack length / lx                                                  [1/3]
///   seed_offset     seed crack line y in ξ                                                  [0]
///   seed_kink_angle, seed_kink_length   the seed's last part turned by this angle (degrees)
///                   over this length (ξ): a finite kick of the path                          [0, 5]
///   noise, noise_band   φ noise amplitude, and half-width (ξ) of its band                   [1e-3, 3]
///   kinetic_term, irreversible, treadmill, freeze_phi, mass_scaling   switches  [true, true, true, false, true]
///   irreversible_below   with irreversible: φ may not increase where φ < this          [0.5]
///   g_floor         mass floor m ≥ g_floor·A (broken material keeps this much inertia)      [0.05]
///   svk_j_barrier   SVK only: below J = det F = this a barrier ½·4μ(J_b − J)² resists
///                   crushing (SVK's own stress falls to 0 at J = 0); 0 = the bare law       [0.6]
///   drag_gamma, drag_g_thr   drag on nodes with m/A < g_thr (c_s/ξ, mass/area); off at 0    [0, 0.05]
///   damping         velocity damping of every node, c_s/ξ (an experiment; booked as drag)   [0]
///   sponge_left, sponge_right   absorbing layers (ξ wide) at the left/right edge; off at 0  [0, 0]
///   sponge_rate     their damping rate at the edge, c_s/ξ (energy booked as leaving the box) [1]
///   mass_mix        α: a step from the lumped towards the consistent mass (an experiment)      [0]
///   element         "q1" or "p1-alternating" (triangles, diagonals alternating by row:
///                   the grid-orientation check of docs/validation.md)                       ["q1"]
///   quadrature      "expanded" (acts for neo-hookean on q1, other laws keep the Gauss points:
///                   the quiet far field's cells by the Gauss sum expanded about their centre,
///                   one law evaluation per cell, docs/performance.md) or "gauss" (2×2 Gauss
///                   points in every cell)                                           ["expanded"]
///   grips           "clamped" (u_x = 0 on the top and bottom edges too: the strip holds all
///                   of W) or "sliding" (zero shear traction there, SPEC §4 as written: the
///                   strip holds ≈ 0.77 W, docs/validation.md)                         ["clamped"]
///   relax_time      damped relaxation with φ frozen before t = 0, ξ/c_s                     [0]
///   energy_growth_tol   total-energy growth within 50 ξ/c_s, relative to the initial total,
///                       that counts as a blow-up                                            [0.2]
///   [observe] tip_every (steps) [10], v_window (ξ/c_s) [2],
///             split_every (ξ/c_s; φ-field check for tip splitting, 0 = at the end only) [5],
///             stop_after_split (ξ/c_s; the run ends this long after a split is first seen:
///             the class comes from the crack before it; 0 = run on to t_end) [20],
///             stop_at_grip (ξ; the run ends when broken material comes this close to the
///             top or bottom edge: the strip is cut; 0 = run on) [1],
///             ell_every (ξ/c_s; ℓ samples over the final window, 0 = off) [2],
///             ell_radius, ell_seed_radius (ξ; where the r-region around the tip is sought) [50, 2],
///             ell_phi_min (least φ counted as intact for ℓ) [0.5]
///   [classify] window_fraction (final window / run time) [0.25], v_arrest (c_s) [0.05],
///             min_window_distance (ξ) [26], amp_threshold (ξ) [0.5], hysteresis_fraction [0.5],
///             min_periods [2], min_periods_wavelength [1], gap_factor [1.6],
///             min_branch_length (ξ) [5], asymmetric_min_periods [1]
///
/// result.json: status, and the observables (null where they do not exist): outcome (arrested,
/// straight, oscillatory, tip-split, inconclusive; null when the run diverged), split_kind,
/// v_steady, v_onset, wavelength, amplitude, periods, ell_05, ell_03, gamma_measured, distance,
/// onset_distance, outcome_reason, split, energy, and the [classify] thresholds used. For a
/// tip-split run, v_steady, v_onset, wavelength, amplitude, periods and onset_distance are those of
/// the crack before the split (distance is the whole run's).
///
/// Pictures on request: --snapshots EVERY writes PNGs of g(φ)e/e_c, log₁₀ of it, φ, the r ≥ 0.5
/// region and J = det F every EVERY ξ/c_s and at the end into OUT/snapshots/, with trace.png
/// (v(d), y_tip(x_tip));
/// --movie EVERY writes frames of --movie-field (e, log-e, phi, r, j) into OUT/movie/ and movie.gif.
#[derive(Args)]
#[command(verbatim_doc_comment)]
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
        o.outcome.as_deref().unwrap_or("none"),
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
