-- Neo-Hookean Q1 scenes stored before this migration (pfrac 0.1.0) have no `quadrature`: they took
-- the 2×2 Gauss points in every cell, which the key now writes as "gauss" (the default is
-- "expanded" since pfrac 0.2.0; only neo-Hookean Q1 scenes hold the key). As 0004–0007 did, this
-- row asks Store::upgrade_scenes to rewrite and re-key such jobs once; a pfrac without this
-- migration refuses the store, so none writes them to it again.
INSERT OR REPLACE INTO meta (key, value) VALUES ('upgrade_scenes', 'quadrature');
