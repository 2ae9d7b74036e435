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
    let go = || {
        crate::with_material!(scene.material, |m| {
            let mut sim = Simulation::new(m, scene.clone(), setup.clone(), observers);
            sim.progress = opts.progress;
            while sim.step() == Control::Continue {
                if opts
                    .cancel
                    .as_ref()
                    .is_some_and(|c| c.load(Ordering::Relaxed))
                {
                    sim.interrupt();
                    break;
                }
            }
            sim.finish()
        })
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
        // The state starts with p at t = 0, not t = −Δt/2: the first kick is a half kick.
        dt_prev: 0.0,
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

/// Whether the run goes on after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    Continue,
    /// Reached t_end, diverged, or the tip reached the edge; call [`Simulation::finish`].
    Stop,
}

/// The energy that left or entered the fields, cumulative (μξ²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ledger {
    pub dissipated: f64,
    pub drag: f64,
    pub dropped: f64,
    pub injected: f64,
}

/// A run in progress: the state, the stepper, the tip log, the ledger and the observers. `run`
/// drives it to the end; benchmarks and checkpoints drive it step by step.
pub struct Simulation<M: Material> {
    pub scene: Scene,
    pub setup: Setup,
    pub state: State,
    pub stepper: Stepper<M>,
    pub tips: Vec<TipSample>,
    pub ledger: Ledger,
    observers: Vec<Box<dyn Observer>>,
    /// Called at every tip sample with (t, t_end).
    pub progress: Option<Box<dyn Fn(f64, f64) + Send + Sync>>,
    /// Elastic energy of one pre-strained column per unit length, W = L_y·e(H₀).
    w_per_length: f64,
    pub dt_min: f64,
    pub healed: u64,
    pub min_j: f64,
    pub initial_total: Option<f64>,
    failure: Option<(Failure, u64)>,
    status: Status,
    reason: Option<String>,
    start: Instant,
}

impl<M: Material> Simulation<M> {
    /// The initial state of the scene, after the optional damped relaxation with φ frozen.
    pub fn new(mat: M, scene: Scene, setup: Setup, observers: Vec<Box<dyn Observer>>) -> Self {
        let start = Instant::now();
        let grid = crate::grid::Grid::new(setup.nx, setup.ny, scene.h);
        let mut state = State::initial(&scene, grid, setup.eps0);
        let mut stepper = Stepper::new(mat, step_params(&scene, &setup), grid);
        if scene.relax_time > 0.0 {
            // Damping near critical for the lowest vertical mode of the strip.
            let saved = stepper.p;
            stepper.p.freeze_phi = true;
            stepper.p.damping = 8.0 / scene.ly;
            while state.t < scene.relax_time {
                stepper.step(&mut state);
            }
            stepper.p = saved;
            stepper.p.dt_prev = 0.0;
            state.t = 0.0;
            state.step = 0;
            state.f.px.fill(0.0);
            state.f.py.fill(0.0);
        }
        let w_per_length =
            grid.ly() * mat.energy(crate::material::Mat2::new(0.0, 0.0, 0.0, setup.eps0));
        Simulation {
            dt_min: setup.dt,
            scene,
            setup,
            state,
            stepper,
            tips: Vec::new(),
            ledger: Ledger::default(),
            observers,
            progress: None,
            w_per_length,
            healed: 0,
            min_j: f64::INFINITY,
            initial_total: None,
            failure: None,
            status: Status::Completed,
            reason: None,
            start,
        }
    }

    /// Stops the run as `interrupted`.
    pub fn interrupt(&mut self) {
        self.status = Status::Interrupted;
        self.reason = Some("interrupted".into());
    }

