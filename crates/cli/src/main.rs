//! The `pfrac` command: parses arguments, maps errors to exit codes (0 ok, 1 failure, 2 bad input),
//! and hands each subcommand to its module.

#![forbid(unsafe_code)]
// The argument structs' doc comments are `--help` text (clap prints them as written): there
// `[refine]` names a campaign file's TOML table and `<key>` a placeholder, not a rustdoc link or
// an HTML tag.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

mod campaign;
mod cmd_bench;
mod cmd_boundaries;
mod cmd_diagram;
mod cmd_material;
mod cmd_movie;
mod cmd_peek;
mod cmd_query;
mod cmd_reclassify;
mod cmd_run;
mod cmd_slurm;
mod cmd_snapshot;
mod cmd_study;
mod cmd_sweep;
mod cmd_tips;
mod cmd_wavelength;
mod figure;
mod font;
mod scene_keys;
mod snapshot;
mod stop;
mod study_convergence;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// pfrac: the nonlinear phase-field model of dynamic fracture, its campaigns and its phase diagram.
///
/// Units everywhere: lengths in ξ, times in ξ/c_s, energy densities in μ, speeds in c_s.
#[derive(Parser)]
#[command(name = "pfrac", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Run(cmd_run::RunArgs),
    /// Measure the stepping loop: Mcell/s per material and thread count, and the STREAM bound.
    Bench(cmd_bench::BenchArgs),
    /// Studies that say how far a run can be trusted (stability suite).
    #[command(subcommand)]
    Study(cmd_study::StudyCmd),
    /// Material laws: the uniaxial stress–strain curve (Fig. 1d).
    #[command(subcommand)]
    Material(cmd_material::MaterialCmd),
    /// Campaigns: run, resume, status, snapshot.
    #[command(subcommand)]
    Sweep(cmd_sweep::SweepCmd),
    /// One row per job of the store, with its parameters and observables.
    Query(cmd_query::QueryArgs),
    Boundaries(cmd_boundaries::BoundariesArgs),
    /// The stability phase diagram of a campaign (Fig. 4), as SVG or PNG.
    Diagram(cmd_diagram::DiagramArgs),
    /// Assemble a movie's frames (`run --movie`) into its GIF.
    Movie(cmd_movie::MovieArgs),
    /// A stored job's tip series, or a run directory's (one still going too): CSV and the trace picture.
    Tips(cmd_tips::TipsArgs),
    /// What a run would report if it ended now, from its checkpoint (left as it is).
    Peek(cmd_peek::PeekArgs),
    /// The wavelength curves of a campaign (Fig. 2): λ/ξ and ℓ/ξ against Γ0/μξ, λ against ℓ.
    Wavelength(cmd_wavelength::WavelengthArgs),
    /// Run one task of a Slurm array from its manifest (what `sweep submit --slurm` submits).
    Worker(cmd_slurm::WorkerArgs),
}

/// An error that is the user's input (exit code 2), not a failure of the run (exit code 1).
#[derive(Debug)]
pub struct BadInput(pub String);
impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for BadInput {}

fn main() -> ExitCode {
    // A closed pipe (`pfrac query | head`) ends the process quietly, as it does a C tool, instead
    // of making the next println! panic.
    sigpipe::reset();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("PFRAC_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run(a) => cmd_run::main(a),
        Command::Bench(a) => cmd_bench::main(a),
        Command::Study(c) => cmd_study::main(c),
        Command::Material(c) => cmd_material::main(c),
        Command::Sweep(c) => cmd_sweep::main(c),
        Command::Query(a) => cmd_query::main(a),
        Command::Boundaries(a) => cmd_boundaries::main(a),
        Command::Diagram(a) => cmd_diagram::main(a),
        Command::Tips(a) => cmd_tips::main(a),
        Command::Peek(a) => cmd_peek::main(a),
        Command::Movie(a) => cmd_movie::main(a),
        Command::Wavelength(a) => cmd_wavelength::main(a),
        Command::Worker(a) => cmd_slurm::worker(a),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            if let Some(b) = e.downcast_ref::<BadInput>() {
                eprintln!("error: {b}");
                ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}
