-- SVK scenes stored before this migration have no `svk_j_barrier`: they ran the bare law, with no
-- compression barrier, which the key now writes as 0 (the default is J_b = 0.6; only SVK scenes
-- hold the key). As 0004–0006 did, this row asks Store::upgrade_scenes to rewrite and re-key such
-- jobs once; a pfrac without this migration refuses the store, so none writes them to it again.
INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'svk_j_barrier');
