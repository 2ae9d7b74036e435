-- Scenes stored before this migration have no `observe.stop_after_split`: their runs went on to
-- t_end after a split, which the key now writes as 0 (the default is 20 ξ/c_s). As 0004 did for
-- `grips`, this row asks Store::upgrade_scenes to rewrite and re-key such jobs once; a pfrac
-- without this migration refuses the store, so none writes scenes without the key to it.
INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'stop_after_split');
