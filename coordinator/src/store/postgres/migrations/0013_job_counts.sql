-- A job's counts kept as it changes (issue 18, item 4): its tasks by
-- state and its frames, total and written, so that a job's status costs
-- the same at 10 frames and at 100,000 (the COUNT(*)s it replaces grew
-- with the job). Triggers keep them, so every change is counted, also
-- one made by a binary of schema 12 during a rolling upgrade, which
-- knows nothing of this table. Additive only: schema 12 still runs on it.
--
-- Each job has 8 rows for its tasks (`shard`, a task's id % 8), summed
-- on read: concurrent leases of one job, on any replica, update
-- different rows, where one row a job would make each wait for the
-- previous lease's commit. Its frames are counted in a ninth row (shard
-- 8) that no lease or upload touches: a frame is marked written while
-- its job's row is locked (mark_written), and waiting there for a row a
-- lease holds, while that lease waits for the job's row to check its
-- attempt's foreign key, is a deadlock (measured: one every few leases
-- with the frames in the tasks' rows). A job's rows are made with it
-- (and go with it: ON DELETE CASCADE), so the triggers on tasks and
-- frames only update rows, and one that fires after its job's rows went
-- (a job's delete) changes nothing.
--
-- The triggers on tasks are statement-level, over transition tables:
-- inserting a job's 100,000 tasks, or cancelling them, is one grouped
-- update of its 8 rows, not 100,000 (BENCHMARKS.md, "Job counts"). A
-- statement that changes no task's state (a heartbeat) updates nothing.
-- The update trigger on frames is row-level: transition tables cannot be
-- narrowed to a column, and frames are updated at every accepted tile
-- (`tiles_done`) but marked written or requeued one at a time.
CREATE TABLE job_counts (
    job_id BIGINT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    shard SMALLINT NOT NULL,
    queued BIGINT NOT NULL DEFAULT 0,
    leased BIGINT NOT NULL DEFAULT 0,
    done BIGINT NOT NULL DEFAULT 0,
    -- Every state but the four others, as TaskCounts counts them.
    failed BIGINT NOT NULL DEFAULT 0,
    cancelled BIGINT NOT NULL DEFAULT 0,
    frames BIGINT NOT NULL DEFAULT 0,
    frames_written BIGINT NOT NULL DEFAULT 0,
    PRIMARY KEY (job_id, shard)
);

CREATE FUNCTION job_counts_open() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    INSERT INTO job_counts (job_id, shard) SELECT NEW.id, s FROM generate_series(0, 8) AS s;
    RETURN NULL;
END $$;
CREATE TRIGGER job_counts_open AFTER INSERT ON jobs
    FOR EACH ROW EXECUTE FUNCTION job_counts_open();

-- Adds the changes `deltas` (rows of job_counts: a job, a shard, what
-- to add) to the counts, summed by row first; rows nothing changes in
-- are left unlocked. The jobs' rows are key-share locked first, as the
-- foreign key checks of the statement's own inserts (attempts,
-- acceptances) lock them, so that no transaction holds a counts' row
-- while it waits for a job's: a lease holding one while it queued behind
-- mark_written's lock of the job, which waited for an upload's key-share
-- lock, whose upload waited for the lease's counts' row, deadlocked.
CREATE FUNCTION job_counts_add(deltas job_counts[]) RETURNS void LANGUAGE plpgsql AS $$
BEGIN
    -- plpgsql, not sql: its statements' plans are kept for the session,
    -- where a sql function's are made again at every call (a trigger's
    -- cost, at every lease and heartbeat).
    PERFORM 1 FROM jobs WHERE id IN (
        SELECT job_id FROM unnest(deltas)
        WHERE (queued, leased, done, failed, cancelled, frames, frames_written)
            <> (0, 0, 0, 0, 0, 0, 0))
    ORDER BY id FOR KEY SHARE;
    UPDATE job_counts c SET queued = c.queued + d.queued, leased = c.leased + d.leased,
        done = c.done + d.done, failed = c.failed + d.failed,
        cancelled = c.cancelled + d.cancelled, frames = c.frames + d.frames,
        frames_written = c.frames_written + d.frames_written
    FROM (SELECT job_id, shard, SUM(queued) AS queued, SUM(leased) AS leased,
              SUM(done) AS done, SUM(failed) AS failed, SUM(cancelled) AS cancelled,
              SUM(frames) AS frames, SUM(frames_written) AS frames_written
          FROM unnest(deltas) GROUP BY job_id, shard) d
    WHERE c.job_id = d.job_id AND c.shard = d.shard
      AND (d.queued, d.leased, d.done, d.failed, d.cancelled, d.frames, d.frames_written)
          <> (0, 0, 0, 0, 0, 0, 0);
END $$;

-- `n` tasks of job `job` in `state` (n < 0: leaving it), as a delta.
CREATE FUNCTION job_counts_tasks(job BIGINT, task BIGINT, state TEXT, n BIGINT)
RETURNS job_counts LANGUAGE sql IMMUTABLE AS $$
    SELECT job, (task % 8)::SMALLINT,
        CASE WHEN state = 'queued' THEN n ELSE 0 END,
        CASE WHEN state = 'leased' THEN n ELSE 0 END,
        CASE WHEN state = 'done' THEN n ELSE 0 END,
        CASE WHEN state IN ('queued', 'leased', 'done', 'cancelled') THEN 0 ELSE n END,
        CASE WHEN state = 'cancelled' THEN n ELSE 0 END,
        0::BIGINT, 0::BIGINT
