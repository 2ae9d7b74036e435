//! `pfrac sweep submit --slurm`, `pfrac sweep collect` and `pfrac worker`: a campaign as Slurm job
//! arrays. The store stays on the submitting host; tasks read a manifest and write result files
//! into the campaign's results directory (see `pfrac_sweep::slurm`). A campaign that refines goes
//! one wave per array: `submit` sends the current wave (deriving it from the store when the last
//! one is over), and `collect`, once every task of a wave has its result, derives the next wave
//! and submits it.

use crate::campaign::{next_wave, store_error, WaveStep, DEFAULT_DB};
use crate::BadInput;
use anyhow::Context;
use clap::Args;
use pfrac_solver::simulation::CheckpointPolicy;
use pfrac_solver::{output, RunOptions, Scene};
use pfrac_sweep::refine::FileColumns;
use pfrac_sweep::slurm::{self, BatchOptions, Manifest, ManifestTask, WorkerResult};
use pfrac_sweep::{Campaign, Store};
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
    #[command(flatten)]
    batch: BatchArgs,
    /// Print the batch script; submit nothing, record nothing.
    #[arg(long)]
    dry_run: bool,
}

/// How the tasks of an array run: what `submit` takes, and `collect` for the next wave of a
/// campaign that refines.
#[derive(Args, Clone)]
pub struct BatchArgs {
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
    /// For a campaign with [refine]: the tasks a wave should give work to (k-section when open
    /// brackets are fewer) [default: --max-parallel, else one point per open bracket].
    #[arg(long)]
    slots: Option<usize>,
}

impl BatchArgs {
    fn slots(&self) -> usize {
        self.slots.or(self.max_parallel).unwrap_or(1).max(1)
    }
}

#[derive(Args)]
pub struct CollectArgs {
    /// The campaign file.
    campaign: PathBuf,
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// How the next wave's array runs (a campaign with [refine]).
    #[command(flatten)]
    batch: BatchArgs,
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

async fn open(campaign: &Path, db: &Path) -> anyhow::Result<(Campaign, Store, i64, FileColumns)> {
    let c = Campaign::from_file(campaign).map_err(|e| BadInput(e.to_string()))?;
    let expansion = crate::campaign::expand_noted(&c)?;
    let store = Store::open(db).await.map_err(store_error)?;
    let (reg, cols) = crate::campaign::register(&store, &c, expansion, false).await?;
    Ok((c, store, reg.campaign_id, cols))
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
    let (c, store, id, cols) = open(&a.campaign, &a.db).await?;
    let dir = absolute(&results_dir(&c, &a.db))?;
    if !a.dry_run {
        slurm::available().map_err(|e| anyhow::anyhow!("no Slurm here: {e}"))?;
        reconcile(&store, id, &dir).await?;
    }
    let b = &a.batch;
    let mut jobs = store
        .submittable(id, b.max_failures.max(1))
        .await
        .map_err(store_error)?;
    let on_slurm = store.active_tasks(id).await.map_err(store_error)?.len();
    if jobs.is_empty() && on_slurm == 0 && c.refine.is_some() {
        if a.dry_run {
            let rows = store.refine_state(id).await.map_err(store_error)?;
            if let pfrac_sweep::refine::Next::Wave { number, jobs, .. } =
                pfrac_sweep::refine::next(&c, &cols, &rows, b.max_failures.max(1), b.slots())
                    .map_err(|e| BadInput(e.to_string()))?
            {
                eprintln!(
                    "campaign {}: dry run, wave {number} of {} points would be derived and \
                     submitted",
                    c.name,
                    jobs.len()
                );
            }
        } else if let WaveStep::Added(_) =
            next_wave(&store, &c, &cols, id, b.max_failures.max(1), b.slots()).await?
        {
            jobs = store
                .submittable(id, b.max_failures.max(1))
                .await
                .map_err(store_error)?;
        }
    }
    if jobs.is_empty() {
        eprintln!(
            "campaign {}: nothing to submit ({on_slurm} jobs already on Slurm)",
            c.name
        );
        store.close().await;
        return Ok(ExitCode::SUCCESS);
    }
    submit_array(&c, &store, &dir, &jobs, b, a.dry_run, on_slurm).await?;
    store.close().await;
    Ok(ExitCode::SUCCESS)
}

/// Writes the manifest and batch script of `jobs` and submits them as one array (with `dry_run`,
/// prints the script instead and records nothing).
async fn submit_array(
    c: &Campaign,
    store: &Store,
    dir: &Path,
    jobs: &[slurm::Submittable],
    b: &BatchArgs,
    dry_run: bool,
    on_slurm: usize,
) -> anyhow::Result<()> {
    let stamp = format!("{}-{}", chrono_stamp(), std::process::id());
    let manifest_path = dir.join(format!("array-{stamp}.json"));
    let script_path = dir.join(format!("array-{stamp}.sh"));
    let manifest = Manifest {
        format: slurm::MANIFEST_FORMAT.into(),
        version: 1,
        campaign: c.name.clone(),
        results_dir: dir.to_path_buf(),
        checkpoint_every_seconds: b.checkpoint_every,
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
        partition: b.partition.clone(),
        time: b.time.clone(),
        max_parallel: b.max_parallel,
        cpus_per_task: b.threads_per_job.max(1),
        exe: std::env::current_exe().context("locating the pfrac binary")?,
    };
    let script = slurm::batch_script(&manifest_path, dir, jobs.len(), &opts);
    if dry_run {
        print!("{script}");
        eprintln!(
            "campaign {}: dry run, {} jobs would be submitted ({on_slurm} already on Slurm)",
            c.name,
            jobs.len()
        );
        return Ok(());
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
    println!("{slurm_id}");
    eprintln!(
        "campaign {}: submitted {} jobs as Slurm array {slurm_id} ({}); results in {}",
        c.name,
        jobs.len(),
        script_path.display(),
        dir.display()
    );
    Ok(())
}

fn chrono_stamp() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    format!("{}{:03}", t.as_secs(), t.subsec_millis())
}

pub async fn collect(a: CollectArgs) -> anyhow::Result<ExitCode> {
    let (c, store, id, cols) = open(&a.campaign, &a.db).await?;
    let dir = absolute(&results_dir(&c, &a.db))?;
    let r = reconcile(&store, id, &dir).await?;
    let b = &a.batch;
    // A wave over (nothing on Slurm, nothing to run again): the next one goes out now.
    let wave = if c.refine.is_some() && r.live == 0 {
        match next_wave(&store, &c, &cols, id, b.max_failures.max(1), b.slots()).await? {
            WaveStep::Added(_) => {
                let jobs = store
                    .submittable(id, b.max_failures.max(1))
                    .await
                    .map_err(store_error)?;
                if !jobs.is_empty() {
                    slurm::available().map_err(|e| anyhow::anyhow!("no Slurm here: {e}"))?;
                    submit_array(&c, &store, &dir, &jobs, b, false, 0).await?;
                }
                jobs.len()
            }
            WaveStep::Unfinished(n) => {
                eprintln!(
                    "campaign {}: {n} jobs of this wave have no result yet; `sweep submit` sends \
                     those not on Slurm",
                    c.name
                );
                0
            }
            WaveStep::Done => 0,
        }
    } else {
        0
    };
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
        "campaign {}: {finals} of {} jobs finished{}",
        c.name,
        counts.total(),
        if wave > 0 {
            format!("; the next wave's {wave} jobs submitted")
        } else {
            String::new()
        }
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
