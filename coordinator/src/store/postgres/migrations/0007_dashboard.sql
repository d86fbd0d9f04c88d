-- The web dashboard: sign-in sessions (the cookie's SHA-256, never the
-- cookie itself, with the session's CSRF token and expiry), the event
-- log the live stream replays from (a sequence; events are inserted under
-- one advisory lock, so ids commit in order and a reader that has seen id
-- N has seen every id below it), each tile attempt's measured cost and
-- error (the heat map's colours), and who submitted a job. Additive only,
-- so binaries of schema 6 still run on it (they publish no events).
CREATE TABLE sessions (
    id TEXT PRIMARY KEY,
    csrf TEXT NOT NULL,
    created DOUBLE PRECISION NOT NULL,
    expires DOUBLE PRECISION NOT NULL
);
CREATE INDEX sessions_by_expiry ON sessions(expires);
CREATE TABLE events (
    id BIGSERIAL PRIMARY KEY,
    at DOUBLE PRECISION NOT NULL,
    kind TEXT NOT NULL,
    data TEXT NOT NULL
);
CREATE INDEX events_by_time ON events(at);
ALTER TABLE attempts ADD COLUMN wall_seconds DOUBLE PRECISION;
ALTER TABLE attempts ADD COLUMN cpu_seconds DOUBLE PRECISION;
ALTER TABLE attempts ADD COLUMN rmse DOUBLE PRECISION;
ALTER TABLE jobs ADD COLUMN submitted_by TEXT;
