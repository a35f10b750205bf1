-- sweeps and their finished points
-- The document once per sweep, and a row per finished point only (an
-- unfinished point is one without a row), so a 100,000-point sweep is
-- accepted with one insert and stays small.
CREATE TABLE sweeps (
  id TEXT PRIMARY KEY,
  status TEXT NOT NULL,
  request TEXT NOT NULL,
  document TEXT NOT NULL,
  idempotency_key TEXT UNIQUE,
  created_ms INTEGER NOT NULL,
  started_ms INTEGER,
  finished_ms INTEGER,
  points INTEGER NOT NULL);
CREATE TABLE sweep_points (
  sweep_id TEXT NOT NULL,
  idx INTEGER NOT NULL,
  status TEXT NOT NULL,
  row TEXT NOT NULL,
  result TEXT,
  PRIMARY KEY (sweep_id, idx)) WITHOUT ROWID;
