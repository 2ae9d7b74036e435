//! The driver: builds the state from a scene, steps it, tracks the tip and moves the treadmill,
//! keeps the energy ledger, runs the observers on their schedules, and turns a blow-up into a
//! recorded failure instead of a panic.
//!
//! Over 800 lines, and not split, on purpose: [`Simulation`]'s step, its checkpoint save and its
//! restore must name the same state in the same order, and are checked by reading them side by
//! side; split into files they would drift apart unseen.

use crate::checkpoint::CheckpointError;
use crate::model::discretisation::Quadrature;
use crate::model::error::SceneError;
use crate::model::material::Material;
use crate::model::scene::Scene;
use crate::model::setup::Setup;
use crate::numerics::state::State;
use crate::numerics::stepper::{Failure, StepParams, Stepper};
use crate::observers::observe::{Observer, Schedule, TipSample, View};
use crate::observers::result::{Observables, RunResult, Status, RESULT_SCHEMA_VERSION};
use crate::observers::tip::find_tip;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The solver's version, the crate's: written into every result and every stored campaign, and
/// bumped when a default changes ([`crate::model::upgrade::CHANGED_DEFAULTS`]).
pub const SOLVER_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The version of what a canonical scene computes: part of every job's key and every
/// checkpoint's identity, so that a result or a checkpoint is reused only by a build that would
/// compute the same from the same scene. It changes when the numerics or the observers do (the
/// same canonical scene would give another result), and not when a default does: a changed
/// default changes the canonical form of the scenes that leave the key out, and the stored
/// forms of before say what they meant ([`crate::Scene::upgrade_canonical`]), so a store's
/// campaigns resume across such a version. Every uniform scene but TNH's computes what 0.1.0 did.
pub const RESULTS_VERSION: &str = "0.1.0";

/// The results version of one scene: [`RESULTS_VERSION`], except where what the scene computes
/// changed since, so that a result or checkpoint of an earlier build is never reused for it:
/// TNH's polynomial is taken in the stretch from 0.3.0 on, and from 0.5.0 on graded rows draw
/// the seed's noise by the uniform grid's row numbers and the expanded quadrature acts in their
/// stretched cells (CHANGELOG.md).
pub fn results_version(scene: &Scene) -> &'static str {
    if scene.graded() {
        return "0.5.0";
    }
    match scene.material {
        crate::model::material::MaterialKind::TruncatedNeoHookean => "0.3.0",
        _ => RESULTS_VERSION,
    }
}

/// How to run (not what): threads, cancellation, progress.
#[derive(Default)]
pub struct RunOptions {
    /// Worker threads; `None` uses rayon's global pool.
    pub threads: Option<usize>,
    /// Set to stop the run at the next step; it ends `interrupted`.
    pub cancel: Option<Arc<AtomicBool>>,
    /// Called at every tip sample with (t, t_end).
    pub progress: Option<Box<dyn Fn(f64, f64) + Send + Sync>>,
    /// Write checkpoints, and resume from the file when it holds one of this scene.
    pub checkpoint: Option<CheckpointPolicy>,
}

/// Where and how often a run writes its checkpoint.
#[derive(Clone, Debug)]
pub struct CheckpointPolicy {
    pub path: std::path::PathBuf,
    /// Every so many steps (0: never by steps).
    pub every_steps: u64,
    /// Every so many seconds of wall time (0: never by time).
    pub every_seconds: f64,
}

/// Everything a run produced.
pub struct RunOutput {
    pub result: RunResult,
    pub tips: Vec<TipSample>,
    pub state: State,
    pub setup: Setup,
}

