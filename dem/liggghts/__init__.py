"""DEM of u-particle columns with LIGGGHTS: clumps, meshes, decks, runner, protocol."""
