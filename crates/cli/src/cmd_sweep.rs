//! `pfrac sweep run|resume|status` (`submit` and `collect` are in cmd_slurm, `reclassify` in
//! cmd_reclassify, `snapshot` in cmd_snapshot): register a campaign file in the store, run its jobs with a
//! progress bar (on a terminal) or one line per job (otherwise), stop cleanly on Ctrl-C or
//! SIGTERM, and report counts. A campaign with a `[refine]` table runs wave after wave
//! ([`pfrac_sweep::refine`]) until its brackets are at most `tol` wide.

use crate::campaign::{
    bracket_summary, campaign_name, expand_noted, next_wave, register, store_error, WaveStep,
    DEFAULT_DB,
};
use crate::BadInput;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use pfrac_solver::Outcome;
use pfrac_sweep::{
    checkpoint_dir, Campaign, Event, JobStatus, Runner, RunnerConfig, Split, Store, Summary,
};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

#[derive(Subcommand)]
pub enum SweepCmd {
    /// Register a campaign file in the store (or check it against the stored one) and run every
    /// job that has no result yet.
    ///
    /// A campaign file with a `[refine]` table refines one more axis to the class boundaries
    /// instead of filling it as a grid:
    ///
    ///   [refine]
    ///   axis = "w_over_gamma0"   # a numeric scene key (or gamma0_over_mu_xi) the [axes] do not name
    ///   from = 1.0
    ///   to = 6.0
    ///   start = 6                # initial points per column, both ends included
    ///   tol = 0.05               # stop when every bracket is at most this wide
    ///
    /// Each column (one combination of the
    /// other axes) starts with `start` evenly spaced points, then wave after wave cuts every
    /// bracket between neighbours of different classes (outcome with split kind) until it is at
    /// most `tol` wide. With more slots (--jobs) than open brackets a bracket gets several points
    /// at once (k-section), so every slot has a job. An inconclusive, unclassified, diverged or
    /// failed point is no class: it splits its bracket in two, both refined, and is never taken
    /// for a neighbour's class; such brackets are reported unresolved. The next wave is derived
    /// from the stored results alone, so a resume after a kill goes on with the same refinement,
    /// and a finer tol later runs only the new points. A point with a result in any campaign of
    /// the store takes that result instead of running. `pfrac boundaries` lists the brackets.
    #[command(verbatim_doc_comment)]
    Run(SweepRunArgs),
    /// Like `run`, for a campaign already in the store: skips finished jobs, reruns interrupted
    /// ones and retries failed ones (up to --max-failures); never reruns a diverged job.
    Resume(SweepRunArgs),
    /// Counts by job status and by outcome, for one campaign (name or file) or all; for each
    /// running or interrupted job, the simulated time of its last checkpoint (where a resume
    /// goes on from) and how long ago it was written.
    Status(SweepStatusArgs),
    /// Submit the jobs without a result as one Slurm job array (`--slurm`); never a job that is
    /// already queued or running there.
    Submit(crate::cmd_slurm::SubmitArgs),
    /// Ingest the result files of finished Slurm tasks into the store (idempotent) and put back
    /// the tasks that ended without one, for the next `submit`.
    Collect(crate::cmd_slurm::CollectArgs),
    /// Classify the finished jobs again from their stored tip series and recorded splits (after a
    /// classifier change, or with other --set classify.KEY thresholds) and write what changed; no
    /// physics is rerun.
    Reclassify(crate::cmd_reclassify::ReclassifyArgs),
    Snapshot(crate::cmd_snapshot::SnapshotArgs),
    /// Remove a campaign that holds no result from the store (its jobs, their Slurm records and
    /// their checkpoints), so that a file started by mistake can be edited and run again under
    /// its name. Refused, with nothing removed, when any of its jobs has a result (a store never
    /// drops a finished run: run the edited file under a new `name` instead), runs in a live
    /// process, or is out with Slurm.
    Forget(SweepForgetArgs),
}

#[derive(Args)]
pub struct SweepRunArgs {
    /// The campaign file (TOML, usually under sweeps/).
    campaign: PathBuf,
    /// The store (SQLite); created if missing.
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// Jobs run side by side [default: cores / threads-per-job].
    #[arg(long)]
    jobs: Option<usize>,
    /// Solver threads per job [default: cores / jobs, or 1 when neither is given].
    #[arg(long)]
    threads_per_job: Option<usize>,
    /// A job that failed as a computation this many times is not retried again.
    #[arg(long, default_value_t = 3)]
    max_failures: u32,
    /// Minutes of wall time between a job's checkpoints, kept in DB.checkpoints/ so that an
    /// interrupted or killed job resumes where it was; an interrupted job always writes one.
    /// 0 turns checkpoints off.
    #[arg(long, default_value_t = 10.0)]
    checkpoint_minutes: f64,
    /// For a campaign with [refine]: stop after this many refinement waves beyond the start
    /// points (a budget; `resume` goes on from there). Unlimited when left out.
    #[arg(long)]
    max_waves: Option<u32>,
}

