-- TNH scenes stored before this migration (pfrac 0.5.0) have no `tnh_inversion`: their law
-- counted an inverted cell as its mirror image, which the key now writes as "mirror" (the default
-- is "signed" since pfrac 0.6.0). As 0004–0010 did, this row asks Store::upgrade_scenes to
-- rewrite and re-key such jobs once; a pfrac without this migration refuses the store, so none
-- writes them to it again.
INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'tnh_inversion');
