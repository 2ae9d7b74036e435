//! The runner: claims jobs from the store and runs them, `jobs` at a time with `threads_per_job`
//! solver threads each, on blocking threads beside the async store. It keeps a heartbeat on its
//! running jobs, records every end (result, interruption, failure) through the store, and stops
//! cleanly when its cancel flag is set: running jobs see the same flag and end `interrupted`.

use crate::store::{Claimed, Finish, JobStatus, Owner, Store, StoreError};
use pfrac_solver::simulation::CheckpointPolicy;
use pfrac_solver::{output, RunOptions, Scene};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How many jobs side by side and how many threads each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Split {
    pub jobs: usize,
    pub threads_per_job: usize,
}

impl Split {
    /// The split for `cores`, from what the user fixed. The default is one thread per job and as
    /// many jobs as cores: measured on this project's 2-core machine, 2 jobs × 1 thread finished
    /// more jobs per hour than 1 job × 2 threads (see README, "Campaigns"), as expected when
    /// independent jobs scale perfectly and one job's threads do not.
    pub fn choose(cores: usize, jobs: Option<usize>, threads_per_job: Option<usize>) -> Split {
        let cores = cores.max(1);
        match (jobs, threads_per_job) {
            (Some(j), Some(t)) => Split {
                jobs: j.max(1),
                threads_per_job: t.max(1),
            },
            (Some(j), None) => Split {
                jobs: j.max(1),
                threads_per_job: (cores / j.max(1)).max(1),
            },
            (None, Some(t)) => Split {
                jobs: (cores / t.max(1)).max(1),
                threads_per_job: t.max(1),
            },
            (None, None) => Split {
                jobs: cores,
                threads_per_job: 1,
            },
        }
    }

    /// More solver threads than cores.
    pub fn oversubscribes(&self, cores: usize) -> bool {
        self.jobs * self.threads_per_job > cores
    }
}

/// The runner's settings.
#[derive(Clone, Debug)]
pub struct RunnerConfig {
    pub split: Split,
    /// An execution failure is retried until a job has failed this many times.
    pub max_failures: u32,
    pub heartbeat_every: Duration,
    /// A running job whose heartbeat is older than this is taken over by another runner.
    pub stale_after: Duration,
    /// Where jobs write their checkpoints (`<key>.pfck`); a job started again — after an
    /// interruption, a SIGKILL, a resubmitted task — continues from its checkpoint.
    pub checkpoint_dir: Option<std::path::PathBuf>,
    /// Wall time between checkpoints of a running job.
    pub checkpoint_every: Duration,
}

impl Default for RunnerConfig {
    fn default() -> Self {
        RunnerConfig {
            split: Split {
                jobs: 1,
                threads_per_job: 1,
            },
            max_failures: 3,
            heartbeat_every: Duration::from_secs(10),
            stale_after: Duration::from_secs(120),
            checkpoint_dir: None,
            checkpoint_every: Duration::from_secs(600),
        }
    }
}

/// What the runner reports as it goes (the CLI turns these into a progress bar or log lines).
#[derive(Clone, Debug)]
pub enum Event {
    Started {
        key: String,
        label: String,
    },
    Finished {
        key: String,
        label: String,
        status: JobStatus,
        outcome: Option<pfrac_solver::Outcome>,
        /// The solver's wall time (0 for failures).
        wall_seconds: f64,
        error: Option<String>,
    },
}

/// What one `run` did.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    pub reclaimed: usize,
    pub started: usize,
    pub completed: usize,
    pub diverged: usize,
    pub failed: usize,
    pub interrupted: usize,
    /// Results that could not be recorded because the job had been taken over.
    pub lost_ownership: usize,
    /// Sum of the solver's wall time over the jobs that ended.
    pub solver_seconds: f64,
    pub wall_seconds: f64,
}

impl Summary {
    /// Adds what another run's jobs did (their counts and solver time), not its reclaimed jobs or
    /// its wall time, which belong to the process that measured them.
    pub fn add_jobs(&mut self, s: &Summary) {
        self.started += s.started;
        self.completed += s.completed;
        self.diverged += s.diverged;
        self.failed += s.failed;
        self.interrupted += s.interrupted;
        self.lost_ownership += s.lost_ownership;
        self.solver_seconds += s.solver_seconds;
    }
}

