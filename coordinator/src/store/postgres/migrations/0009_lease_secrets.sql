-- Each lease's secret (issue 18): a random value handed to the worker
-- with the lease, next to its epoch. Fencing stays an exact epoch match;
-- the secret proves that a heartbeat, upload, failure or release comes
-- from the lease's holder (epochs are small counters anyone can guess).
-- NULL for leases made before, or by a binary of schema 8 during a
-- rolling upgrade: those are checked by epoch alone. Additive only, so
-- binaries of schema 8 still run on it.
ALTER TABLE tasks ADD COLUMN lease_secret TEXT;
