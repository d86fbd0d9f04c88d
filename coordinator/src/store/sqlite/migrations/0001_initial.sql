-- The schema the embedded farm ran on before schemas were versioned
-- (IF NOT EXISTS: such a database is adopted as version 1 as it is).
CREATE TABLE IF NOT EXISTS jobs (
    -- AUTOINCREMENT: a deleted job's id is never given to a new job.
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL,
    priority INTEGER NOT NULL,
    state TEXT NOT NULL,
    error TEXT,
    max_attempts INTEGER NOT NULL,
    created REAL NOT NULL,
    scene TEXT NOT NULL,
    width INTEGER NOT NULL,
    height INTEGER NOT NULL,
    tile INTEGER NOT NULL,
    build TEXT,
    client_token TEXT UNIQUE
);
CREATE TABLE IF NOT EXISTS frames (
    job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    frame INTEGER NOT NULL,
    time REAL NOT NULL,
    tiles_total INTEGER NOT NULL,
    tiles_done INTEGER NOT NULL DEFAULT 0,
    wall_seconds REAL NOT NULL DEFAULT 0,
    cpu_seconds REAL NOT NULL DEFAULT 0,
    variance TEXT NOT NULL DEFAULT '0',
    pixels INTEGER NOT NULL DEFAULT 0,
    passes INTEGER NOT NULL DEFAULT 0,
    written INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (job_id, frame)
);
CREATE TABLE IF NOT EXISTS tasks (
    id INTEGER PRIMARY KEY,
    job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    frame INTEGER NOT NULL,
    x INTEGER NOT NULL, y INTEGER NOT NULL, w INTEGER NOT NULL, h INTEGER NOT NULL,
    rank INTEGER NOT NULL,
    state TEXT NOT NULL,
    epoch INTEGER NOT NULL DEFAULT 0,
    worker TEXT,
    lease_expires REAL,
    attempts INTEGER NOT NULL DEFAULT 0,
    last_error TEXT
);
CREATE INDEX IF NOT EXISTS tasks_by_state ON tasks(state, job_id, rank);
CREATE INDEX IF NOT EXISTS tasks_by_frame ON tasks(job_id, frame);
CREATE TABLE IF NOT EXISTS failures (
    task_id INTEGER NOT NULL REFERENCES tasks(id) ON DELETE CASCADE,
    job_id INTEGER NOT NULL,
    worker TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS failures_by_job ON failures(job_id, worker);
