//! `pfrac sweep submit --slurm`, `pfrac sweep collect` and `pfrac worker`: a campaign as Slurm job
//! arrays. The store stays on the submitting host; tasks read a manifest and write result files
//! into the campaign's results directory (see `pfrac_sweep::slurm`).

use crate::cmd_sweep::{store_error, DEFAULT_DB};
use crate::BadInput;
use anyhow::Context;
use clap::Args;
use pfrac_solver::simulation::CheckpointPolicy;
use pfrac_solver::{output, RunOptions, Scene};
use pfrac_sweep::slurm::{self, BatchOptions, Manifest, ManifestTask, WorkerResult};
use pfrac_sweep::{expand, Campaign, Store};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args)]
pub struct SubmitArgs {
    /// The campaign file.
    campaign: PathBuf,
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// Submit to Slurm (the only batch system so far; required so that a plain `submit` never
    /// surprises anyone).
    #[arg(long)]
    slurm: bool,
    /// sbatch --partition.
    #[arg(long)]
    partition: Option<String>,
    /// sbatch --time of each task (e.g. 2:00:00).
    #[arg(long)]
    time: Option<String>,
    /// At most this many tasks of the array at once (`--array=0-N%K`).
    #[arg(long)]
    max_parallel: Option<usize>,
    /// Solver threads (and --cpus-per-task) of each task.
    #[arg(long, default_value_t = 1)]
    threads_per_job: usize,
    /// Wall seconds between checkpoints of a running task.
    #[arg(long, default_value_t = 600.0)]
    checkpoint_every: f64,
    /// A job that failed this many times is not submitted again.
    #[arg(long, default_value_t = 3)]
    max_failures: u32,
    /// Print the batch script; submit nothing, record nothing.
    #[arg(long)]
    dry_run: bool,
}

#[derive(Args)]
pub struct CollectArgs {
    /// The campaign file.
    campaign: PathBuf,
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
}

#[derive(Args)]
pub struct WorkerArgs {
    /// The manifest `submit` wrote.
    manifest: PathBuf,
    /// The array index [default: $SLURM_ARRAY_TASK_ID].
    #[arg(long)]
    index: Option<u32>,
    /// Solver threads [default: $SLURM_CPUS_PER_TASK, or 1].
    #[arg(long)]
    threads: Option<usize>,
}

/// The campaign's results directory: `results_dir` of the file, or `<db>.results/<name>/`.
pub fn results_dir(c: &Campaign, db: &Path) -> PathBuf {
    match &c.results_dir {
        Some(d) => d.clone(),
        None => {
            let mut name = db.file_name().unwrap_or_default().to_os_string();
            name.push(".results");
            db.with_file_name(name).join(&c.name)
        }
    }
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(p).with_context(|| format!("creating {}", p.display()))?;
    p.canonicalize()
        .with_context(|| format!("resolving {}", p.display()))
}

async fn open(campaign: &Path, db: &Path) -> anyhow::Result<(Campaign, Store, i64)> {
    let c = Campaign::from_file(campaign).map_err(|e| BadInput(e.to_string()))?;
    let e = expand(&c).map_err(|e| BadInput(e.to_string()))?;
    let store = Store::open(db).await.map_err(store_error)?;
    let reg = store
        .register(&c, &e.jobs, false)
        .await
        .map_err(store_error)?;
    Ok((c, store, reg.campaign_id))
}

/// Asks Slurm and settles what it can; prints one line per settled task.
async fn reconcile(
    store: &Store,
    campaign_id: i64,
    dir: &Path,
) -> anyhow::Result<slurm::Collected> {
    let active = store.active_tasks(campaign_id).await.map_err(store_error)?;
    let queued = if active.is_empty() {
        Default::default()
    } else {
        // Without squeue nothing can be settled safely: a task it cannot see may still run.
        slurm::squeue()?
    };
    let mut arrays: Vec<String> = active.iter().map(|t| t.slurm_job_id.clone()).collect();
    arrays.sort();
    arrays.dedup();
    let finals = if active.is_empty() {
        Default::default()
    } else {
        slurm::final_states(&arrays)
    };
    let c = store
        .collect(campaign_id, dir, &queued, &finals)
        .await
        .map_err(store_error)?;
    for (task, label, why) in &c.requeued {
        eprintln!("slurm task {task} ({label}): {why}; it will be submitted again");
    }
    for (task, label, why) in &c.failed {
        eprintln!("slurm task {task} ({label}): {why}; counted as a failure");
    }
    Ok(c)
}