#[derive(Args)]
pub struct SweepStatusArgs {
    /// A campaign name or campaign file; all campaigns when left out.
    campaign: Option<String>,
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
}

#[derive(Args)]
pub struct SweepForgetArgs {
    /// The campaign: its name or its file.
    campaign: String,
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
}

pub fn main(cmd: SweepCmd) -> anyhow::Result<ExitCode> {
    let rt = tokio::runtime::Runtime::new()?;
    match cmd {
        SweepCmd::Run(a) => rt.block_on(run(a, false)),
        SweepCmd::Resume(a) => rt.block_on(run(a, true)),
        SweepCmd::Status(a) => rt.block_on(status(a)),
        SweepCmd::Submit(a) => rt.block_on(crate::cmd_slurm::submit(a)),
        SweepCmd::Collect(a) => rt.block_on(crate::cmd_slurm::collect(a)),
        SweepCmd::Reclassify(a) => rt.block_on(crate::cmd_reclassify::main(a)),
        SweepCmd::Snapshot(a) => rt.block_on(crate::cmd_snapshot::main(a)),
        SweepCmd::Forget(a) => rt.block_on(forget(a)),
    }
}

async fn forget(a: SweepForgetArgs) -> anyhow::Result<ExitCode> {
    let name = campaign_name(&a.campaign)?;
    let store = Store::open_existing(&a.db).await.map_err(store_error)?;
    let stale = pfrac_sweep::RunnerConfig::default().stale_after;
    let gone = store.forget(&name, stale).await.map_err(store_error);
    store.close().await;
    eprintln!(
        "campaign {name}: removed from {} with its {} jobs (none had a result) and their checkpoints",
        a.db.display(),
        gone?
    );
    Ok(ExitCode::SUCCESS)
}

/// One wave's summary added to the campaign's: its jobs, and its reclaims and wall time, since the
/// waves run one after another in this process.
fn add(total: &mut Summary, s: &Summary) {
    total.add_jobs(s);
    total.reclaimed += s.reclaimed;
    total.wall_seconds += s.wall_seconds;
}

