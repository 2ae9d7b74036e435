-- Scenes stored before this migration (pfrac 0.2.0) have no `phi_tail`: their φ sub-steps ran on
-- every node with 1 − φ ≥ 10⁻⁹, which the key now writes as 1e-9 (the default is 1e-6 since pfrac
-- 0.3.0). As 0004–0009 did, this row asks Store::upgrade_scenes to rewrite and re-key such jobs
-- once; a pfrac without this migration refuses the store, so none writes them to it again.
INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'phi_tail');
