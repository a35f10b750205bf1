-- compact job results: the final control and the small members
-- As in the SQLite store's version 4: the final control (doubles, native
-- byte order) and the document's small members; a result stored whole
-- before stays in `result`, byte for byte.
ALTER TABLE jobs ADD COLUMN solution TEXT, ADD COLUMN control BYTEA;
