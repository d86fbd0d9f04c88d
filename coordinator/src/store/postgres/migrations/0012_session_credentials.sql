-- A dashboard session made with a person's own client token (store/
-- credential.rs) keeps that credential's hash, so that the session is
-- the person's (jobs submitted through the dashboard are `submitted_by`
-- them) and ends when the token is revoked (checked at each use, through
-- each replica's short cache of credentials). NULL: made with the shared
-- client token. Additive only, so binaries of schema 11 still run on it
-- (their sessions carry no name).
ALTER TABLE sessions ADD COLUMN credential TEXT;
