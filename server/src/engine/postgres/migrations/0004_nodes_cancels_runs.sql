-- nodes, cross-node cancel requests and the run log
-- Many nodes on one database: the live nodes, a cancel asked on one node
-- for a job another runs, and one row per run of a job (who ran it under
-- which lease, from when to when) for the audit that no job ever ran twice
-- at once.
CREATE TABLE nodes (
  id TEXT PRIMARY KEY,
  role TEXT NOT NULL,
  workers INTEGER NOT NULL,
  lease_seconds DOUBLE PRECISION NOT NULL,
  started_at TIMESTAMPTZ NOT NULL DEFAULT clock_timestamp(),
  heartbeat_at TIMESTAMPTZ NOT NULL DEFAULT clock_timestamp());
ALTER TABLE jobs ADD COLUMN cancel_requested BOOLEAN NOT NULL DEFAULT false;
CREATE TABLE job_runs (
  job_id TEXT NOT NULL,
  node TEXT NOT NULL,
  lease_token BIGINT PRIMARY KEY,
  attempt INTEGER NOT NULL,
  started_at TIMESTAMPTZ NOT NULL DEFAULT clock_timestamp(),
  ended_at TIMESTAMPTZ,
  outcome TEXT);
CREATE INDEX job_runs_job ON job_runs (job_id);
