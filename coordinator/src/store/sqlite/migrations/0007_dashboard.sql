-- The web dashboard: sign-in sessions (the cookie's SHA-256, never the
-- cookie itself, with the session's CSRF token and expiry), the event
-- log the live stream replays from (ids only grow: AUTOINCREMENT, so ids
-- of pruned rows are never reused), each tile attempt's measured cost and
-- error (the heat map's colours), and who submitted a job. Additive only,
-- so binaries of schema 6 still run on it (they publish no events).
CREATE TABLE sessions (
    id TEXT PRIMARY KEY,
    csrf TEXT NOT NULL,
    created REAL NOT NULL,
    expires REAL NOT NULL
);
CREATE INDEX sessions_by_expiry ON sessions(expires);
CREATE TABLE events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    at REAL NOT NULL,
    kind TEXT NOT NULL,
    data TEXT NOT NULL
);
CREATE INDEX events_by_time ON events(at);
ALTER TABLE attempts ADD COLUMN wall_seconds REAL;
ALTER TABLE attempts ADD COLUMN cpu_seconds REAL;
ALTER TABLE attempts ADD COLUMN rmse REAL;
ALTER TABLE jobs ADD COLUMN submitted_by TEXT;
