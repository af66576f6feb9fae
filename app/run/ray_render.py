"""`fissure render DIR --ray ADDRESS`: the frames rendered as Ray tasks (app.ray_tasks), each task
a range of frames. A task is sent its fragment files' bytes and sends the PNGs' bytes back, so
the workers need no view of the run folder; the frames are the same bytes as a local render's."""
from __future__ import annotations

import tempfile
from pathlib import Path

from fissure.render.atomic import write_bytes


def render_on_ray(jobs, look_args, address: str, workers: int | None, runtime: tuple, progress) -> None:
    """jobs: (fragment file, colliders file (may be absent), PNG to write) per frame."""
    from fissure.app import ray_tasks
    from fissure.app.runtime import cpu_cores

    workers = workers or cpu_cores()
    threads = runtime[1] or max(1, cpu_cores() // workers)
    ranges = [jobs[i::workers] for i in range(min(workers, len(jobs)))]
    calls = [([(ply.read_bytes(), shapes.read_bytes() if shapes.is_file() else None) for ply, shapes, _ in part],
              look_args, (runtime[0], threads, runtime[2])) for part in ranges]
    done = 0
    with ray_tasks.connected(address, workers * threads) as ray:
        for i, pngs in ray_tasks.completed(ray, _render_range, calls, threads):
            for (_ply, _shapes, png), data in zip(ranges[i], pngs):
                write_bytes(png, data)
            done += len(pngs)
            progress(done)


def _render_range(frames, look_args, runtime) -> list[bytes]:
    """On a Ray worker: the PNG bytes of each (fragment bytes, colliders bytes or None)."""
    from fissure.app.cli.run import render_one
    from fissure.app.runtime import init_taichi

    init_taichi(*runtime)
    out = []
    with tempfile.TemporaryDirectory(prefix="fissure-render-") as tmp:
        folder = Path(tmp)
        for k, (ply, shapes) in enumerate(frames):
            (folder / f"{k}.ply").write_bytes(ply)
            if shapes is not None:
                (folder / f"{k}.colliders.ply").write_bytes(shapes)
            png = folder / f"{k}.png"
            render_one(folder / f"{k}.ply", folder / f"{k}.colliders.ply", png, *look_args)
            out.append(png.read_bytes())
    return out
