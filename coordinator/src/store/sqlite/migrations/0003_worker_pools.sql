-- Worker pools: the tags a job requires (a JSON array of strings) and the
-- tags each worker has. Additive only, so binaries of schema 2 still run
-- on it (they ignore the tags).
ALTER TABLE jobs ADD COLUMN requires TEXT NOT NULL DEFAULT '[]';
ALTER TABLE workers ADD COLUMN tags TEXT NOT NULL DEFAULT '[]';
