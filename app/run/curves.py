"""A frame's forces, energies and momenta (sim.world.measures) as summary.json records, and the
run's curves.csv: one row per frame, what a force-displacement curve or an energy balance is
plotted from (docs/cli.md "curves.csv")."""
from __future__ import annotations

import csv
import io
from pathlib import Path

from fissure.app.run.outputs import CURVES
from fissure.render.atomic import write_text

_AXES = ("x", "y", "z")


def _vec(v) -> list[float]:
    return [float(f"{float(c):.9g}") for c in v]


def frame_measures(world) -> dict:
    """The per-frame record's `constraints`, `energy` and `momentum` (docs/cli.md)."""
    m = world.measures()
    return {
        "constraints": [{"name": c.name, "nodes": c.nodes, "force": _vec(c.force), "moment": _vec(c.moment),
                         "centre": _vec(c.centre), "displacement": _vec(c.displacement),
                         "rotation": _vec(c.rotation), "work": float(f"{c.work:.9g}")}
                        for c in m["constraints"]],
        "energy": {k: float(f"{v:.9g}") for k, v in m["energy"].items()},
        "momentum": {k: _vec(v) for k, v in m["momentum"].items()},
    }


def _columns(first: dict) -> list[tuple[str, tuple]]:
    """(column name, path into a record) for every number of a record shaped like `first`."""
    cols = [("frame", ("frame",)), ("time", ("time",))]
    for k, c in enumerate(first.get("constraints", [])):
        for key, short in (("force", "f"), ("moment", "m"), ("displacement", "u"), ("rotation", "r")):
            cols += [(f"{c['name']}_{short}{a}", ("constraints", k, key, i)) for i, a in enumerate(_AXES)]
        cols.append((f"{c['name']}_work", ("constraints", k, "work")))
    cols += [(f"energy_{k}", ("energy", k)) for k in first.get("energy", {})]
    for k in first.get("momentum", {}):
        cols += [(f"momentum_{k}_{a}", ("momentum", k, i)) for i, a in enumerate(_AXES)]
    return cols


def _at(record: dict, path: tuple):
    value = record
    for step in path:
        value = value[step]
    return value


def write_curves(folder: Path, per_frame: list[dict]) -> None:
    """curves.csv from the summary's per-frame records (rewritten whole, so a resumed run's file
    holds all its frames); nothing is written for a run without records or without measures."""
    if not per_frame or "energy" not in per_frame[0]:
        return
    cols = _columns(per_frame[0])
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([name for name, _ in cols])
    for record in per_frame:
        writer.writerow([_at(record, path) for _, path in cols])
    write_text(folder / CURVES, out.getvalue())
