-- Scenes stored before this migration have no `observe.stop_at_grip`: their runs went on after a
-- crack reached the top or bottom grip, which the key now writes as 0 (the default is 1 ξ). As
-- 0004 and 0005 did, this row asks Store::upgrade_scenes to rewrite and re-key such jobs once; a
-- pfrac without this migration refuses the store, so none writes scenes without the key to it.
INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'stop_at_grip');
