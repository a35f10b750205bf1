-- the claims of a sweep's chunks, counted across restarts
-- As on PostgreSQL: a chunk's claims are counted durably before its points
-- run (a release gives its claim back), so a chunk whose points were being
-- solved at each of --max-attempts crashes fails its points as lost
-- instead of taking the server down again on every restart. A chunk with
-- no row has never been claimed.
CREATE TABLE sweep_chunks (
  sweep_id TEXT NOT NULL,
  lo INTEGER NOT NULL,
  attempts INTEGER NOT NULL,
  PRIMARY KEY (sweep_id, lo)) WITHOUT ROWID;
