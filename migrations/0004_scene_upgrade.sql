-- Scenes stored before this migration left `grips` out; it meant "sliding", the default then (now
-- "clamped", and always written). This row asks Store::upgrade_scenes to rewrite and re-key such
-- jobs once, on the first open by a build that has this migration; it deletes the row in the same
-- transaction, so later opens read one meta row instead of scanning the jobs. A pfrac without this
-- migration refuses the store ("written by a newer pfrac"), so no build that would store scenes
-- without `grips` writes to it afterwards. The table of changed defaults (the solver's
-- model::upgrade) says what each key meant.
INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'grips');
