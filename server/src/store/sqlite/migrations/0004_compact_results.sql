-- compact job results: the final control and the small members
-- A job's result is its final control (a BLOB of doubles) and the
-- document's small members (`solution`); the arrays a forward and a
-- backward pass give back are recomputed on read. Results stored whole
-- before stay in `result`, byte for byte.
ALTER TABLE jobs ADD COLUMN solution TEXT;
ALTER TABLE jobs ADD COLUMN control BLOB;