/// Runs a validated scene to its end with the scene's built-in observers and `extra` ones; with a
/// checkpoint policy it resumes from the checkpoint file when that holds this scene (and warns
/// and starts afresh when it holds anything else).
pub fn run(
    scene: &Scene,
    opts: RunOptions,
    extra: Vec<Box<dyn Observer>>,
) -> Result<RunOutput, SceneError> {
    scene.validate()?;
    let setup = Setup::new(scene)?;
    let mut observers = crate::observers::builtin_observers(scene);
    observers.extend(extra);
    let go = || {
        crate::with_material!(scene.law(), |m| {
            let policy = opts.checkpoint.clone();
            let restored = policy.as_ref().filter(|p| p.path.exists()).and_then(|p| {
                let restore = std::fs::read(&p.path)
                    .map_err(|e| e.to_string())
                    .and_then(|bytes| {
                        Simulation::restore(m, scene.clone(), setup.clone(), &bytes)
                            .map_err(|e| e.to_string())
                    });
                match restore {
                    Ok(sim) => Some(sim),
                    Err(e) => {
                        tracing::warn!(
                            "checkpoint {}: {e}; starting from scratch",
                            p.path.display()
                        );
                        None
                    }
                }
            });
            let mut sim = match restored {
                Some(mut sim) => match sim.attach_restored(observers, true) {
                    Ok(()) => sim,
                    Err(e) => {
                        tracing::warn!("checkpoint observers: {e}; starting from scratch");
                        let observers = sim.take_observers();
                        Simulation::new(m, scene.clone(), setup.clone(), observers)
                    }
                },
                None => Simulation::new(m, scene.clone(), setup.clone(), observers),
            };
            sim.progress = opts.progress;
            let mut last_save = (Instant::now(), sim.state.step);
            let save = |sim: &Simulation<_>, p: &CheckpointPolicy| {
                if let Some(dir) = p.path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    let _ = std::fs::create_dir_all(dir);
                }
                if let Err(e) = crate::output::write_atomic(&p.path, &sim.checkpoint()) {
                    tracing::warn!("checkpoint {}: {e}", p.path.display());
                }
            };
            while sim.step() == Control::Continue {
                if opts
                    .cancel
                    .as_ref()
                    .is_some_and(|c| c.load(Ordering::Relaxed))
                {
                    sim.interrupt();
                    break;
                }
                if let Some(p) = &policy {
                    let by_steps =
                        p.every_steps > 0 && sim.state.step >= last_save.1 + p.every_steps;
                    let by_time = p.every_seconds > 0.0
                        && last_save.0.elapsed().as_secs_f64() >= p.every_seconds;
                    if by_steps || by_time {
                        save(&sim, p);
                        last_save = (Instant::now(), sim.state.step);
                    }
                }
            }
            if let Some(p) = &policy {
                // An interrupted run keeps its checkpoint to resume from; a finished one has no
                // further use for it.
                if sim.status == Status::Interrupted {
                    save(&sim, p);
                } else {
                    let _ = std::fs::remove_file(&p.path);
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
        phi_scheme: scene.phi_scheme,
        kinetic_term: scene.kinetic_term,
        irreversible_below: if scene.irreversible {
            scene.irreversible_below
        } else {
            0.0
        },
        freeze_phi: scene.freeze_phi,
        g_floor: scene.g_floor,
        phi_active: 1.0 - scene.phi_tail,
        phi_still: scene.phi_still,
        drag_gamma: scene.drag_gamma,
        drag_g_thr: scene.drag_g_thr,
        mass_scaling: scene.mass_scaling,
        s_allow: (setup.dt_base / setup.dt).powi(2),
        eps0: setup.eps0,
        damping: scene.damping,
        mass_mix: scene.mass_mix,
        element: scene.element,
        grips: scene.grips,
        quadrature: if scene.expands() {
            Quadrature::Expanded
        } else {
            Quadrature::Gauss
        },
    }
}

fn due(s: Schedule, step: u64, t: f64, dt: f64) -> bool {
    match s {
        Schedule::Steps(n) => n > 0 && step.is_multiple_of(n),
        Schedule::Time(every) => every > 0.0 && (t / every).floor() != ((t - dt) / every).floor(),
    }
}

/// Whether the run goes on after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    Continue,
    /// Reached t_end, diverged, the tip reached the edge, or an observer ended the run (a split
    /// seen); call [`Simulation::finish`].
    Stop,
}

/// The energy that left or entered the fields, cumulative (μξ²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ledger {
    pub dissipated: f64,
    pub drag: f64,
    /// Energy that left the box: with the columns the treadmill drops, and into the sponges.
    pub dropped: f64,
    pub injected: f64,
}

/// The window (ξ/c_s) over which the total energy may grow by at most `energy_growth_tol` of the
/// initial total before the run counts as blown up.
pub const ENERGY_WINDOW: f64 = 50.0;

/// Whether the total energy `total` at time `t` has grown by more than `tol`·|total0| since the
/// tip sample ENERGY_WINDOW earlier (since the start, early on), or is not finite. A blow-up grows
/// fast; a long run's slow drift (a few % of W per unit advance) would add up past any tolerance
/// measured from the start.
pub fn energy_blew_up(tips: &[TipSample], t: f64, total: f64, total0: f64, tol: f64) -> bool {
    let k = tips.partition_point(|s| s.t <= t - ENERGY_WINDOW);
    let reference = if k == 0 { total0 } else { tips[k - 1].total };
    !total.is_finite() || total - reference > tol * total0.abs()
}

/// The damping rate of each node column from the scene's sponges (empty when there are none):
/// σ(x) = rate·((w − d)/w)² at distance d < w from the left or right edge.
pub fn sponge_profile(scene: &Scene, grid: crate::numerics::grid::Grid) -> Vec<f64> {
    if scene.sponge_left <= 0.0 && scene.sponge_right <= 0.0 {
        return Vec::new();
    }
    let ramp = |d: f64, w: f64| {
        if w > 0.0 && d < w {
            scene.sponge_rate * ((w - d) / w).powi(2)
        } else {
            0.0
        }
    };
    (0..grid.nx)
        .map(|i| {
            let x = grid.x(i);
            ramp(x, scene.sponge_left).max(ramp(grid.lx() - x, scene.sponge_right))
        })
        .collect()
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
    /// Wall seconds spent before the last resume.
    wall_before: f64,
    /// Observer state read from a checkpoint, applied once the observers are attached.
    pending_observer_state: Option<Vec<u8>>,
}

impl<M: Material> Simulation<M> {
    /// The initial state of the scene, after the optional damped relaxation with φ frozen.
    pub fn new(mat: M, scene: Scene, setup: Setup, observers: Vec<Box<dyn Observer>>) -> Self {
        Self::build(mat, scene, setup, observers, true)
    }

    fn build(
        mat: M,
        scene: Scene,
        setup: Setup,
        observers: Vec<Box<dyn Observer>>,
        relax: bool,
    ) -> Self {
        let start = Instant::now();
        let grid = match &setup.rows {
            None => crate::numerics::grid::Grid::new(setup.nx, setup.ny, scene.h),
            Some(y) => crate::numerics::grid::Grid::with_rows(setup.nx, scene.h, y.clone()),
        };
        let mut state = State::initial(&scene, grid, setup.eps0);
        let mut stepper = Stepper::new(mat, step_params(&scene, &setup), grid);
        stepper.sponge = sponge_profile(&scene, grid);
        if relax && scene.relax_time > 0.0 {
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
            grid.ly() * mat.energy(crate::tensor::Mat2::new(0.0, 0.0, 0.0, setup.eps0));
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
            wall_before: 0.0,
            pending_observer_state: None,
        }
    }

    fn take_observers(&mut self) -> Vec<Box<dyn Observer>> {
        std::mem::take(&mut self.observers)
    }

    /// Identity of the run a checkpoint belongs to: the canonical scene and [`results_version`].
    fn identity(scene: &Scene) -> String {
        format!("{}\n{}", scene.canonical_json(), results_version(scene))
    }

    /// The full state as a checkpoint file (see [`crate::checkpoint`]).
    pub fn checkpoint(&self) -> Vec<u8> {
        use crate::checkpoint::Writer;
        let mut w = Writer::default();
        w.str(&Self::identity(&self.scene));
        let s = &self.state;
        w.u64(s.grid.nx as u64);
        w.u64(s.grid.ny as u64);
        w.f64(s.t);
        w.u64(s.step);
        w.u64(s.shift);
        for f in [&s.f.ux, &s.f.uy, &s.f.px, &s.f.py, &s.f.phi, &s.f.mass] {
            w.f64s(f);
        }
        let p = &self.stepper.p;
        w.f64(p.dt);
        w.f64(p.dt_prev);
        w.u64(p.n_sub as u64);
        w.f64(p.s_allow);
        let l = &self.ledger;
        for v in [
            l.dissipated,
            l.drag,
            l.dropped,
            l.injected,
            self.dt_min,
            self.min_j,
        ] {
            w.f64(v);
        }
        w.u64(self.healed);
        w.u64(self.initial_total.is_some() as u64);
        w.f64(self.initial_total.unwrap_or(0.0));
        w.f64(self.wall_before + self.start.elapsed().as_secs_f64());
        w.u64(self.tips.len() as u64);
        for t in &self.tips {
            t.save(&mut w);
        }
        let mut obs = Writer::default();
        obs.u64(self.observers.len() as u64);
        for o in &self.observers {
            obs.str(o.name());
            let mut one = Writer::default();
            o.save(&mut one);
            obs.bytes(&one.buf);
        }
        w.bytes(&obs.buf);
        crate::checkpoint::seal(&w.buf)
    }

    /// A run rebuilt from a checkpoint of this scene; its observers' state is applied when they
    /// are attached. Any mismatch is an error, never a silent load.
    pub fn restore(
        mat: M,
        scene: Scene,
        setup: Setup,
        file: &[u8],
    ) -> Result<Self, CheckpointError> {
        let body = crate::checkpoint::unseal(file)?;
        let mut r = crate::checkpoint::Reader::new(body);
        check_identity(&scene, &mut r)?;
        let mut sim = Self::build(mat, scene, setup, Vec::new(), false);
        let (nx, ny) = (r.u64()? as usize, r.u64()? as usize);
        if (nx, ny) != (sim.state.grid.nx, sim.state.grid.ny) {
            return Err(CheckpointError::Shape(format!("grid {nx}×{ny}")));
        }
        let s = &mut sim.state;
        s.t = r.f64()?;
        s.step = r.u64()?;
        s.shift = r.u64()?;
        for f in [
            &mut s.f.ux,
            &mut s.f.uy,
            &mut s.f.px,
            &mut s.f.py,
            &mut s.f.phi,
            &mut s.f.mass,
        ] {
            r.f64s_into(f)?;
        }
        let p = &mut sim.stepper.p;
        p.dt = r.f64()?;
        p.dt_prev = r.f64()?;
        p.n_sub = r.u64()? as usize;
        p.s_allow = r.f64()?;
        let l = &mut sim.ledger;
        l.dissipated = r.f64()?;
        l.drag = r.f64()?;
        l.dropped = r.f64()?;
        l.injected = r.f64()?;
        sim.dt_min = r.f64()?;
        sim.min_j = r.f64()?;
        sim.healed = r.u64()?;
        let has_total = r.u64()? == 1;
        let total = r.f64()?;
        sim.initial_total = has_total.then_some(total);
        sim.wall_before = r.f64()?;
        let n = r.u64()? as usize;
        sim.tips = (0..n)
            .map(|_| TipSample::load(&mut r))
            .collect::<Result<_, _>>()?;
        sim.pending_observer_state = Some(r.bytes()?.to_vec());
        Ok(sim)
    }

    /// Attaches `observers` to a run rebuilt by [`Simulation::restore`] and applies the state saved
    /// for them. `strict` (a resumed run): the observers saved, in their order. Not strict
    /// ([`peek`]): each attached observer takes the state saved under its name, a fresh one keeps
    /// its initial state, and saved ones not attached (a run's snapshots or movie) are skipped.
    fn attach_restored(
        &mut self,
        observers: Vec<Box<dyn Observer>>,
        strict: bool,
    ) -> Result<(), CheckpointError> {
        self.observers = observers;
        let bytes = self.pending_observer_state.take().unwrap_or_default();
        let mut r = crate::checkpoint::Reader::new(&bytes);
        let n = r.u64()? as usize;
        if strict && n != self.observers.len() {
            return Err(CheckpointError::Shape(format!(
                "{n} observers saved, {} now",
                self.observers.len()
            )));
        }
        let mut saved = Vec::with_capacity(n);
        for _ in 0..n {
            saved.push((r.str()?, r.bytes()?));
        }
        for (k, o) in self.observers.iter_mut().enumerate() {
            let state = if strict {
                let (name, state) = (&saved[k].0, saved[k].1);
                if name != o.name() {
                    return Err(CheckpointError::Shape(format!(
                        "observer {name} saved where {} is",
                        o.name()
                    )));
                }
                Some(state)
            } else {
                saved.iter().find(|(name, _)| name == o.name()).map(|s| s.1)
            };
            if let Some(state) = state {
                o.load(&mut crate::checkpoint::Reader::new(state))?;
            }
        }
        Ok(())
    }

    /// Stops the run as `interrupted`.
    pub fn interrupt(&mut self) {
        self.status = Status::Interrupted;
        self.reason = Some("interrupted".into());
    }

    /// One step: stepper, ledger, adaptive Δt, blow-up checks, tip and treadmill on schedule,
    /// observers when due.
    pub fn step(&mut self) -> Control {
        // A reason on a completed run ends it early for good (the tip at the edge, a split seen).
        if self.status != Status::Completed
            || self.reason.is_some()
            || self.state.t >= self.scene.t_end - 0.5 * self.stepper.p.dt
        {
            return Control::Stop;
        }
        let (scene, setup) = (&self.scene, &self.setup);
        let grid = self.state.grid;
        // The cell measurements (energies, min J, the blow-up checks) are taken on the steps
        // that log the tip, which need them, and on the last steps (t + 1.6 Δt ≥ t_end covers
        // the last one whatever the adaptive Δt does next), so that even a run shorter than
        // tip_every steps has measured its cells; a NaN or an inverted cell persists, so a
        // blow-up is still caught within tip_every steps.
        let tip_step = (self.state.step + 1).is_multiple_of(scene.observe.tip_every as u64);
        let near_end = self.state.t + 1.6 * self.stepper.p.dt >= scene.t_end;
        self.stepper.measure = tip_step || near_end;
        let st = self.stepper.step(&mut self.state);
        let dt_taken = self.stepper.p.dt;
        let l = &mut self.ledger;
        l.dissipated += st.dissipated;
        l.drag += st.drag;
        l.dropped += st.absorbed;
        self.healed += st.healed;
        self.min_j = self.min_j.min(st.min_j_intact);
        let total =
            st.elastic + st.kinetic + st.surface + l.dissipated + l.drag + l.dropped - l.injected;

        // The adaptive step: the fastest wave speeds up by √stiffening where the law stiffens.
        let root = st.stiffening.max(1.0).sqrt();
        let target = match scene.dt {
            crate::model::scene::Dt::Auto(_) => setup.dt_base / root,
            crate::model::scene::Dt::Fixed(dt) => {
                dt.min(0.9 * grid.h_min() / setup.wave_factor / root)
            }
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

        if let Some(f) = st.failure.clone() {
            self.failure = Some((f, self.state.step));
        } else if tip_step {
            let total0 = *self.initial_total.get_or_insert(total);
            let tol = scene.energy_growth_tol;
            if energy_blew_up(&self.tips, self.state.t, total, total0, tol) {
                self.failure = Some((
                    Failure::EnergyGrowth {
                        total,
                        initial: total0,
                    },
                    self.state.step,
                ));
            }
        }
        let state = &mut self.state;
        if tip_step || self.failure.is_some() {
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
        let mut ran = false;
        for o in self.observers.iter_mut() {
            if due(o.schedule(), self.state.step, self.state.t, dt_taken) {
                ran = true;
                if let Err(e) = o.observe(&view) {
                    tracing::warn!("observer {} failed: {e}", o.name());
                }
            }
        }
        if ran {
            if let Some(why) = self.observers.iter().find_map(|o| o.stop(&view)) {
                tracing::info!("{why}");
                self.reason = Some(why);
                return Control::Stop;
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
        result.wall_seconds = self.wall_before + self.start.elapsed().as_secs_f64();
        RunOutput {
            result,
            tips: self.tips,
            state: self.state,
            setup: self.setup,
        }
    }
}

/// What the run a checkpoint holds would report if it ended now: rebuilt from the file (for the
/// scene inside it), with the scene's built-in observers and `extra` ones attached, and finished
/// as completed at the checkpoint's time, so that the classifier gives the outcome of the trace
/// so far and the split observer looks at the φ field as it is. The file is only read: the run
/// goes on from it as before.
pub fn peek(file: &[u8], extra: Vec<Box<dyn Observer>>) -> Result<RunOutput, CheckpointError> {
    let scene = checkpoint_scene(file)?;
    let setup = Setup::new(&scene).map_err(|e| CheckpointError::Shape(e.to_string()))?;
    let mut observers = crate::observers::builtin_observers(&scene);
    observers.extend(extra);
    Ok(crate::with_material!(scene.law(), |m| {
        let mut sim = Simulation::restore(m, scene.clone(), setup.clone(), file)?;
        sim.attach_restored(observers, false)?;
        sim.reason = Some(format!(
            "peeked at t = {:.2} of t_end {}",
            sim.state.t, scene.t_end
        ));
        sim.finish()
    }))
}

/// The scene a checkpoint was written for, from its identity, in this pfrac's form
/// ([`Scene::from_canonical_json`]).
fn checkpoint_scene(file: &[u8]) -> Result<Scene, CheckpointError> {
    let body = crate::checkpoint::unseal(file)?;
    let (scene, _version) = read_identity(&mut crate::checkpoint::Reader::new(body))?;
    Scene::from_canonical_json(&scene)
        .map_err(|e| CheckpointError::Shape(format!("the scene it holds: {e}")))
}

/// The identity at the start of a checkpoint's body ([`Simulation::identity`]): the canonical
/// scene as it was written, and the solver version.
fn read_identity(
    r: &mut crate::checkpoint::Reader<'_>,
) -> Result<(String, String), CheckpointError> {
    let id = r.str()?;
    let (scene, version) = id.rsplit_once('\n').ok_or(CheckpointError::Corrupt)?;
    Ok((scene.to_string(), version.to_string()))
}

/// The simulated time and step a checkpoint was written at, from the first bytes of its file
/// (its identity, a few kB, then the grid and the clock: [`Simulation::checkpoint`]'s order),
/// without reading the fields or checking the checksum: how far a running job has got.
pub fn checkpoint_clock(file_head: &[u8]) -> Result<(f64, u64), CheckpointError> {
    let mut r = crate::checkpoint::Reader::new(crate::checkpoint::body_head(file_head)?);
    read_identity(&mut r)?;
    let (_nx, _ny) = (r.u64()?, r.u64()?);
    Ok((r.f64()?, r.u64()?))
}

/// Whether a checkpoint file is of this scene and solver: what [`Simulation::restore`] checks
/// before it reads the fields, without building anything.
pub fn checkpoint_fits(scene: &Scene, file: &[u8]) -> Result<(), CheckpointError> {
    let body = crate::checkpoint::unseal(file)?;
    check_identity(scene, &mut crate::checkpoint::Reader::new(body))
}

/// Reads the identity at the start of a checkpoint's body and compares it with this run's.
fn check_identity(
    scene: &Scene,
    r: &mut crate::checkpoint::Reader<'_>,
) -> Result<(), CheckpointError> {
    let (their_scene, their_version) = read_identity(r)?;
    if their_version != results_version(scene) {
        return Err(CheckpointError::OtherSolver(
            their_version,
            results_version(scene).into(),
        ));
    }
    let (theirs, ours) = (
        Scene::upgrade_canonical(&their_scene),
        scene.canonical_json(),
    );
    if theirs != ours {
        return Err(CheckpointError::OtherScene(scene_differences(
            &theirs, &ours,
        )));
    }
    Ok(())
}

/// The keys in which two canonical scenes differ, as `key: a → b` (a table's as `table.key`), for
/// the message that refuses a checkpoint of another scene.
fn scene_differences(a: &str, b: &str) -> String {
    use serde_json::{Map, Value};
    let (Ok(Value::Object(a)), Ok(Value::Object(b))) = (
        serde_json::from_str::<Value>(a),
        serde_json::from_str::<Value>(b),
    ) else {
        return "unreadable scene".into();
    };
    // `key: checkpoint → this run`, a table's keys as `table.key`.
    fn walk(prefix: &str, a: &Map<String, Value>, b: &Map<String, Value>, out: &mut Vec<String>) {
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        let show = |v: Option<&Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
        for k in keys {
            match (a.get(k), b.get(k)) {
                (Some(Value::Object(x)), Some(Value::Object(y))) => {
                    walk(&format!("{prefix}{k}."), x, y, out)
                }
                (x, y) if x != y => out.push(format!("{prefix}{k}: {} → {}", show(x), show(y))),
                _ => {}
            }
        }
    }
    let mut diffs = Vec::new();
    walk("", &a, &b, &mut diffs);
    diffs.join(", ")
}

#[cfg(test)]
mod tests;
