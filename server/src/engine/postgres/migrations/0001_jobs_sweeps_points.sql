-- jobs, sweeps and their finished points
-- The SQLite store's schema at its version 3. Times are milliseconds since
-- the epoch, NULL for "not yet"; documents are JSON text, kept byte for byte.
CREATE TABLE jobs (
  id TEXT PRIMARY KEY,
  status TEXT NOT NULL,
  problem TEXT NOT NULL,
  request TEXT NOT NULL,
  spec TEXT NOT NULL,
  idempotency_key TEXT UNIQUE,
  created_ms BIGINT NOT NULL,
  started_ms BIGINT,
  finished_ms BIGINT,
  summary TEXT,
  error TEXT,
  attempts INTEGER NOT NULL DEFAULT 0,
  restarts INTEGER NOT NULL DEFAULT 0,
  result TEXT);
CREATE TABLE sweeps (
  id TEXT PRIMARY KEY,
  status TEXT NOT NULL,
  request TEXT NOT NULL,
  document TEXT NOT NULL,
  idempotency_key TEXT UNIQUE,
  created_ms BIGINT NOT NULL,
  started_ms BIGINT,
  finished_ms BIGINT,
  points BIGINT NOT NULL);
CREATE TABLE sweep_points (
  sweep_id TEXT NOT NULL,
  idx BIGINT NOT NULL,
  status TEXT NOT NULL,
  row TEXT NOT NULL,
  result TEXT,
  PRIMARY KEY (sweep_id, idx));
