-- the estimated work of a job, for the express lane's claim
-- A job's estimated work (grid intervals x (iterations + 1)), written with
-- the submission, so that an express worker claims only short jobs. NULL
-- for jobs queued before: never express.
ALTER TABLE jobs ADD COLUMN work DOUBLE PRECISION;
