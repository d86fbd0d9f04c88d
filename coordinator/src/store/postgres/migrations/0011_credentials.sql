-- Named credentials (issue 18, item 7; store/credential.rs): client tokens
-- of their own for people (`dusk-coordinator token add NAME`) and
-- credentials of their own for workers (`POST /v1/workers/register`),
-- beside the farm's two shared tokens. Only each token's SHA-256 is kept.
-- A name has at most one live credential of a kind; a revoked one stays,
-- so a revoked worker cannot register again under its name. Additive
-- only, so binaries of schema 10 still run on it (they know only the
-- shared tokens).
CREATE TABLE credentials (
    hash TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    name TEXT NOT NULL,
    created DOUBLE PRECISION NOT NULL,
    revoked DOUBLE PRECISION
);
CREATE UNIQUE INDEX credentials_live ON credentials(kind, name) WHERE revoked IS NULL;
CREATE INDEX credentials_by_name ON credentials(kind, name);
