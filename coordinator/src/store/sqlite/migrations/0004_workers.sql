-- Workers as GET /v1/workers shows them and `dusk drain` asks them: the
-- host a worker names, whether it obeys drain answers, a drain asked and
-- when it was delivered, its tiles and failures; when a task's lease began
-- (valid while leased_epoch is the task's epoch, so a lease granted by an
-- older binary, which leaves these alone, shows no start); each accepted
-- tile's render time, for the last hour's mean. Additive only, so binaries
-- of schema 3 still run on it (they leave the new columns as they are).
ALTER TABLE workers ADD COLUMN host TEXT;
ALTER TABLE workers ADD COLUMN drains INTEGER NOT NULL DEFAULT 0;
ALTER TABLE workers ADD COLUMN drain_requested REAL;
ALTER TABLE workers ADD COLUMN drained REAL;
ALTER TABLE workers ADD COLUMN tiles_done INTEGER NOT NULL DEFAULT 0;
ALTER TABLE workers ADD COLUMN failures INTEGER NOT NULL DEFAULT 0;
ALTER TABLE tasks ADD COLUMN leased_at REAL;
ALTER TABLE tasks ADD COLUMN leased_epoch INTEGER;
ALTER TABLE acceptances ADD COLUMN wall_seconds REAL;
CREATE INDEX acceptances_by_worker ON acceptances(worker, accepted_at);
