-- sweep chunks: points claimed in leased index ranges
-- A sweep's points spread across nodes (pg_sweeps.hpp): index ranges
-- claimed and leased as jobs are, the points each holds stored so far (the
-- sweep's counts without a scan of its points), and the node that solved
-- each point. Sweeps of an earlier version get their chunks here, counted
-- from the points they have (an unfinished one's are queued).
CREATE TABLE sweep_chunks (
  sweep_id TEXT NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,
  lo BIGINT NOT NULL,
  hi BIGINT NOT NULL,
  state TEXT NOT NULL DEFAULT 'queued',
  lease_owner TEXT,
  lease_until TIMESTAMPTZ,
  lease_token BIGINT,
  attempts INTEGER NOT NULL DEFAULT 0,
  succeeded BIGINT NOT NULL DEFAULT 0,
  failed BIGINT NOT NULL DEFAULT 0,
  PRIMARY KEY (sweep_id, lo));
CREATE INDEX sweep_chunks_queued ON sweep_chunks (sweep_id, lo) WHERE state = 'queued';
CREATE INDEX sweep_chunks_leased ON sweep_chunks (lease_until) WHERE state = 'running';
ALTER TABLE sweep_points ADD COLUMN node TEXT;
INSERT INTO sweep_chunks (sweep_id, lo, hi, state)
  SELECT s.id, g, least(g + 64, s.points),
    CASE WHEN s.finished_ms IS NULL THEN 'queued' ELSE 'done' END
  FROM sweeps s, generate_series(0, s.points - 1, 64) g;
UPDATE sweep_chunks c SET
  succeeded = (SELECT count(*) FROM sweep_points p WHERE p.sweep_id = c.sweep_id
    AND p.idx >= c.lo AND p.idx < c.hi AND p.status = 'succeeded'),
  failed = (SELECT count(*) FROM sweep_points p WHERE p.sweep_id = c.sweep_id
    AND p.idx >= c.lo AND p.idx < c.hi AND p.status <> 'succeeded');