    /// One step: stepper, ledger, adaptive Δt, blow-up checks, tip and treadmill on schedule,
    /// observers when due.
    pub fn step(&mut self) -> Control {
        if self.status != Status::Completed
            || self.state.t >= self.scene.t_end - 0.5 * self.stepper.p.dt
        {
            return Control::Stop;
        }
        let (scene, setup) = (&self.scene, &self.setup);
        let grid = self.state.grid;
        let st = self.stepper.step(&mut self.state);
        let dt_taken = self.stepper.p.dt;
        let l = &mut self.ledger;
        l.dissipated += st.dissipated;
        l.drag += st.drag;
        self.healed += st.healed;
        self.min_j = self.min_j.min(st.min_j_intact);
        let total =
            st.elastic + st.kinetic + st.surface + l.dissipated + l.drag + l.dropped - l.injected;

        // The adaptive step: the fastest wave speeds up by √stiffening where the law stiffens.
        let root = st.stiffening.max(1.0).sqrt();
        let target = match scene.dt {
            crate::scene::Dt::Auto(_) => setup.dt_base / root,
            crate::scene::Dt::Fixed(dt) => dt.min(0.9 * grid.h / 5.0f64.sqrt() / root),
        };
        let dt_next = if target < dt_taken {
            target
        } else if target > 1.05 * dt_taken {
            target.min(1.02 * dt_taken)
        } else {
            dt_taken
        };
        self.stepper.p.set_dt(dt_next);
        self.stepper.p.s_allow = (setup.dt_base / dt_next).powi(2).max(1.0);
        self.dt_min = self.dt_min.min(dt_next);

        let total0 = *self.initial_total.get_or_insert(total);
        if let Some(f) = st.failure.clone() {
            self.failure = Some((f, self.state.step));
        } else if !total.is_finite() || total > total0 * (1.0 + scene.energy_growth_tol) {
            self.failure = Some((
                Failure::EnergyGrowth {
                    total,
                    initial: total0,
                },
                self.state.step,
            ));
        }
        let state = &mut self.state;
        if state.step % scene.observe.tip_every as u64 == 0 || self.failure.is_some() {
            let tip = find_tip(&grid, &state.f.phi);
            let (x, y) = tip
                .map(|t| (state.lab_x(t.x), t.y))
                .unwrap_or((f64::NAN, f64::NAN));
            let back = self
                .tips
                .iter()
                .rev()
                .find(|s| s.t <= state.t - scene.observe.v_window)
                .or(self.tips.first());
            let v = match back {
                Some(b) if state.t > b.t => (x - b.x_tip) / (state.t - b.t),
                _ => 0.0,
            };
            self.tips.push(TipSample {
                t: state.t,
                x_tip: x,
                y_tip: y,
                v,
                shift: state.shift,
                elastic: st.elastic,
                kinetic: st.kinetic,
                surface: st.surface,
                dissipated: l.dissipated,
                drag: l.drag,
                dropped: l.dropped,
                injected: l.injected,
                total,
                min_j: st.min_j,
                healed: self.healed,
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
            if let Some(p) = &self.progress {
                p(state.t, scene.t_end);
            }
            if let (None, Some(t)) = (&self.failure, tip) {
                if scene.treadmill {
                    let mut tx = t.x;
                    while tx > 0.5 * grid.lx() + grid.h {
                        l.dropped += self.stepper.left_column_energy();
                        l.injected += self.w_per_length * grid.h;
                        state.shift_left();
                        tx -= grid.h;
                    }
                } else if t.x > grid.lx() - 4.0 {
                    self.reason = Some("tip reached the right edge (treadmill off)".into());
                    return Control::Stop;
                }
            }
        }
        if let Some((f, _)) = &self.failure {
            self.status = Status::Diverged;
            self.reason = Some(f.to_string());
            return Control::Stop;
        }
        let view = View {
            scene,
            setup,
            state: &self.state,
            tips: &self.tips,
        };
        for o in self.observers.iter_mut() {
            if due(o.schedule(), self.state.step, self.state.t, dt_taken) {
                if let Err(e) = o.observe(&view) {
                    tracing::warn!("observer {} failed: {e}", o.name());
                }
            }
        }
        Control::Continue
    }

    /// Ends the run: the result, with every observer's fields filled in.
    pub fn finish(mut self) -> RunOutput {
        let (scene, setup, state) = (&self.scene, &self.setup, &self.state);
        let grid = state.grid;
        let last = self.tips.last().copied();
        let failure = &self.failure;
        let mut result = RunResult {
            schema_version: RESULT_SCHEMA_VERSION,
            solver_version: SOLVER_VERSION.to_string(),
            status: self.status,
            reason: self.reason.clone(),
            failure_step: failure.as_ref().map(|(_, s)| *s),
            failure_cell: failure.as_ref().and_then(|(f, _)| match f {
                Failure::NonFinite { cell } | Failure::NonPositiveJacobian { cell, .. } => {
                    Some(*cell)
                }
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
            dt_min: self.dt_min,
            n_sub: setup.n_sub,
            t_final: state.t,
            x_tip: last.map(|s| s.x_tip).filter(|x| x.is_finite()),
            y_tip: last.map(|s| s.y_tip).filter(|y| y.is_finite()),
            shift: state.shift,
            min_j: self.min_j,
            healed: self.healed,
            observables: Observables::default(),
        };
        let view = View {
            scene,
            setup,
            state,
            tips: &self.tips,
        };
        for o in self.observers.iter_mut() {
            if let Err(e) = o.finish(&view, &mut result) {
                tracing::warn!("observer {} failed at the end: {e}", o.name());
            }
        }
        result.wall_seconds = self.start.elapsed().as_secs_f64();
        RunOutput {
            result,
            tips: self.tips,
            state: self.state,
            setup: self.setup,
        }
    }
}
