"""Resources checked before a command allocates anything: the tets a run's objects will make (generated
shapes and tet mesh files), the images it reads at their decoded size, its frame buffers, and an LDEM
specimen's lattice, against the memory the machine has free (or --max-memory)."""
from __future__ import annotations

from dataclasses import dataclass

from fissure.app.errors import UserError

BASE_BYTES = 250e6  # Taichi, the device pool's floor (8,192 tets) and the interpreter
BYTES_PER_TET = 5e3  # device fields, node-splitting capacity, host topology (measured: 540 MB at 84k tets)
BYTES_PER_SAMPLE = 48  # render buffers per supersample: depth key, colour, shadow lookups
# LDEM: bar and node fields on the device, the G_f field and the host lattice (measured: 131 B a bar
# at f32 and 173 B at f64 for the 3M bars of a 300 mm cube, nodes included)
BYTES_PER_BAR = 200
# the renderer's depth-key buffer is one Taichi ndarray of a frame's samples, indexed with 32-bit
# integers: a larger one wraps (and crashes) instead of failing cleanly
MAX_FRAME_SAMPLES = 2**31 - 1


@dataclass(frozen=True)
class Estimate:
    tets: int
    image_bytes: int  # the images as decoded and as held for the run
    bytes: float  # all of it


def estimated_tets(spec) -> int:
    """Tets of the objects: generated ones within a few percent (exact for boxes:
    sim.meshing.stuffing.tets_estimate), mesh files by the cell count their header gives."""
    from fissure.app.build.mesh_file import tets_in_file
    from fissure.app.build.shapes import estimated_tets as object_tets

    total = 0
    for i, o in enumerate(spec.objects):
        total += object_tets(o, f"objects[{i}]") if o.generated else tets_in_file(o.mesh, f"objects[{i}] ({o.name})")
    return total


def frame_samples(res, supersample: int, where: str) -> int:
    """The samples of one frame; one line (UserError) if its buffers would pass the renderer's limit."""
    w, h = res
    samples = int(w) * int(h) * int(supersample) ** 2
    if samples > MAX_FRAME_SAMPLES:
        raise UserError(f"{where}: a frame of {w}x{h} with {supersample}x{supersample} supersampling is "
                        f"{samples:.3g} samples; the renderer takes at most 2^31 ({MAX_FRAME_SAMPLES + 1:.3g})")
    return samples


def estimated_bytes(spec) -> Estimate:
    """What a run of `spec` will allocate (see the module docstring)."""
    from fissure.app.build.images import scene_image_bytes

    samples = frame_samples(spec.render.res, spec.render.supersample, spec.source.name)
    tets = estimated_tets(spec)
    images = scene_image_bytes(spec)
    need = BASE_BYTES + BYTES_PER_TET * max(tets, 8192) + BYTES_PER_SAMPLE * samples + images
    return Estimate(tets, images, need)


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


def gb(x: float) -> str:
    return f"{x / 1e9:.3g} GB"


def _limit(max_memory: float | None) -> tuple[float | None, str]:
    """(the limit, how a refusal names it): --max-memory, else what the machine has free."""
    if max_memory is not None:
        return max_memory, f"the limit is {gb(max_memory)}"
    free = available_bytes()
    return free, f"this machine has {gb(free or 0)} free (--max-memory sets the limit)"


def check_resources(spec, max_memory: float | None = None) -> Estimate:
    """Refuse, with one line naming the figures, a run that needs more memory than the limit
    (--max-memory, else what the machine has free)."""
    est = estimated_bytes(spec)
    limit, said = _limit(max_memory)
    if limit is not None and est.bytes > limit:
        what = f"the scene makes about {est.tets:.3g} tets" if est.tets > 1e6 else f"{est.tets} tets"
        if est.image_bytes:
            what += f", images of {gb(est.image_bytes)}"
        w, h = spec.render.res
        raise UserError(f"{spec.source.name}: a run needs about {gb(est.bytes)} ({what}, frames of {w}x{h} with "
                        f"{spec.render.supersample}x{spec.render.supersample} supersampling); {said}")
    return est


def check_render_memory(res, supersample: int) -> None:
    """`fissure render`: refuse frames whose buffers would wrap or not fit in the free memory."""
    where = f"--res {res[0]}x{res[1]}"
    need = BASE_BYTES + BYTES_PER_SAMPLE * frame_samples(res, supersample, where)
    limit, said = _limit(None)
    if limit is not None and need > limit:
        raise UserError(f"{where}: frames need about {gb(need)} with {supersample}x{supersample} "
                        f"supersampling; {said}")


def check_lattice_memory(what: str, modules, specimens: int = 1, max_memory: float | None = None) -> None:
    """`fissure ldem`: refuse, before the lattice is built, `specimens` lattices at once (a sweep's
    workers) that need more than the limit."""
    from fissure.sim.ldem.lattice import lattice_counts

    nodes, bars = lattice_counts(modules)
    one = BASE_BYTES + BYTES_PER_BAR * bars
    limit, said = _limit(max_memory)
    if limit is not None and specimens * one > limit:
        at_once = f", {gb(specimens * one)} for {specimens} workers at once" if specimens > 1 else ""
        raise UserError(f"{what}: a lattice of {'x'.join(map(str, modules))} modules ({nodes:.3g} nodes, {bars:.3g} "
                        f"bars) needs about {gb(one)}{at_once}; {said}")
