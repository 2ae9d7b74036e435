//! The driver: builds the state from a scene, steps it, tracks the tip and moves the treadmill,
//! keeps the energy ledger, runs the observers on their schedules, and turns a blow-up into a
//! recorded failure instead of a panic.

use crate::material::Material;
use crate::observe::{Observer, Schedule, TipSample, View};
use crate::result::{Observables, RunResult, Status, RESULT_SCHEMA_VERSION};
use crate::scene::{Scene, SceneError};
use crate::setup::Setup;
use crate::state::State;
use crate::stepper::{Failure, StepParams, Stepper};
use crate::tip::find_tip;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The solver's version, part of every job's identity.
pub const SOLVER_VERSION: &str = env!("CARGO_PKG_VERSION");

/// How to run (not what): threads, cancellation, progress.
#[derive(Default)]
pub struct RunOptions {
    /// Worker threads; `None` uses rayon's global pool.
    pub threads: Option<usize>,
    /// Set to stop the run at the next step; it ends `interrupted`.
    pub cancel: Option<Arc<AtomicBool>>,
    /// Called at every tip sample with (t, t_end).
    pub progress: Option<Box<dyn Fn(f64, f64) + Send + Sync>>,
}

/// Everything a run produced.
pub struct RunOutput {
    pub result: RunResult,
    pub tips: Vec<TipSample>,
    pub state: State,
    pub setup: Setup,
}

/// Runs a validated scene to its end with the given observers.
pub fn run(
    scene: &Scene,
    opts: RunOptions,
    observers: Vec<Box<dyn Observer>>,
) -> Result<RunOutput, SceneError> {
    scene.validate()?;
    let setup = Setup::new(scene)?;
    let mut observers = observers;
    observers.splice(0..0, crate::observe::builtin_observers(scene));
    let go = || {
        crate::with_material!(scene.material, |m| drive(
            m, scene, &setup, &opts, observers
        ))
    };
    let out = match opts.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| SceneError::Parse(format!("thread pool: {e}")))?
            .install(go),
        None => go(),
    };
    Ok(out)
}

/// The step parameters a scene implies.
pub fn step_params(scene: &Scene, setup: &Setup) -> StepParams {
    StepParams {
        e_c: scene.e_c,
        kappa: setup.kappa,
        chi: setup.chi,
        dt: setup.dt,
        dt_prev: setup.dt,
        n_sub: setup.n_sub,
        dt_phi_max: setup.dt_phi_max,
        kinetic_term: scene.kinetic_term,
        irreversible: scene.irreversible,
        freeze_phi: scene.freeze_phi,
        g_floor: scene.g_floor,
        drag_gamma: scene.drag_gamma,
        drag_g_thr: scene.drag_g_thr,
        mass_scaling: scene.mass_scaling,
        s_allow: (setup.dt_base / setup.dt).powi(2),
        eps0: setup.eps0,
        damping: 0.0,
    }
}

fn due(s: Schedule, step: u64, t: f64, dt: f64) -> bool {
    match s {
        Schedule::Steps(n) => n > 0 && step % n == 0,
        Schedule::Time(every) => every > 0.0 && (t / every).floor() != ((t - dt) / every).floor(),
    }
}