async fn run(a: SweepRunArgs, resume: bool) -> anyhow::Result<ExitCode> {
    let campaign = Campaign::from_file(&a.campaign).map_err(|e| BadInput(e.to_string()))?;
    let expansion = expand_noted(&campaign)?;
    let store = Store::open(&a.db).await.map_err(store_error)?;
    let (reg, cols) = register(&store, &campaign, expansion, resume).await?;
    let name = &campaign.name;
    if reg.created {
        eprintln!(
            "campaign {name}: new, {} jobs, store {}",
            reg.total,
            a.db.display()
        );
    } else if reg.added > 0 {
        eprintln!(
            "campaign {name}: extended by {} jobs to {} ({})",
            reg.added,
            reg.total,
            reg.changes.join("; ")
        );
    } else if !reg.changes.is_empty() {
        eprintln!(
            "campaign {name}: same jobs, file differs in form only ({})",
            reg.changes.join("; ")
        );
    }
    let counts = store.counts(reg.campaign_id).await.map_err(store_error)?;
    let finals = counts.get(JobStatus::Completed) + counts.get(JobStatus::Diverged);
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let split = Split::choose(cores, a.jobs, a.threads_per_job);
    if split.oversubscribes(cores) {
        eprintln!(
            "warning: {} jobs × {} threads is more than the {cores} cores here",
            split.jobs, split.threads_per_job
        );
    }
    if !reg.created {
        eprintln!(
            "campaign {name}: {finals} of {} jobs finished; running the rest ({} jobs × {} threads)",
            counts.total(),
            split.jobs,
            split.threads_per_job
        );
    } else {
        eprintln!(
            "running {} jobs × {} threads",
            split.jobs, split.threads_per_job
        );
    }
    if !(a.checkpoint_minutes >= 0.0 && a.checkpoint_minutes.is_finite()) {
        return Err(BadInput(format!(
            "--checkpoint-minutes {}: allowed ≥ 0",
            a.checkpoint_minutes
        ))
        .into());
    }
    let runner = Runner::new(
        store.clone(),
        RunnerConfig {
            split,
            max_failures: a.max_failures.max(1),
            checkpoint_dir: (a.checkpoint_minutes > 0.0).then(|| checkpoint_dir(&a.db)),
            checkpoint_every: std::time::Duration::from_secs_f64(a.checkpoint_minutes * 60.0),
            ..Default::default()
        },
    );
    let cancel = runner.cancel.clone();
    tokio::spawn(async move {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = match signal(SignalKind::terminate()) {
            Ok(s) => s,
            Err(_) => return,
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
        cancel.store(true, Ordering::SeqCst);
        eprintln!(
            "stopping: running jobs end as `interrupted` and run again on resume \
             (Ctrl-C again to quit at once)"
        );
        let _ = tokio::signal::ctrl_c().await;
        std::process::exit(130);
    });

    if let Some(r) = &campaign.refine {
        eprintln!(
            "campaign {name}: refines {} over [{}, {}] to tol {}, waves of at least {} points \
             while brackets allow",
            r.axis, r.from, r.to, r.tol, split.jobs
        );
    }
    let mut summary = Summary::default();
    let mut counts = counts;
    let mut waves = 0u32;
    loop {
        let finals = counts.get(JobStatus::Completed) + counts.get(JobStatus::Diverged);
        let progress = Progress::new(counts.total() as u64, finals as u64, &counts);
        let p = progress.clone();
        let s = runner
            .run(reg.campaign_id, move |ev| p.event(ev))
            .await
            .map_err(store_error)?;
        progress.finish();
        add(&mut summary, &s);
        if campaign.refine.is_none() || runner.cancel.load(Ordering::SeqCst) {
            break;
        }
        if a.max_waves.is_some_and(|m| waves >= m) {
            eprintln!(
                "campaign {name}: stopped after --max-waves {waves}; `pfrac sweep resume` goes on"
            );
            break;
        }
        let step = next_wave(
            &store,
            &campaign,
            &cols,
            reg.campaign_id,
            a.max_failures.max(1),
            split.jobs,
        )
        .await?;
        match step {
            WaveStep::Added(n) => {
                waves += 1;
                if n == 0 {
                    eprintln!("campaign {name}: another process stored this wave first");
                }
            }
            WaveStep::Done => break,
            WaveStep::Unfinished(n) => {
                eprintln!(
                    "campaign {name}: {n} jobs of this wave are still running elsewhere; the next \
                     wave is derived when they end (`pfrac sweep resume`)"
                );
                break;
            }
        }
        counts = store.counts(reg.campaign_id).await.map_err(store_error)?;
    }
    let after = store.counts(reg.campaign_id).await.map_err(store_error)?;
    store.close().await;
    let cancelled = runner.cancel.load(Ordering::SeqCst);
    eprintln!(
        "campaign {name}: {} started here in {:.1} s (solver {:.1} s): {} completed, {} diverged, \
         {} failed, {} interrupted{}",
        summary.started,
        summary.wall_seconds,
        summary.solver_seconds,
        summary.completed,
        summary.diverged,
        summary.failed,
        summary.interrupted,
        if summary.reclaimed > 0 {
            format!("; {} jobs of dead runs were reclaimed", summary.reclaimed)
        } else {
            String::new()
        }
    );
    eprintln!("campaign {name}: {}", status_line(&after));
    // Jobs another live process is running are not this run's business; failures are.
    Ok(if cancelled {
        ExitCode::from(130)
    } else if after.get(JobStatus::Failed) > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn status_line(c: &pfrac_sweep::Counts) -> String {
    JobStatus::ALL
        .iter()
        .map(|s| format!("{} {}", s.as_str(), c.get(*s)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Either an indicatif bar (stderr is a terminal) or one line per finished job.
#[derive(Clone)]
struct Progress {
    bar: Option<ProgressBar>,
    state: Arc<Mutex<(u64, u64, u64, u64)>>, // completed, diverged, failed, running
    total: u64,
}

impl Progress {
    fn new(total: u64, done: u64, c: &pfrac_sweep::Counts) -> Progress {
        let bar = if std::io::stderr().is_terminal() {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} {msg} [{elapsed_precise}, ETA {eta}]",
                )
                .expect("template"),
            );
            b.set_position(done);
            b.reset_eta();
            Some(b)
        } else {
            None
        };
        let p = Progress {
            bar,
            state: Arc::new(Mutex::new((
                c.get(JobStatus::Completed) as u64,
                c.get(JobStatus::Diverged) as u64,
                c.get(JobStatus::Failed) as u64,
                0,
            ))),
            total,
        };
        p.redraw();
        p
    }

    fn redraw(&self) {
        let s = *self.state.lock().expect("progress");
        if let Some(b) = &self.bar {
            b.set_message(format!(
                "done {} diverged {} failed {} running {}",
                s.0, s.1, s.2, s.3
            ));
        }
    }

    fn event(&self, ev: Event) {
        match ev {
            Event::Started { .. } => {
                self.state.lock().expect("progress").3 += 1;
            }
            Event::Finished {
                label,
                status,
                outcome,
                wall_seconds,
                error,
                ..
            } => {
                let line = {
                    let mut s = self.state.lock().expect("progress");
                    s.3 = s.3.saturating_sub(1);
                    match status {
                        JobStatus::Completed => s.0 += 1,
                        JobStatus::Diverged => s.1 += 1,
                        JobStatus::Failed => s.2 += 1,
                        JobStatus::Interrupted | JobStatus::Pending | JobStatus::Running => {}
                    }
                    format!(
                        "[{}/{}] {label}: {}{}{} ({wall_seconds:.1} s)",
                        s.0 + s.1,
                        self.total,
                        status.as_str(),
                        outcome.map(|o| format!(", {o}")).unwrap_or_default(),
                        error.map(|e| format!(" — {e}")).unwrap_or_default(),
                    )
                };
                match &self.bar {
                    Some(b) => {
                        if status.is_final() {
                            b.inc(1);
                        }
                        if status != JobStatus::Completed {
                            b.println(line);
                        }
                    }
                    None => eprintln!("{line}"),
                }
            }
        }
        self.redraw();
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// How far a running or interrupted job has got, from the head of its checkpoint beside the
/// store: "checkpoint at t 592.2 of 800, 4 min ago", or why there is none to read.
fn checkpoint_progress(db: &std::path::Path, r: &pfrac_sweep::Unfinished) -> String {
    use std::io::Read;
    let path = pfrac_sweep::checkpoint_dir(db).join(format!("{}.pfck", r.key));
    let Ok(file) = std::fs::File::open(&path) else {
        return if r.status == JobStatus::Running {
            "no checkpoint yet".into()
        } else {
            "no checkpoint: it starts over".into()
        };
    };
    let age = file
        .metadata()
        .and_then(|m| m.modified())
        .ok()
        .and_then(|m| m.elapsed().ok())
        .map_or(String::new(), |d| match d.as_secs_f64() / 60.0 {
            m if m < 120.0 => format!(", {m:.0} min ago"),
            m => format!(", {:.1} h ago", m / 60.0),
        });
    let mut head = Vec::with_capacity(64 << 10);
    let clock = file
        .take(64 << 10)
        .read_to_end(&mut head)
        .ok()
        .and_then(|_| pfrac_solver::checkpoint_clock(&head).ok());
    match clock {
        Some((t, _)) => format!("checkpoint at t {t:.1} of {}{age}", r.t_end),
        None => format!("checkpoint {} unreadable", path.display()),
    }
}

async fn status(a: SweepStatusArgs) -> anyhow::Result<ExitCode> {
    let store = Store::open_read(&a.db).await.map_err(store_error)?;
    let campaigns = match &a.campaign {
        Some(c) => vec![store
            .campaign(&campaign_name(c)?)
            .await
            .map_err(store_error)?],
        None => store.campaigns().await.map_err(store_error)?,
    };
    if campaigns.is_empty() {
        println!("{}: no campaigns", a.db.display());
    }
    for c in campaigns {
        let n = store.counts(c.id).await.map_err(store_error)?;
        println!(
            "{} ({}; solver {}; updated {}): {} jobs",
            c.name,
            c.source_path,
            c.solver_version,
            c.updated_at,
            n.total()
        );
        let st: Vec<String> = JobStatus::ALL
            .iter()
            .filter(|s| n.get(**s) > 0)
            .map(|s| format!("{} {}", s.as_str(), n.get(*s)))
            .collect();
        println!("  status:  {}", st.join(", "));
        if !n.by_outcome.is_empty() {
            let oc: Vec<String> = n
                .by_outcome
                .iter()
                .map(|(o, k)| format!("{} {k}", o.map_or("unclassified", Outcome::as_str)))
                .collect();
            println!("  outcome: {}", oc.join(", "));
        }
        for r in &n.unfinished {
            let progress = checkpoint_progress(&a.db, r);
            if r.status == JobStatus::Running {
                println!(
                    "  running: {} (by {}, heartbeat {:.0} s ago; {progress})",
                    r.params, r.owner, r.heartbeat_age
                );
            } else {
                println!("  interrupted: {} ({progress})", r.params);
            }
        }
        let spec = store.spec(c.id).await.map_err(store_error)?;
        if let Ok(r) = serde_json::from_value::<pfrac_sweep::Refine>(spec["refine"].clone()) {
            let rows = store.refine_state(c.id).await.map_err(store_error)?;
            let waves = rows.iter().map(|j| j.wave).max().unwrap_or(0);
            println!(
                "  refine:  {} over [{}, {}], {waves} waves after the start points; {}",
                r.axis,
                r.from,
                r.to,
                bracket_summary(&rows, &r, 0)
            );
        }
        for line in crate::cmd_slurm::status_lines(&store, c.id).await? {
            println!("{line}");
        }
    }
    store.close().await;
    Ok(ExitCode::SUCCESS)
}
