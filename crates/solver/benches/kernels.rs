//! Kernel benchmarks of the stepping loop (divan): a full step on a running crack for each law (all
//! from the same NH state, so that the laws are compared on the same fields and band), the
//! mechanics alone (φ frozen, no sub-steps), and the tip finder. For profiling the parts; the
//! end-to-end figure is `pfrac bench`.
//!
//! `cargo bench -p pfrac-solver --bench kernels` (PFRAC_ISA=avx2|baseline forces a path).

use pfrac_solver::model::material::{
    Linear, Material, NeoHookean, SaintVenantKirchhoff, TruncatedNeoHookean,
};
use pfrac_solver::numerics::stepper::Stepper;
use pfrac_solver::observers::tip::find_tip;
use pfrac_solver::simulation::Simulation;
use pfrac_solver::{Scene, Setup};

fn main() {
    divan::main();
}

/// An n × n node box with W/Γ0 = 2.5 (h = 0.25), stepped until the crack runs.
fn running<M: Material>(m: M, n: usize) -> Simulation<M> {
    let sets = [
        format!("material=\"{}\"", M::NAME),
        "w_over_gamma0=2.5".to_string(),
        "t_end=100000".to_string(),
    ];
    let mut scene = Scene::from_toml_with_sets("", &sets).unwrap();
    scene.lx = (n - 1) as f64 * scene.h;
    scene.ly = (n - 1) as f64 * scene.h;
    let setup = Setup::new(&scene).unwrap();
    let mut sim = Simulation::new(m, scene, setup, Vec::new());
    while sim.state.t < 3.0 {
        sim.step();
    }
    sim
}

/// Steps of law `m` from NH's running crack at t = 3 (its fields, band and Δt), so that every
/// law is timed on the same fields. The benches below take 30 samples of 10 steps: a state
/// stepped divan's default 10⁴ times had moved hundreds of time units on (and `linear`, whose
/// stress is not rotation-invariant, ran far slower there with φ frozen); timing each step
/// from a fresh copy of the state instead put the copy's cache traffic into every figure.
/// `frozen`: φ frozen, the main pass alone.
fn step_on_nh_state<M: Material>(b: divan::Bencher, m: M, n: usize, frozen: bool) {
    let sim = running(NeoHookean, n);
    let mut state = sim.state.clone();
    let mut p = sim.stepper.p;
    if frozen {
        p.freeze_phi = true;
        p.n_sub = 1;
    }
    let mut stepper = Stepper::new(m, p, state.grid);
    b.counter(divan::counter::ItemsCount::new(state.grid.cells()))
        .bench_local(|| stepper.step(&mut state));
}

/// One full step (cells + nodes + the φ sub-steps on the active band); counts cells.
#[divan::bench(args = [250, 500], sample_count = 30, sample_size = 10)]
fn step_neo_hookean(b: divan::Bencher, n: usize) {
    step_on_nh_state(b, NeoHookean, n, false);
}

#[divan::bench(args = [250, 500], sample_count = 30, sample_size = 10)]
fn step_linear(b: divan::Bencher, n: usize) {
    step_on_nh_state(b, Linear, n, false);
}

#[divan::bench(args = [250, 500], sample_count = 30, sample_size = 10)]
fn step_saint_venant_kirchhoff(b: divan::Bencher, n: usize) {
    step_on_nh_state(b, SaintVenantKirchhoff::default(), n, false);
}

#[divan::bench(args = [250, 500], sample_count = 30, sample_size = 10)]
fn step_truncated_neo_hookean(b: divan::Bencher, n: usize) {
    step_on_nh_state(b, TruncatedNeoHookean::default(), n, false);
}

/// The main pass alone: φ frozen, so no D_q, no residual and no sub-steps.
#[divan::bench(args = [250, 500], sample_count = 30, sample_size = 10)]
fn mechanics_neo_hookean(b: divan::Bencher, n: usize) {
    step_on_nh_state(b, NeoHookean, n, true);
}

/// The same for `linear`: the two laws' kernels on the same fields (with φ live, a law's own
/// D_q moves its band, and the step's cost with it).
#[divan::bench(args = [250, 500], sample_count = 30, sample_size = 10)]
fn mechanics_linear(b: divan::Bencher, n: usize) {
    step_on_nh_state(b, Linear, n, true);
}

/// The tip finder on a running crack (the driver calls it every `tip_every` steps).
#[divan::bench(args = [250, 500])]
fn tip(b: divan::Bencher, n: usize) {
    let sim = running(NeoHookean, n);
    let (grid, phi) = (sim.state.grid, sim.state.f.phi.clone());
    b.bench_local(|| find_tip(&grid, &phi));
}
