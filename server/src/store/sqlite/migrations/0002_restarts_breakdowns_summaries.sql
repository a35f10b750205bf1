-- restarts, breakdown errors, summaries of the core's SolveSummary
-- The typed job model: a finished job records the restarts of its solve; a
-- breakdown at u_0 is error type "breakdown", no longer a "solver-error"
-- whose detail starts "numerical breakdown: "; summaries are rebuilt after
-- this runs, by sqlite_schema.cpp (what SQL alone cannot do).
ALTER TABLE jobs ADD COLUMN restarts INTEGER NOT NULL DEFAULT 0;
UPDATE jobs SET error = json_object('type', 'breakdown', 'detail',
    substr(json_extract(error, '$.detail'), length('numerical breakdown: ') + 1))
  WHERE json_extract(error, '$.type') = 'solver-error'
    AND json_extract(error, '$.detail') LIKE 'numerical breakdown: %';