/// Runs a campaign's jobs from a store.
pub struct Runner {
    pub store: Store,
    pub config: RunnerConfig,
    pub owner: Owner,
    /// Set it to stop: no new claims, running jobs end `interrupted`.
    pub cancel: Arc<AtomicBool>,
}

impl Runner {
    pub fn new(store: Store, config: RunnerConfig) -> Runner {
        Runner {
            store,
            config,
            owner: Owner::this_process(),
            cancel: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Runs until nothing is left to claim or the cancel flag is set.
    pub async fn run<F>(&self, campaign_id: i64, on_event: F) -> Result<Summary, StoreError>
    where
        F: Fn(Event) + Send + Sync + 'static,
    {
        let t0 = Instant::now();
        let reclaimed = self
            .store
            .reclaim(campaign_id, &self.owner, self.config.stale_after)
            .await?;
        let on_event = Arc::new(on_event);
        let active = Arc::new(AtomicUsize::new(0));
        let heartbeat = {
            let store = self.store.clone();
            let owner = self.owner.clone();
            let every = self.config.heartbeat_every;
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(every);
                tick.tick().await;
                loop {
                    tick.tick().await;
                    if let Err(e) = store.heartbeat(&owner).await {
                        tracing::warn!("heartbeat: {e}");
                    }
                }
            })
        };
        let mut slots = tokio::task::JoinSet::new();
        for _ in 0..self.config.split.jobs {
            let store = self.store.clone();
            let owner = self.owner.clone();
            let cancel = self.cancel.clone();
            let cfg = self.config.clone();
            let on_event = on_event.clone();
            let active = active.clone();
            slots.spawn(async move {
                let mut s = Summary::default();
                while !cancel.load(Ordering::SeqCst) {
                    let Some(job) = store.claim(campaign_id, &owner, cfg.max_failures).await?
                    else {
                        break;
                    };
                    active.fetch_add(1, Ordering::SeqCst);
                    s.started += 1;
                    on_event(Event::Started {
                        key: job.key.clone(),
                        label: job.label(),
                    });
                    let threads = cfg.split.threads_per_job;
                    let c = cancel.clone();
                    let j = job.clone();
                    let ck = cfg.checkpoint_dir.as_ref().map(|d| CheckpointPolicy {
                        path: d.join(format!("{}.pfck", job.key)),
                        every_steps: 0,
                        every_seconds: cfg.checkpoint_every.as_secs_f64(),
                    });
                    let ran =
                        tokio::task::spawn_blocking(move || run_job(&j, threads, c, ck)).await;
                    let ran = match ran {
                        Ok(r) => r,
                        Err(e) => Ran::Failed(format!("the solver panicked: {}", panic_text(e))),
                    };
                    let ev = record(&store, &owner, &job, ran, threads, &mut s).await;
                    active.fetch_sub(1, Ordering::SeqCst);
                    match ev {
                        Ok(Some(ev)) => on_event(ev),
                        Ok(None) => {}
                        Err(e) => return Err(e),
                    }
                }
                Ok::<Summary, StoreError>(s)
            });
        }
        let mut total = Summary {
            reclaimed,
            ..Default::default()
        };
        let mut first_err = None;
        while let Some(r) = slots.join_next().await {
            match r {
                Ok(Ok(s)) => total.add_jobs(&s),
                Ok(Err(e)) => {
                    // Stop the other slots too: the store is not usable.
                    self.cancel.store(true, Ordering::SeqCst);
                    first_err.get_or_insert(e);
                }
                Err(e) => {
                    self.cancel.store(true, Ordering::SeqCst);
                    tracing::error!("runner slot: {e}");
                }
            }
        }
        heartbeat.abort();
        total.wall_seconds = t0.elapsed().as_secs_f64();
        match first_err {
            Some(e) => Err(e),
            None => Ok(total),
        }
    }
}

enum Ran {
    Output {
        result: Box<pfrac_solver::RunResult>,
        tips_csv: String,
    },
    Failed(String),
}

