-- Replicas: who assembles a finished frame, the acceptance record of every
-- tile, and the workers seen. Additive only, so binaries of schema 1 still
-- run on it.
ALTER TABLE frames ADD COLUMN assembly_replica TEXT;
ALTER TABLE frames ADD COLUMN assembly_expires REAL;
CREATE INDEX frames_pending ON frames(written, job_id) WHERE written = 0;
CREATE TABLE acceptances (
    task_id INTEGER NOT NULL REFERENCES tasks(id) ON DELETE CASCADE,
    epoch INTEGER NOT NULL,
    job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    worker TEXT NOT NULL,
    replica TEXT NOT NULL,
    accepted_at REAL NOT NULL,
    PRIMARY KEY (task_id, epoch)
);
CREATE INDEX acceptances_by_job ON acceptances(job_id, accepted_at);
CREATE TABLE workers (
    name TEXT PRIMARY KEY,
    build TEXT NOT NULL,
    last_seen REAL NOT NULL
);
