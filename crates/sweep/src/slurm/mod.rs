//! Campaigns on Slurm. `submit` writes a manifest (the array index → job key and canonical scene)
//! and a batch script into the campaign's results directory and submits one `sbatch` job array;
//! each task runs `pfrac worker`, which reads the manifest (never the SQLite store: WAL needs a
//! local filesystem), runs its job with a checkpoint beside its results, and writes
//! `<key>.tip.csv` then `<key>.result.json`, atomically. `collect` ingests complete result files
//! through the same store code as the local runner, and settles tasks that Slurm says ended
//! without one (from `squeue --json`, then `sacct` or the jobcomp/filetxt record), so that they
//! can be submitted again.

mod batch;
mod collect;
mod commands;
mod manifest;
mod results;
mod states;

pub use batch::{batch_script, BatchOptions};
pub use collect::{ActiveTask, Collected, Submittable};
pub use commands::{available, final_states, sbatch, squeue, SlurmError};
pub use manifest::{Manifest, ManifestTask, MANIFEST_FORMAT};
pub use results::{
    checkpoint_path, read_complete_result, result_path, tips_hash, tips_path, Incomplete,
    WorkerResult, RESULT_FORMAT,
};
pub use states::{
    parse_array_indices, parse_jobcomp, parse_sacct, parse_squeue_json, phase, Phase, TaskStates,
};