$$;

CREATE FUNCTION job_counts_tasks_inserted() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM job_counts_add(ARRAY(
        SELECT job_counts_tasks(job_id, id % 8, state, COUNT(*)) FROM new_rows
        GROUP BY job_id, id % 8, state));
    RETURN NULL;
END $$;
CREATE TRIGGER job_counts_tasks_inserted AFTER INSERT ON tasks
    REFERENCING NEW TABLE AS new_rows
    FOR EACH STATEMENT EXECUTE FUNCTION job_counts_tasks_inserted();

CREATE FUNCTION job_counts_tasks_updated() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    -- Most updates (heartbeats, the lease query's expiry of nothing)
    -- change no task's state.
    IF NOT EXISTS (SELECT 1 FROM new_rows n JOIN old_rows o ON o.id = n.id
                   WHERE n.state IS DISTINCT FROM o.state) THEN
        RETURN NULL;
    END IF;
    PERFORM job_counts_add(ARRAY(
        SELECT job_counts_tasks(job_id, id % 8, state, COUNT(*)) FROM new_rows
        GROUP BY job_id, id % 8, state
        UNION ALL
        SELECT job_counts_tasks(job_id, id % 8, state, -COUNT(*)) FROM old_rows
        GROUP BY job_id, id % 8, state));
    RETURN NULL;
END $$;
CREATE TRIGGER job_counts_tasks_updated AFTER UPDATE ON tasks
    REFERENCING OLD TABLE AS old_rows NEW TABLE AS new_rows
    FOR EACH STATEMENT EXECUTE FUNCTION job_counts_tasks_updated();

CREATE FUNCTION job_counts_tasks_deleted() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM job_counts_add(ARRAY(
        SELECT job_counts_tasks(job_id, id % 8, state, -COUNT(*)) FROM old_rows
        GROUP BY job_id, id % 8, state));
    RETURN NULL;
END $$;
CREATE TRIGGER job_counts_tasks_deleted AFTER DELETE ON tasks
    REFERENCING OLD TABLE AS old_rows
    FOR EACH STATEMENT EXECUTE FUNCTION job_counts_tasks_deleted();

-- `n` frames of job `job` of which `written` are written, as a delta of
-- its frames' row.
CREATE FUNCTION job_counts_frames(job BIGINT, n BIGINT, written BIGINT)
RETURNS job_counts LANGUAGE sql IMMUTABLE AS $$
    SELECT job, 8::SMALLINT, 0::BIGINT, 0::BIGINT, 0::BIGINT, 0::BIGINT, 0::BIGINT, n, written
$$;

CREATE FUNCTION job_counts_frames_inserted() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM job_counts_add(ARRAY(
        SELECT job_counts_frames(job_id, COUNT(*), COUNT(*) FILTER (WHERE written))
        FROM new_rows GROUP BY job_id));
    RETURN NULL;
END $$;
CREATE TRIGGER job_counts_frames_inserted AFTER INSERT ON frames
    REFERENCING NEW TABLE AS new_rows
    FOR EACH STATEMENT EXECUTE FUNCTION job_counts_frames_inserted();

CREATE FUNCTION job_counts_frames_deleted() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM job_counts_add(ARRAY(
        SELECT job_counts_frames(job_id, -COUNT(*), -COUNT(*) FILTER (WHERE written))
        FROM old_rows GROUP BY job_id));
    RETURN NULL;
END $$;
CREATE TRIGGER job_counts_frames_deleted AFTER DELETE ON frames
    REFERENCING OLD TABLE AS old_rows
    FOR EACH STATEMENT EXECUTE FUNCTION job_counts_frames_deleted();

CREATE FUNCTION job_counts_frame_written() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    UPDATE job_counts SET frames_written = frames_written + CASE WHEN NEW.written THEN 1 ELSE -1 END
    WHERE job_id = NEW.job_id AND shard = 8;
    RETURN NULL;
END $$;
CREATE TRIGGER job_counts_frame_written AFTER UPDATE OF written ON frames
    FOR EACH ROW WHEN (OLD.written IS DISTINCT FROM NEW.written)
    EXECUTE FUNCTION job_counts_frame_written();

-- The counts of the jobs there already.
INSERT INTO job_counts (job_id, shard) SELECT id, s FROM jobs, generate_series(0, 8) AS s;
SELECT job_counts_add(ARRAY(
    SELECT job_counts_tasks(job_id, id % 8, state, COUNT(*)) FROM tasks
    GROUP BY job_id, id % 8, state));
SELECT job_counts_add(ARRAY(
    SELECT job_counts_frames(job_id, COUNT(*), COUNT(*) FILTER (WHERE written))
    FROM frames GROUP BY job_id));

-- The job's view also counts its suspect frames (store/check.rs): read
-- from the few there are (usually none), not from every frame of the job.
CREATE INDEX frames_suspect ON frames(job_id) WHERE suspect;
