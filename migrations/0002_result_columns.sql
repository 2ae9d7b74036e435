-- Store format 1, second migration: result.json fields that queries want as columns, taken from
-- the serialised result (the classifier's reason, the onset distance, the smallest det F).
ALTER TABLE results ADD COLUMN outcome_reason TEXT;
ALTER TABLE results ADD COLUMN onset_distance REAL;
ALTER TABLE results ADD COLUMN min_j REAL;