pub async fn submit(a: SubmitArgs) -> anyhow::Result<ExitCode> {
    if !a.slurm {
        return Err(
            BadInput("submit needs --slurm (the only batch system supported)".into()).into(),
        );
    }
    let (c, store, id) = open(&a.campaign, &a.db).await?;
    let dir = absolute(&results_dir(&c, &a.db))?;
    if !a.dry_run {
        slurm::available().map_err(|e| anyhow::anyhow!("no Slurm here: {e}"))?;
        reconcile(&store, id, &dir).await?;
    }
    let jobs = store
        .submittable(id, a.max_failures.max(1))
        .await
        .map_err(store_error)?;
    let on_slurm = store.active_tasks(id).await.map_err(store_error)?.len();
    if jobs.is_empty() {
        eprintln!(
            "campaign {}: nothing to submit ({on_slurm} jobs already on Slurm)",
            c.name
        );
        store.close().await;
        return Ok(ExitCode::SUCCESS);
    }
    let stamp = format!("{}-{}", chrono_stamp(), std::process::id());
    let manifest_path = dir.join(format!("array-{stamp}.json"));
    let script_path = dir.join(format!("array-{stamp}.sh"));
    let manifest = Manifest {
        format: slurm::MANIFEST_FORMAT.into(),
        version: 1,
        campaign: c.name.clone(),
        results_dir: dir.clone(),
        checkpoint_every_seconds: a.checkpoint_every,
        tasks: jobs
            .iter()
            .enumerate()
            .map(|(i, j)| ManifestTask {
                index: i as u32,
                key: j.key.clone(),
                label: j.label.clone(),
                scene_json: j.scene_json.clone(),
            })
            .collect(),
    };
    let opts = BatchOptions {
        job_name: format!("pfrac-{}", c.name),
        partition: a.partition.clone(),
        time: a.time.clone(),
        max_parallel: a.max_parallel,
        cpus_per_task: a.threads_per_job.max(1),
        exe: std::env::current_exe().context("locating the pfrac binary")?,
    };
    let script = slurm::batch_script(&manifest_path, &dir, jobs.len(), &opts);
    if a.dry_run {
        print!("{script}");
        eprintln!(
            "campaign {}: dry run, {} jobs would be submitted ({on_slurm} already on Slurm)",
            c.name,
            jobs.len()
        );
        store.close().await;
        return Ok(ExitCode::SUCCESS);
    }
    output::write_atomic(
        &manifest_path,
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )
    .with_context(|| format!("writing {}", manifest_path.display()))?;
    output::write_atomic(&script_path, script.as_bytes())
        .with_context(|| format!("writing {}", script_path.display()))?;
    let slurm_id = slurm::sbatch(&script_path)?;
    let ids: Vec<i64> = jobs.iter().map(|j| j.job_id).collect();
    store
        .record_submission(&slurm_id, &manifest_path, &ids)
        .await
        .map_err(store_error)?;
    store.close().await;
    println!("{slurm_id}");
    eprintln!(
        "campaign {}: submitted {} jobs as Slurm array {slurm_id} ({}); results in {}",
        c.name,
        jobs.len(),
        script_path.display(),
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn chrono_stamp() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    format!("{}{:03}", t.as_secs(), t.subsec_millis())
}

pub async fn collect(a: CollectArgs) -> anyhow::Result<ExitCode> {
    let (c, store, id) = open(&a.campaign, &a.db).await?;
    let dir = absolute(&results_dir(&c, &a.db))?;
    let r = reconcile(&store, id, &dir).await?;
    let counts = store.counts(id).await.map_err(store_error)?;
    store.close().await;
    eprintln!(
        "campaign {}: {} results collected ({} were already in), {} tasks still on Slurm, \
         {} to submit again, {} failed",
        c.name,
        r.ingested,
        r.already,
        r.live,
        r.requeued.len(),
        r.failed.len()
    );
    let finals = counts.get(pfrac_sweep::JobStatus::Completed)
        + counts.get(pfrac_sweep::JobStatus::Diverged);
    eprintln!(
        "campaign {}: {finals} of {} jobs finished",
        c.name,
        counts.total()
    );
    Ok(ExitCode::SUCCESS)
}

/// Lines for `sweep status`: the campaign's jobs on Slurm, with live states where squeue answers.
pub async fn status_lines(store: &Store, campaign_id: i64) -> anyhow::Result<Vec<String>> {
    let active = store.active_tasks(campaign_id).await.map_err(store_error)?;
    if active.is_empty() {
        return Ok(Vec::new());
    }
    let live = slurm::squeue().ok();
    let mut out = vec![format!(
        "  slurm:   {} jobs submitted{}",
        active.len(),
        if live.is_none() {
            " (squeue does not answer: states as last seen)"
        } else {
            ""
        }
    )];
    for t in active {
        let st = live
            .as_ref()
            .and_then(|q| q.get(&(t.slurm_job_id.clone(), t.array_index)).cloned())
            .unwrap_or_else(|| format!("{} (last seen)", t.state));
        out.push(format!("  slurm:   {} {st}: {}", t.slurm_name(), t.label));
    }
    Ok(out)
}

/// Exit codes of the worker: 0 a result was written (or was there), 1 failure, 130 stopped.
pub fn worker(a: WorkerArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&a.manifest)
        .with_context(|| format!("reading {}", a.manifest.display()))?;
    let m: Manifest = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a pfrac manifest", a.manifest.display()))?;
    if m.format != slurm::MANIFEST_FORMAT || m.version != 1 {
        anyhow::bail!("{}: not a pfrac manifest (version 1)", a.manifest.display());
    }
    let index = match a.index {
        Some(i) => i,
        None => std::env::var("SLURM_ARRAY_TASK_ID")
            .ok()
            .and_then(|s| s.parse().ok())
            .context("no --index and no $SLURM_ARRAY_TASK_ID")?,
    };
    let task = m
        .tasks
        .iter()
        .find(|t| t.index == index)
        .with_context(|| format!("{}: no task {index}", a.manifest.display()))?;
    let dir = &m.results_dir;
    if slurm::read_complete_result(dir, &task.key).is_ok() {
        eprintln!("{}: result already there", task.label);
        return Ok(ExitCode::SUCCESS);
    }
    let threads = a
        .threads
        .or_else(|| {
            std::env::var("SLURM_CPUS_PER_TASK")
                .ok()
                .and_then(|s| s.parse().ok())
        })
        .unwrap_or(1)
        .max(1);
    let scene = Scene::from_canonical_json(&task.scene_json).context("the manifest's scene")?;
    // SIGTERM (scancel, the time limit) stops the run at the next step; the solver then writes
    // its checkpoint, and the resubmitted task continues from it.
    let rt = crate::stop::runtime()?;
    let cancel = crate::stop::on_signal(&rt);
    let ck = slurm::checkpoint_path(dir, &task.key);
    if ck.exists() {
        eprintln!("{}: resuming from {}", task.label, ck.display());
    }
    let opts = RunOptions {
        threads: Some(threads),
        cancel: Some(cancel),
        progress: None,
        checkpoint: Some(CheckpointPolicy {
            path: ck,
            every_steps: 0,
            every_seconds: m.checkpoint_every_seconds,
        }),
    };
    let out = pfrac_solver::run(&scene, opts, Vec::new())
        .map_err(|e| anyhow::anyhow!("{}: scene refused by the solver: {e}", task.label))?;
    match out.result.status {
        pfrac_solver::Status::Interrupted => {
            eprintln!("{}: stopped; the checkpoint is kept", task.label);
            return Ok(ExitCode::from(130));
        }
        pfrac_solver::Status::Completed | pfrac_solver::Status::Diverged => {}
    }
    let tips = output::tip_csv(&out.tips);
    let w = WorkerResult {
        format: slurm::RESULT_FORMAT.into(),
        version: 1,
        key: task.key.clone(),
        host: pfrac_sweep::store::hostname(),
        threads,
        slurm_job: std::env::var("SLURM_ARRAY_JOB_ID")
            .ok()
            .map(|j| format!("{j}_{index}")),
        tips_blake3: slurm::tips_hash(&tips),
        result: out.result,
    };
    // The tip log first, the result last: a result file means both are complete.
    let tp = slurm::tips_path(dir, &task.key);
    output::write_atomic(&tp, tips.as_bytes())
        .with_context(|| format!("writing {}", tp.display()))?;
    let rp = slurm::result_path(dir, &task.key);
    output::write_atomic(&rp, serde_json::to_string_pretty(&w)?.as_bytes())
        .with_context(|| format!("writing {}", rp.display()))?;
    // What collect will read must read back here, or the task fails (and counts against
    // --max-failures) instead of being put back and run again forever.
    if w.result.status != pfrac_solver::Status::Interrupted {
        if let Err(e) = slurm::read_complete_result(dir, &task.key) {
            anyhow::bail!("the result just written does not read back: {e:?}");
        }
    }
    eprintln!(
        "{}: {} in {:.1} s",
        task.label,
        w.result.status.as_str(),
        w.result.wall_seconds
    );
    Ok(ExitCode::SUCCESS)
}
