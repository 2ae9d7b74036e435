-- The pfrac store, format 1: campaigns, their jobs, one result per finished job, and the tip
-- series. Embedded in the binary with sqlx::migrate!; documented in README.md ("The store").
-- Times: *_at are UTC ISO-8601 text; heartbeat is Unix seconds.

CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
INSERT INTO meta (key, value) VALUES ('format', 'pfrac-store'), ('format_version', '1');

CREATE TABLE campaigns (
    id             INTEGER PRIMARY KEY,
    name           TEXT NOT NULL UNIQUE,
    source_path    TEXT NOT NULL,          -- the campaign file it was last registered from
    source_text    TEXT NOT NULL,          -- that file's text
    spec_json      TEXT NOT NULL,          -- {"base": scene table, "axes": {...}}: what edits are compared against
    solver_version TEXT NOT NULL,
    created_at     TEXT NOT NULL,
    updated_at     TEXT NOT NULL
);

CREATE TABLE jobs (
    id                INTEGER PRIMARY KEY,
    campaign_id       INTEGER NOT NULL REFERENCES campaigns(id),
    key               TEXT NOT NULL,       -- blake3(solver_version \n canonical scene json), hex
    ordinal           INTEGER NOT NULL,    -- position in the expansion: the run order
    params_json       TEXT NOT NULL,       -- this point's axis values, e.g. {"e_c":0.02,"material":"nh"}
    scene_json        TEXT NOT NULL,       -- the canonical resolved scene (every default filled in)
    material          TEXT NOT NULL,
    e_c               REAL NOT NULL,
    gamma0_over_mu_xi REAL NOT NULL,       -- Γ0/μξ = 2.86630 e_c
    w_over_gamma0     REAL NOT NULL,
    beta              REAL NOT NULL,
    seed              INTEGER NOT NULL,
    t_end             REAL NOT NULL,
    h                 REAL NOT NULL,       -- resolution: h, dt_factor, lx, ly
    dt_factor         REAL NOT NULL,
    lx                REAL NOT NULL,
    ly                REAL NOT NULL,
    solver_version    TEXT NOT NULL,
    status            TEXT NOT NULL DEFAULT 'pending'
                      CHECK (status IN ('pending', 'running', 'interrupted', 'completed', 'diverged', 'failed')),
    attempts          INTEGER NOT NULL DEFAULT 0,   -- times started
    failures          INTEGER NOT NULL DEFAULT 0,   -- execution failures (retried up to a limit)
    owner             TEXT,                -- host:pid:nonce of the process running it
    host              TEXT,                -- host of the last start
    pid               INTEGER,
    heartbeat         REAL,
    last_error        TEXT,
    created_at        TEXT NOT NULL,
    started_at        TEXT,
    finished_at       TEXT,
    UNIQUE (campaign_id, key)
);
CREATE INDEX jobs_by_status ON jobs (campaign_id, status, ordinal);
-- What a runner claims next, in run order, without scanning finished jobs.
CREATE INDEX jobs_runnable ON jobs (campaign_id, ordinal) WHERE status IN ('pending', 'interrupted');

-- One row per finished job (completed or diverged), written in the same transaction as the job's
-- final status. The PRIMARY KEY makes a second result for a job impossible.
CREATE TABLE results (
    job_id         INTEGER PRIMARY KEY REFERENCES jobs(id),
    status         TEXT NOT NULL,          -- result.json status: completed | diverged
    outcome        TEXT,                   -- arrested | straight | oscillatory | tip-split | inconclusive | NULL
    split_kind     TEXT,
    reason         TEXT,
    v_steady       REAL,
    v_onset        REAL,
    wavelength     REAL,
    amplitude      REAL,
    periods        REAL,
    ell_05         REAL,
    ell_03         REAL,
    gamma_measured REAL,
    distance       REAL,
    steps          INTEGER,
    cells          INTEGER,
    wall_seconds   REAL,
    eps0           REAL,
    x_tip          REAL,
    y_tip          REAL,
    t_final        REAL,
    host           TEXT,
    threads        INTEGER,
    result_json    TEXT NOT NULL,          -- result.json, whole
    finished_at    TEXT NOT NULL
);

-- The tip log of each finished job, as tip.csv text (header line first).
CREATE TABLE tip_series (
    job_id INTEGER PRIMARY KEY REFERENCES jobs(id),
    csv    TEXT NOT NULL
);
