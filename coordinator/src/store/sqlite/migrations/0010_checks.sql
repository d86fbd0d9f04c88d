-- Verification of workers by re-rendering (issue 18; store/check.rs). A
-- check is an accepted tile leased again to another worker of its job's
-- build and compared with the accepted tile's digest; round 2 is the
-- third render that decides a mismatch. Ids start at 2^40 (CHECK_BASE)
-- so the worker routes tell a check's lease from a task's: the first
-- check is inserted with that id, and rowids go on from there.
-- A quarantined worker gets no leases; `quarantine_evidence` says why.
-- A frame rendered again because a quarantined worker had tiles in it is
-- `suspect` until its new generation is written. Additive only, so
-- binaries of schema 9 still run on it (they neither sample nor lease
-- checks, and do not see a quarantine).
CREATE TABLE checks (
    id INTEGER PRIMARY KEY,
    job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    task_id INTEGER NOT NULL,
    frame INTEGER NOT NULL,
    x INTEGER NOT NULL, y INTEGER NOT NULL, w INTEGER NOT NULL, h INTEGER NOT NULL,
    round INTEGER NOT NULL,
    parent INTEGER,
    origin TEXT NOT NULL,
    expected TEXT NOT NULL,
    exclude TEXT,
    state TEXT NOT NULL,
    epoch INTEGER NOT NULL DEFAULT 0,
    worker TEXT,
    lease_expires REAL,
    lease_secret TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    digest TEXT,
    outcome TEXT,
    created REAL NOT NULL,
    ended REAL
);
CREATE INDEX checks_by_state ON checks(state, id);
CREATE INDEX checks_by_job ON checks(job_id, round);
ALTER TABLE workers ADD COLUMN quarantined REAL;
ALTER TABLE workers ADD COLUMN quarantine_evidence TEXT;
ALTER TABLE frames ADD COLUMN suspect INTEGER NOT NULL DEFAULT 0;
