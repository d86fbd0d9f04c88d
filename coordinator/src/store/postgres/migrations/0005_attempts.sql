-- Task attempts, as `GET /v1/jobs/{id}/frames/{frame}/attempts` and
-- `dusk log` show them: one row per lease (a task and its epoch), with its
-- worker, start and end, outcome (NULL while it runs; then `done`,
-- `failed`, `released`, `lapsed` or `cancelled`), the failure message and
-- the worker's render log. Frame generations, for requeueing a frame: a
-- requeue starts generation N+1 of the frame, whose image is stored under
-- its own key, and `written_generation` is the newest generation whose
-- image is stored (NULL: none; a frame written by an older binary is
-- generation 0). Additive only, so binaries of schema 4 still run on it.
CREATE TABLE attempts (
    task_id BIGINT NOT NULL REFERENCES tasks(id) ON DELETE CASCADE,
    epoch BIGINT NOT NULL,
    job_id BIGINT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    frame BIGINT NOT NULL,
    worker TEXT NOT NULL,
    started DOUBLE PRECISION NOT NULL,
    ended DOUBLE PRECISION,
    outcome TEXT,
    message TEXT,
    log TEXT,
    PRIMARY KEY (task_id, epoch)
);
CREATE INDEX attempts_by_frame ON attempts(job_id, frame);
CREATE INDEX attempts_open ON attempts(task_id) WHERE outcome IS NULL;
ALTER TABLE frames ADD COLUMN generation BIGINT NOT NULL DEFAULT 0;
ALTER TABLE frames ADD COLUMN written_generation BIGINT;
UPDATE frames SET written_generation = 0 WHERE written;