fn drive<M: Material>(
    mat: M,
    scene: &Scene,
    setup: &Setup,
    opts: &RunOptions,
    mut observers: Vec<Box<dyn Observer>>,
) -> RunOutput {
    let start = Instant::now();
    let grid = crate::grid::Grid::new(setup.nx, setup.ny, scene.h);
    let mut state = State::initial(scene, grid, setup.eps0);
    let params = step_params(scene, setup);
    let mut stepper = Stepper::new(mat, params, grid);

    // Optional damped relaxation with φ frozen: lets the seed open before the clock starts.
    if scene.relax_time > 0.0 {
        let saved = stepper.p;
        stepper.p.freeze_phi = true;
        stepper.p.damping = 4.0 * 2.0 / scene.ly;
        while state.t < scene.relax_time {
            stepper.step(&mut state);
        }
        stepper.p = saved;
        state.t = 0.0;
        state.step = 0;
        state.f.px.fill(0.0);
        state.f.py.fill(0.0);
    }

    let mut tips: Vec<TipSample> = Vec::new();
    let mut dissipated = 0.0;
    let mut drag = 0.0;
    let mut dropped = 0.0;
    // Each treadmill shift appends a pre-strained column of energy W·h, W = L_y·e(H₀).
    let w_per_length =
        grid.ly() * mat.energy(crate::material::Mat2::new(0.0, 0.0, 0.0, setup.eps0));
    let mut injected = 0.0;
    let mut dt_min = setup.dt;
    let dt_wave = grid.h / 5.0f64.sqrt();
    let mut healed = 0u64;
    let mut min_j = f64::INFINITY;
    let mut initial_total: Option<f64> = None;
    let mut failure: Option<(Failure, u64)> = None;
    let mut status = Status::Completed;
    let mut reason: Option<String> = None;
    let tip_every = scene.observe.tip_every as u64;
    let cancel = opts.cancel.clone();

    while state.t < scene.t_end - 0.5 * stepper.p.dt {
        if cancel.as_ref().is_some_and(|c| c.load(Ordering::Relaxed)) {
            status = Status::Interrupted;
            reason = Some("interrupted".into());
            break;
        }
        let st = stepper.step(&mut state);
        dissipated += st.dissipated;
        drag += st.drag;
        healed += st.healed;
        min_j = min_j.min(st.min_j_intact);
        let total = st.elastic + st.kinetic + st.surface + dissipated + drag + dropped - injected;
        // The adaptive step: the fastest wave speeds up by √stiffening where the law stiffens.
        let root = st.stiffening.max(1.0).sqrt();
        let target = match scene.dt {
            crate::scene::Dt::Auto(_) => setup.dt_base / root,
            crate::scene::Dt::Fixed(dt) => dt.min(0.9 * dt_wave / root),
        };
        let dt_now = stepper.p.dt;
        let dt_next = if target < dt_now {
            target
        } else if target > 1.05 * dt_now {
            target.min(1.02 * dt_now)
        } else {
            dt_now
        };
        stepper.p.set_dt(dt_next);
        stepper.p.s_allow = (setup.dt_base / dt_next).powi(2).max(1.0);
        dt_min = dt_min.min(dt_next);
        let total0 = *initial_total.get_or_insert(total);
        if let Some(f) = st.failure.clone() {
            failure = Some((f, state.step));
        } else if !total.is_finite() || total > total0 * (1.0 + scene.energy_growth_tol) {
            failure = Some((
                Failure::EnergyGrowth {
                    total,
                    initial: total0,
                },
                state.step,
            ));
        }
        let sample_now = state.step % tip_every == 0 || failure.is_some();
        if sample_now {
            let tip = find_tip(&grid, &state.f.phi);
            let (x, y) = tip
                .map(|t| (state.lab_x(t.x), t.y))
                .unwrap_or((f64::NAN, f64::NAN));
            let back = tips
                .iter()
                .rev()
                .find(|s| s.t <= state.t - scene.observe.v_window)
                .or(tips.first());
            let v = match back {
                Some(b) if state.t > b.t => (x - b.x_tip) / (state.t - b.t),
                _ => 0.0,
            };
            tips.push(TipSample {
                t: state.t,
                x_tip: x,
                y_tip: y,
                v,
                shift: state.shift,
                elastic: st.elastic,
                kinetic: st.kinetic,
                surface: st.surface,
                dissipated,
                drag,
                dropped,
                injected,
                total,
                min_j: st.min_j,
                healed,
            });
            tracing::debug!(
                t = state.t,
                min_j = st.min_j,
                min_j_cell = ?st.min_j_cell,
                vmax = st.vmax,
                vmax_mass = st.vmax_mass,
                vmax_phi = st.vmax_phi,
                vmax_node = ?st.vmax_node,
                "diagnostics"
            );
            if let Some(p) = &opts.progress {
                p(state.t, scene.t_end);
            }
            if failure.is_none() {
                if let Some(t) = tip {
                    if scene.treadmill {
                        let mut tx = t.x;
                        while tx > 0.5 * grid.lx() + grid.h {
                            dropped += stepper.left_column_energy();
                            injected += w_per_length * grid.h;
                            state.shift_left();
                            tx -= grid.h;
                        }
                    } else if t.x > grid.lx() - 4.0 {
                        reason = Some("tip reached the right edge (treadmill off)".into());
                        break;
                    }
                }
            }
        }
        if let Some((f, _)) = &failure {
            status = Status::Diverged;
            reason = Some(f.to_string());
            break;
        }
        let view = View {
            scene,
            setup,
            state: &state,
            tips: &tips,
        };
        for o in observers.iter_mut() {
            if due(o.schedule(), state.step, state.t, setup.dt) {
                if let Err(e) = o.observe(&view) {
                    tracing::warn!("observer {} failed: {e}", o.name());
                }
            }
        }
    }

    let last = tips.last().copied();
    let mut result = RunResult {
        schema_version: RESULT_SCHEMA_VERSION,
        solver_version: SOLVER_VERSION.to_string(),
        status,
        reason,
        failure_step: failure.as_ref().map(|(_, s)| *s),
        failure_cell: failure.as_ref().and_then(|(f, _)| match f {
            Failure::NonFinite { cell } | Failure::NonPositiveJacobian { cell, .. } => Some(*cell),
            Failure::EnergyGrowth { .. } => None,
        }),
        steps: state.step,
        cells: grid.cells(),
        nx: grid.nx,
        ny: grid.ny,
        wall_seconds: 0.0,
        eps0: setup.eps0,
        gamma0: setup.gamma0,
        dt: setup.dt,
        dt_min,
        n_sub: setup.n_sub,
        t_final: state.t,
        x_tip: last.map(|s| s.x_tip).filter(|x| x.is_finite()),
        y_tip: last.map(|s| s.y_tip).filter(|y| y.is_finite()),
        shift: state.shift,
        min_j,
        healed,
        observables: Observables::default(),
    };
    let view = View {
        scene,
        setup,
        state: &state,
        tips: &tips,
    };
    for o in observers.iter_mut() {
        if let Err(e) = o.finish(&view, &mut result) {
            tracing::warn!("observer {} failed at the end: {e}", o.name());
        }
    }
    result.wall_seconds = start.elapsed().as_secs_f64();
    RunOutput {
        result,
        tips,
        state,
        setup: setup.clone(),
    }
}
