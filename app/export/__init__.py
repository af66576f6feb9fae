"""Exports of a run folder's fragments: OBJ, glTF (GLB), VTU + PVD, USD (docs/pipeline.md)."""
