-- Jobs handed to Slurm (`pfrac sweep submit --slurm`): one row per submission of a job as one task
-- of an sbatch array. A job with an `active` row is "submitted": the local runner does not claim it
-- and `submit` does not submit it again. `pfrac sweep collect` ingests the task's result file, or,
-- when Slurm says the task ended without one, clears `active` and puts the job back to be rerun.

CREATE TABLE slurm_tasks (
    id             INTEGER PRIMARY KEY,
    job_id         INTEGER NOT NULL REFERENCES jobs(id),
    slurm_job_id   TEXT NOT NULL,          -- the array's job id, as sbatch printed it
    array_index    INTEGER NOT NULL,       -- SLURM_ARRAY_TASK_ID of this job
    manifest       TEXT NOT NULL,          -- the manifest file the worker reads
    state          TEXT NOT NULL,          -- Slurm's last known state: PENDING, RUNNING, COMPLETED, FAILED, TIMEOUT, CANCELLED, ... or GONE
    exit_code      TEXT,                   -- "0:0" from jobcomp/sacct where known
    active         INTEGER NOT NULL DEFAULT 1,   -- 1 until collect has settled it
    note           TEXT,                   -- how collect settled it
    submitted_at   TEXT NOT NULL,
    updated_at     TEXT NOT NULL
);
CREATE INDEX slurm_tasks_by_job ON slurm_tasks (job_id, active);
CREATE INDEX slurm_tasks_by_array ON slurm_tasks (slurm_job_id, array_index);
