-- Campaigns that refine themselves ([refine] in the campaign file, see crates/sweep/src/refine.rs).
-- `wave` is the refinement wave a job was added in: 0 for every job a campaign file expands to (all
-- jobs of a campaign without [refine], and the `start` points of each column of one with it), n for
-- the points the n-th wave placed inside the brackets of waves 0..n-1. The next wave is derived
-- from the stored results and these numbers alone.
-- `result_of` names the job (of another campaign) whose result a job took on registration instead
-- of running: the same key is the same scene and solver, so the same result. NULL: it ran here.
ALTER TABLE jobs ADD COLUMN wave INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN result_of INTEGER REFERENCES jobs(id);
CREATE INDEX jobs_by_key ON jobs (key);