fn run_job(
    job: &Claimed,
    threads: usize,
    cancel: Arc<AtomicBool>,
    checkpoint: Option<CheckpointPolicy>,
) -> Ran {
    // The stored canonical JSON is the scene exactly as hashed; parse it back the same way.
    let scene = match Scene::from_canonical_json(&job.scene_json) {
        Ok(s) => s,
        Err(e) => return Ran::Failed(format!("stored scene does not parse: {e}")),
    };
    if let Some(dir) = checkpoint.as_ref().and_then(|p| p.path.parent()) {
        if let Err(e) = std::fs::create_dir_all(dir) {
            return Ran::Failed(format!("checkpoint folder {}: {e}", dir.display()));
        }
    }
    // The solver resumes from the checkpoint when it holds this very scene, writes one when
    // interrupted, and removes it when the run ends.
    let opts = RunOptions {
        threads: Some(threads),
        cancel: Some(cancel),
        progress: None,
        checkpoint,
    };
    match pfrac_solver::run(&scene, opts, Vec::new()) {
        Ok(out) => Ran::Output {
            tips_csv: output::tip_csv(&out.tips),
            result: Box::new(out.result),
        },
        Err(e) => Ran::Failed(format!("scene refused by the solver: {e}")),
    }
}

async fn record(
    store: &Store,
    owner: &Owner,
    job: &Claimed,
    ran: Ran,
    threads: usize,
    s: &mut Summary,
) -> Result<Option<Event>, StoreError> {
    let label = job.label();
    let (how, status, outcome, wall, error) = match &ran {
        Ran::Output { result, tips_csv } => {
            let status = match result.status {
                pfrac_solver::Status::Completed => JobStatus::Completed,
                pfrac_solver::Status::Diverged => JobStatus::Diverged,
                pfrac_solver::Status::Interrupted => JobStatus::Interrupted,
            };
            let how = match status {
                JobStatus::Interrupted => Finish::Interrupted,
                _ => Finish::Result {
                    result,
                    tips_csv,
                    threads,
                },
            };
            (
                how,
                status,
                result.observables.outcome,
                result.wall_seconds,
                result.reason.clone(),
            )
        }
        Ran::Failed(msg) => (
            Finish::Failed(msg.clone()),
            JobStatus::Failed,
            None,
            0.0,
            Some(msg.clone()),
        ),
    };
    let recorded = store.finish(job.id, owner, how).await?;
    if !recorded {
        s.lost_ownership += 1;
        tracing::warn!("{label}: taken over by another runner; this result was dropped");
        return Ok(None);
    }
    s.solver_seconds += wall;
    match status {
        JobStatus::Completed => s.completed += 1,
        JobStatus::Diverged => s.diverged += 1,
        JobStatus::Failed => s.failed += 1,
        JobStatus::Interrupted => s.interrupted += 1,
        JobStatus::Pending | JobStatus::Running => {}
    }
    Ok(Some(Event::Finished {
        key: job.key.clone(),
        label,
        status,
        outcome,
        wall_seconds: wall,
        error,
    }))
}

fn panic_text(e: tokio::task::JoinError) -> String {
    match e.try_into_panic() {
        Ok(p) => p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".into()),
        Err(e) => e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_never_oversubscribes_unless_asked() {
        for cores in 1..=16 {
            for j in [None, Some(1), Some(2), Some(cores)] {
                for t in [None, Some(1), Some(2)] {
                    let s = Split::choose(cores, j, t);
                    if j.is_none() || t.is_none() {
                        assert!(
                            !s.oversubscribes(cores) || s.jobs * s.threads_per_job <= 2.max(cores),
                            "{cores} {j:?} {t:?} {s:?}"
                        );
                    }
                }
            }
        }
        assert_eq!(
            Split::choose(2, None, None),
            Split {
                jobs: 2,
                threads_per_job: 1
            }
        );
        assert_eq!(Split::choose(8, Some(2), None).threads_per_job, 4);
        assert_eq!(Split::choose(8, None, Some(4)).jobs, 2);
    }
}
