-- Notifications when a job ends: the URL a job's end is POSTed to, the
-- farm's settings (its webhook signing secret, generated once by the first
-- replica to need it), and one delivery per job end, queued in the same
-- transaction as the end and claimed by one replica at a time until its
-- claim lapses. Deliveries outlive their job (no foreign key): the event
-- of a job deleted as it ended is still sent. Additive only, so binaries
-- of schema 5 still run on it (they queue no deliveries).
ALTER TABLE jobs ADD COLUMN notify TEXT;
CREATE TABLE settings (
    name TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE deliveries (
    id BIGSERIAL PRIMARY KEY,
    job_id BIGINT NOT NULL,
    url TEXT NOT NULL,
    job_name TEXT NOT NULL,
    state TEXT NOT NULL,
    error TEXT,
    frames_done BIGINT NOT NULL,
    frames_total BIGINT NOT NULL,
    finished_at DOUBLE PRECISION NOT NULL,
    -- pending, delivered or failed (attempts used up).
    outcome TEXT NOT NULL DEFAULT 'pending',
    attempts BIGINT NOT NULL DEFAULT 0,
    next_attempt DOUBLE PRECISION,
    claim_replica TEXT,
    claim_expires DOUBLE PRECISION,
    last_status BIGINT,
    last_error TEXT,
    delivered_at DOUBLE PRECISION
);
CREATE INDEX deliveries_due ON deliveries(next_attempt) WHERE outcome = 'pending';
CREATE INDEX deliveries_by_job ON deliveries(job_id, id);
