-- The dashboard's times and the job's plan (GET /v1/jobs, .../timeline,
-- .../plan, /v1/farm): when a job was first leased and when it ended
-- (done, failed or cancelled; cleared when it runs again), when each
-- frame's image of its current generation was stored (cleared by a
-- requeue), and the overrides a job was submitted with (a JSON object;
-- NULL for jobs submitted before). They are set by the transactions that
-- lease, end, write and submit. Rows from before are filled in from what
-- the farm recorded: the first attempt, the last attempt end, acceptance
-- or delivery of an ended job, and a written frame's last acceptance. The
-- indexes serve the job list's filters (a range of jobs of one state; the
-- names, newest first, without reading the rows with their scenes) and the
-- farm overview's tiles a minute and recently finished frames, each a
-- bounded range read.
-- Additive only, so binaries of schema 7 still run on it (a job one of
-- them starts or ends shows no start or end).
ALTER TABLE jobs ADD COLUMN started REAL;
ALTER TABLE jobs ADD COLUMN ended REAL;
ALTER TABLE jobs ADD COLUMN overrides TEXT;
ALTER TABLE frames ADD COLUMN written_at REAL;
UPDATE jobs SET started = COALESCE(
    (SELECT MIN(started) FROM attempts WHERE job_id = jobs.id),
    (SELECT MIN(accepted_at) FROM acceptances WHERE job_id = jobs.id));
UPDATE jobs SET ended = (SELECT MAX(t) FROM (
        SELECT MAX(ended) AS t FROM attempts WHERE job_id = jobs.id
        UNION ALL SELECT MAX(accepted_at) FROM acceptances WHERE job_id = jobs.id
        UNION ALL SELECT MAX(finished_at) FROM deliveries WHERE job_id = jobs.id) AS ends)
    WHERE state IN ('done', 'failed', 'cancelled');
UPDATE frames SET written_at = (SELECT MAX(a.accepted_at)
        FROM tasks t JOIN acceptances a ON a.task_id = t.id
        WHERE t.job_id = frames.job_id AND t.frame = frames.frame)
    WHERE written = 1;
CREATE INDEX jobs_by_state ON jobs(state, id);
CREATE INDEX jobs_by_id_name ON jobs(id, name);
CREATE INDEX frames_by_written_at ON frames(written_at) WHERE written_at IS NOT NULL;
CREATE INDEX acceptances_by_time ON acceptances(accepted_at);
