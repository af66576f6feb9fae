"""Resources checked before a run allocates anything: the tets the scene's shapes will make and
the memory the run will need, against the memory the machine has free (or --max-memory)."""
from __future__ import annotations

from app.errors import UserError

BASE_BYTES = 250e6  # Taichi, the device pool's floor (8,192 tets) and the interpreter
BYTES_PER_TET = 5e3  # device fields, node-splitting capacity, host topology (measured: 540 MB at 84k tets)
BYTES_PER_SAMPLE = 48  # render buffers per supersample: depth key, colour, shadow lookups


def estimated_tets(spec) -> int:
    """Tets of the generated objects (exact for boxes, within a few percent for other shapes and
    surfaces: sim.meshing.stuffing.tets_estimate); mesh files count as 0 (known when read)."""
    from app.build.shapes import estimated_tets as object_tets

    return sum(object_tets(o, f"objects[{i}]") for i, o in enumerate(spec.objects) if o.generated)


def estimated_bytes(spec) -> tuple[int, float]:
    """(tets, bytes) of a run of `spec`."""
    tets = estimated_tets(spec)
    w, h = spec.render.res
    samples = w * h * spec.render.supersample**2
    return tets, BASE_BYTES + BYTES_PER_TET * max(tets, 8192) + BYTES_PER_SAMPLE * samples


def available_bytes() -> float | None:
    """MemAvailable of /proc/meminfo (None where there is none)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def parse_memory(text: str) -> float:
    """'8G', '512M', '2.5g', '1000000' (bytes) -> bytes; UserError otherwise."""
    units = {"k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}
    t = text.strip().lower().removesuffix("b")
    try:
        value = float(t[:-1]) * units[t[-1]] if t and t[-1] in units else float(t)
    except ValueError:
        value = -1.0
    if not value > 0:
        raise UserError(f"--max-memory {text}: expected a size such as 8G, 512M or a number of bytes")
    return value


def _gb(x: float) -> str:
    return f"{x / 1e9:.3g} GB"


def check_resources(spec, max_memory: float | None = None) -> tuple[int, float]:
    """Refuse, with one line naming the figures, a run that needs more memory than the limit
    (--max-memory, else what the machine has free); returns (tets, bytes)."""
    tets, need = estimated_bytes(spec)
    limit = max_memory if max_memory is not None else available_bytes()
    if limit is not None and need > limit:
        what = f"the scene makes about {tets:.3g} tets" if tets > 1e6 else f"{tets} tets"
        w, h = spec.render.res
        raise UserError(f"{spec.source.name}: a run needs about {_gb(need)} ({what}, frames of {w}x{h} with "
                        f"{spec.render.supersample}x{spec.render.supersample} supersampling); "
                        f"{'the limit is' if max_memory is not None else 'this machine has'} {_gb(limit)}"
                        f"{'' if max_memory is not None else ' free (--max-memory sets the limit)'}")
    return tets, need


def check_render_memory(res, supersample: int) -> None:
    """`fissure render`: refuse frames whose buffers would not fit in the free memory."""
    need = BASE_BYTES + BYTES_PER_SAMPLE * res[0] * res[1] * supersample**2
    free = available_bytes()
    if free is not None and need > free:
        raise UserError(f"--res {res[0]}x{res[1]}: frames need about {_gb(need)} with {supersample}x{supersample} "
                        f"supersampling; this machine has {_gb(free)} free")
