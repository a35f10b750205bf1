-- the estimated work of a job, for the express lane's claim
-- As on PostgreSQL: grid intervals x (iterations + 1), written with the
-- submission, so that the express worker takes only short jobs without
-- parsing any spec. NULL for jobs queued before: never express.
ALTER TABLE jobs ADD COLUMN work REAL;
