"""Scene files: the dataclasses of their tables (specs; the physics tables are the simulation's own
settings, sim.keys), the loader that validates a TOML file into a SceneSpec (load), the shapes'
keys and defaults (shapes), and the scene-key reference generated from the declarations (docs)."""
