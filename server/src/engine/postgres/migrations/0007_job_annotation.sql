-- a job's name, notes and tags
-- {"name", "notes", "tags"} as PATCH /jobs/{id} set them; NULL: none.
ALTER TABLE jobs ADD COLUMN annotation text;
