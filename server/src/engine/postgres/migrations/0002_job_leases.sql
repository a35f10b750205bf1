-- job leases: owner, expiry and fencing token
-- The queue's columns for nodes that share the database (pg_queue.hpp): who
-- runs a job, until when, and the token that fences its writes.
ALTER TABLE jobs ADD COLUMN lease_owner TEXT,
  ADD COLUMN lease_until TIMESTAMPTZ,
  ADD COLUMN lease_token BIGINT;
CREATE SEQUENCE job_lease_tokens;
CREATE INDEX jobs_queued ON jobs (id) WHERE status = 'queued';
CREATE INDEX jobs_leased ON jobs (lease_until) WHERE status = 'running';
