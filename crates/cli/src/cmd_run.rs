//! `pfrac run`: one scene, one result directory, a progress bar on a terminal.

use crate::BadInput;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pfrac_solver::{output, RunOptions, Scene, Status};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Scene keys (TOML, top level; units ξ, ξ/c_s, μ):
///   material        neo-hookean | saint-venant-kirchhoff | truncated-neo-hookean | linear   [neo-hookean]
///   e_c             strain-energy threshold e_c/μ, Γ0/μξ = 2.86630 e_c, (0,1]              [0.1]
///   w_over_gamma0   loading W/Γ0, (0,20]                                                   [2.0]
///   beta            φ kinetic coefficient β = τc_s/ξ, (0,100]                               [0.3]
///   lx, ly          box in ξ, ≥ 8                                                           [80, 40]
///   h               grid spacing in ξ, [0.02, 0.5]                                          [0.25]
///   t_end           end time in ξ/c_s                                                       [100]
///   seed            seed of the symmetry-breaking noise                                     [1]
///   dt              "auto" or a fixed Δt ≤ the stability limit                              ["auto"]
///   dt_factor       fraction of the stability limit with dt = "auto", (0,1]                 [0.65]
///   seed_length     seed crack length / lx                                                  [1/3]
///   seed_offset     seed crack line y in ξ                                                  [0]
///   noise, noise_band   φ noise amplitude, and half-width (ξ) of its band                   [1e-3, 3]
///   kinetic_term, irreversible, treadmill, freeze_phi   switches                            [true, true, true, false]
///   g_floor         mass floor m ≥ g_floor·A                                                [1e-4]
///   drag_gamma, drag_g_thr   drag on nearly massless nodes (c_s/ξ, mass/area)               [20, 0.05]
///   relax_time      damped relaxation with φ frozen before t = 0, ξ/c_s                     [0]
///   energy_growth_tol   relative total-energy growth that counts as a blow-up               [0.05]
///   [observe] tip_every (steps) [10], v_window (ξ/c_s) [2]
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
}

pub fn main(a: RunArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&a.scene)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    let scene = Scene::from_toml_with_sets(&text, &a.sets)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    pfrac_solver::Setup::new(&scene)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    let mut opts = RunOptions {
        threads: a.threads,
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
    }
    std::fs::create_dir_all(&a.out)?;
    let stream =
        output::TipStream::new(&a.out.join("tip.csv"), 100 * scene.observe.tip_every as u64);
    let out = pfrac_solver::run(&scene, opts, vec![Box::new(stream)])
        .map_err(|e| BadInput(e.to_string()))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    output::write_run_dir(&a.out, &scene, &out.result, &out.tips)?;
    let r = &out.result;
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
