-- A job's counts kept as it changes (issue 18, item 4): its tasks by
-- state and its frames, total and written, so that a job's status costs
-- the same at 10 frames and at 100,000 (the COUNT(*)s it replaces grew
-- with the job). Triggers keep them, so every change is counted, also
-- one made by a binary of schema 12, which knows nothing of this table.
-- Additive only: schema 12 still runs on it.
--
-- One row a job (SQLite has one writer, so nothing waits on it; the
-- PostgreSQL schema shards it), made with the job and deleted with it
-- (ON DELETE CASCADE). The triggers on tasks and frames only update it,
-- so one that fires after the row went (a job's delete) changes nothing.
-- A task's state is counted in `failed` unless it is one of the other
-- four, as TaskCounts counts it.
CREATE TABLE job_counts (
    job_id INTEGER PRIMARY KEY REFERENCES jobs(id) ON DELETE CASCADE,
    queued INTEGER NOT NULL DEFAULT 0,
    leased INTEGER NOT NULL DEFAULT 0,
    done INTEGER NOT NULL DEFAULT 0,
    failed INTEGER NOT NULL DEFAULT 0,
    cancelled INTEGER NOT NULL DEFAULT 0,
    frames INTEGER NOT NULL DEFAULT 0,
    frames_written INTEGER NOT NULL DEFAULT 0
);

CREATE TRIGGER job_counts_open AFTER INSERT ON jobs BEGIN
    INSERT INTO job_counts (job_id) VALUES (NEW.id);
END;

CREATE TRIGGER job_counts_task_inserted AFTER INSERT ON tasks BEGIN
    UPDATE job_counts SET
        queued = queued + (NEW.state = 'queued'),
        leased = leased + (NEW.state = 'leased'),
        done = done + (NEW.state = 'done'),
        failed = failed + (NEW.state NOT IN ('queued', 'leased', 'done', 'cancelled')),
        cancelled = cancelled + (NEW.state = 'cancelled')
    WHERE job_id = NEW.job_id;
END;

-- A task never changes job.
CREATE TRIGGER job_counts_task_moved AFTER UPDATE OF state ON tasks
WHEN OLD.state IS NOT NEW.state BEGIN
    UPDATE job_counts SET
        queued = queued + (NEW.state = 'queued') - (OLD.state = 'queued'),
        leased = leased + (NEW.state = 'leased') - (OLD.state = 'leased'),
        done = done + (NEW.state = 'done') - (OLD.state = 'done'),
        failed = failed + (NEW.state NOT IN ('queued', 'leased', 'done', 'cancelled'))
            - (OLD.state NOT IN ('queued', 'leased', 'done', 'cancelled')),
        cancelled = cancelled + (NEW.state = 'cancelled') - (OLD.state = 'cancelled')
    WHERE job_id = NEW.job_id;
END;

CREATE TRIGGER job_counts_task_deleted AFTER DELETE ON tasks BEGIN
    UPDATE job_counts SET
        queued = queued - (OLD.state = 'queued'),
        leased = leased - (OLD.state = 'leased'),
        done = done - (OLD.state = 'done'),
        failed = failed - (OLD.state NOT IN ('queued', 'leased', 'done', 'cancelled')),
        cancelled = cancelled - (OLD.state = 'cancelled')
    WHERE job_id = OLD.job_id;
END;

CREATE TRIGGER job_counts_frame_inserted AFTER INSERT ON frames BEGIN
    UPDATE job_counts SET frames = frames + 1, frames_written = frames_written + (NEW.written != 0)
    WHERE job_id = NEW.job_id;
END;

CREATE TRIGGER job_counts_frame_written AFTER UPDATE OF written ON frames
WHEN (OLD.written != 0) IS NOT (NEW.written != 0) BEGIN
    UPDATE job_counts SET frames_written = frames_written + (NEW.written != 0) - (OLD.written != 0)
    WHERE job_id = NEW.job_id;
END;

CREATE TRIGGER job_counts_frame_deleted AFTER DELETE ON frames BEGIN
    UPDATE job_counts SET frames = frames - 1, frames_written = frames_written - (OLD.written != 0)
    WHERE job_id = OLD.job_id;
END;

-- The counts of the jobs there already.
INSERT INTO job_counts (job_id) SELECT id FROM jobs;
UPDATE job_counts SET (queued, leased, done, failed, cancelled) = (
    SELECT TOTAL(state = 'queued'), TOTAL(state = 'leased'), TOTAL(state = 'done'),
        TOTAL(state NOT IN ('queued', 'leased', 'done', 'cancelled')), TOTAL(state = 'cancelled')
    FROM tasks WHERE tasks.job_id = job_counts.job_id);
UPDATE job_counts SET (frames, frames_written) = (
    SELECT COUNT(*), TOTAL(written != 0) FROM frames WHERE frames.job_id = job_counts.job_id);

-- The job's view also counts its suspect frames (store/check.rs): read
-- from the few there are (usually none), not from every frame of the job.
CREATE INDEX frames_suspect ON frames(job_id) WHERE suspect = 1;
