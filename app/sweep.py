"""Sweeps of a scene: the variants of seeds x overrides, each one `fissure run` into its own
folder, locally in worker processes or as Ray tasks, then a table and a contact sheet
(docs/pipeline.md#sweeps).

    out/sweep/v000/ ...        one run folder per variant (frames, fragments, summary.json)
    out/sweep/sweep.csv        one row per variant: its seed and values, status, fragments, ...
    out/sweep/sweep.json       the same, with the command each variant ran
    out/sweep/contact_sheet.png  one frame of every variant, labelled

A variant runs as a fresh `python -m fissure.app run` process (Taichi is bound to one process's
settings); its threads are the cores shared among the workers. A run's frames and fragment files
do not depend on the thread count, so a variant's files are byte for byte those of the same
`fissure run` by hand, and the same on Ray."""
from __future__ import annotations

import csv
import io
import itertools
import json
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path

from fissure.app.errors import RunFailed, UserError

TABLE_CSV, TABLE_JSON, SHEET = "sweep.csv", "sweep.json", "contact_sheet.png"
SHEET_TILE_WIDTH = 320  # px: the contact sheet's tiles are at least this wide
_SEEDS = re.compile(r"\s*(\d+)\s*:\s*(\d+)\s*|\s*\d+\s*(,\s*\d+\s*)*")
COLUMNS = ("variant", "seed", "status", "frames_written", "fragments", "broken_edges", "separated_time",
           "s_per_frame", "wall_s")


@dataclass(frozen=True)
class Variant:
    index: int
    seed: int | None  # None: the scene's own
    settings: tuple[str, ...] = ()  # KEY=VALUE texts
    frames: int = 0  # its run's frames (plan: from the scene as validated)

    @property
    def name(self) -> str:
        return f"v{self.index:03d}"

    def label(self) -> str:
        """What sets it apart, for the contact sheet: seed 3, strength=2e6."""
        parts = [] if self.seed is None else [f"seed {self.seed}"]
        parts += [f"{text.split('=', 1)[0].rsplit('.', 1)[-1]}={text.split('=', 1)[1]}" for text in self.settings]
        return f"{self.name} " + ", ".join(parts)


@dataclass(frozen=True)
class SweepSpec:
    """What every variant shares: the scene and the flags of `fissure run` besides seed and --set."""

    scene: str
    preset: str | None = None
    frames: int | None = None
    res: str | None = None
    settings: tuple[str, ...] = ()  # applied to every variant, before its own
    precision: str = "f32"

    def argv(self, variant: Variant, out: Path, threads: int) -> list[str]:
        args = ["run", self.scene, "--out", str(out), "--quiet", "--force", "--threads", str(threads),
                "--precision", self.precision]
        for flag, value in (("--preset", self.preset), ("--frames", self.frames), ("--res", self.res),
                            ("--seed", variant.seed)):
            if value is not None:
                args += [flag, str(value)]
        for text in (*self.settings, *variant.settings):
            args += ["--set", text]
        return args


def parse_seeds(text: str | None) -> list[int | None]:
    """--seeds A:B (the seeds A to B, both included) or A,B,C; None: the scene's own seed."""
    if text is None:
        return [None]
    match = _SEEDS.fullmatch(str(text))
    if not match:
        raise UserError(f"--seeds {text}: expected A:B (the seeds A to B) or seeds separated by commas, e.g. 1:16")
    if match.group(1) is not None:
        low, high = int(match.group(1)), int(match.group(2))
        if high < low:
            raise UserError(f"--seeds {text}: the last seed is below the first")
        return list(range(low, high + 1))
    return list(dict.fromkeys(int(s) for s in str(text).split(",")))


def split_values(text: str) -> tuple[str, list[str]]:
    """KEY=V1,V2,... -> (KEY, [V1, V2, ...]); commas inside [...] or quotes belong to a value."""
    key, sep, rest = str(text).partition("=")
    if not sep or not key.strip() or not rest.strip():
        raise UserError(f"--set {text}: expected KEY=VALUE or KEY=V1,V2,... with a dotted scene key")
    values, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(rest):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            values.append(rest[start:i])
            start = i + 1
    values.append(rest[start:])
    if any(not v.strip() for v in values):
        raise UserError(f"--set {text}: an empty value between commas")
    return key.strip(), [v.strip() for v in values]


def plan(spec: SweepSpec, seeds: str | None, sets) -> tuple[SweepSpec, list[Variant]]:
    """The sweep's shared settings (a key given one value) and every variant (seeds x each swept
    key's values, in that order), each validated as its run would validate it: a bad value is
    refused before anything runs."""
    from fissure.app import api

    parsed = [split_values(t) for t in sets]
    keys = [key for key, _values in parsed]
    if len(set(keys)) != len(keys):
        twice = next(k for k in keys if keys.count(k) > 1)
        raise UserError(f"--set {twice}: a key given twice; give its values once, separated by commas")
    shared = tuple(f"{key}={values[0]}" for key, values in parsed if len(values) == 1)
    spec = replace(spec, settings=spec.settings + shared)
    axes = [[f"{key}={v}" for v in values] for key, values in parsed if len(values) > 1]
    variants = [Variant(i, seed, tuple(combo))
                for i, (seed, combo) in enumerate(itertools.product(parse_seeds(seeds), itertools.product(*axes)))]
    variants = [replace(v, frames=api.load(spec.scene, preset=spec.preset, frames=spec.frames, res=spec.res,
                                           seed=v.seed, set=[*spec.settings, *v.settings]).frames)
                for v in variants]
    return spec, variants


def check_frame(spec: SweepSpec, variants: list[Variant], frame: int | None) -> None:
    """The contact sheet's frame must be one every variant writes (--frame K)."""
    if frame is None:
        return
    frames = min(v.frames for v in variants)
    if not 0 <= frame < frames:
        raise UserError(f"--frame {frame}: the runs have frames 0..{frames - 1}")


def run_sweep(spec: SweepSpec, variants: list[Variant], out: Path, *, workers: int | None = None,
              ray: str | None = None, frame: int | None = None, force: bool = False, progress=None) -> list[dict]:
    """Run the variants into out/vNNN and write the table and the contact sheet (of frame `frame`,
    default each run's last). `ray`: None runs `workers` local processes (default: one per core),
    "local" a local Ray instance, else a Ray cluster's address. `progress(done, total, row)`
    after each variant. A variant that fails is a row with its status; RunFailed after all if any
    did."""
    from fissure.app.runtime import cpu_cores

    if workers is not None and workers < 1:
        raise UserError(f"--workers {workers}: expected a positive integer")
    _check_out(out, force)
    workers = workers or cpu_cores()
    threads = max(1, cpu_cores() // workers)
    runner = _ray_runner(ray, workers) if ray is not None else _local_runner(workers)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows = []
    try:
        for variant, result in runner(spec, variants, threads, out):
            rows.append(_row(spec, variant, result, out, threads))
            if progress is not None:
                progress(len(rows), len(variants), rows[-1])
    except UserError:  # (a Ray cluster that cannot be reached: nothing ran, nothing is left)
        if created and not rows:
            shutil.rmtree(out, ignore_errors=True)
        raise
    rows.sort(key=lambda r: r["variant"])
    _write_table(rows, out, time.perf_counter() - start, ray)
    _write_sheet(rows, variants, out, frame)
    failed = [r for r in rows if r["status"] != "complete"]
    if failed:
        raise RunFailed(f"{len(failed)} of {len(rows)} variants did not complete ({failed[0]['variant']}: "
                        f"{failed[0]['status']}); the others are in {out}, the table in {out / TABLE_CSV}")
    return rows


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: is a file, expected a folder")
    if (out / TABLE_CSV).exists() and not force:
        raise UserError(f"--out {out}: holds a sweep already; --force replaces it")
    if force:
        for old in out.glob("v[0-9][0-9][0-9]*"):
            shutil.rmtree(old) if old.is_dir() else old.unlink()


def _command(spec: SweepSpec, variant: Variant, out: Path, threads: int) -> list[str]:
    return [sys.executable, "-m", "fissure.app", *spec.argv(variant, out, threads)]


def _local_runner(workers: int):
    def run(spec, variants, threads, out):
        with ThreadPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_run_variant, _command(spec, v, out / v.name, threads)): v for v in variants}
            for future in as_completed(futures):
                yield futures[future], future.result()

    return run


def _run_variant(command: list[str]) -> dict:
    """One variant's `fissure run` in a fresh process: its exit status and last error line."""
    done = subprocess.run(command, capture_output=True, text=True)
    errors = [line for line in done.stderr.splitlines() if line.startswith("fissure: ") and "warning" not in line]
    return {"returncode": done.returncode, "error": errors[-1] if errors else done.stderr.strip()[-300:]}


def _ray_runner(address: str, workers: int):
    from fissure.app import ray_tasks

    ray_tasks.require()  # (Ray missing is said before anything runs)

    def run(spec, variants, threads, out):
        with ray_tasks.connected(address, workers * threads) as ray:
            calls = [(spec, v, threads) for v in variants]
            for i, (result, archive) in ray_tasks.completed(ray, _ray_variant, calls, threads):
                _unpack(archive, out / variants[i].name)
                yield variants[i], result

    return run


def _ray_variant(spec: SweepSpec, variant: Variant, threads: int) -> tuple[dict, bytes]:
    """On a Ray worker: the variant's run in a temporary folder, sent back whole as a tar (the
    driver's folder need not be the worker's)."""
    with tempfile.TemporaryDirectory(prefix="fissure-sweep-") as tmp:
        run = Path(tmp) / "run"
        result = _run_variant(_command(spec, variant, run, threads))
        buffer = io.BytesIO()
        with tarfile.open(fileobj=buffer, mode="w") as tar:
            if run.is_dir():
                tar.add(run, arcname=".")
        return result, buffer.getvalue()


def _unpack(archive: bytes, target: Path) -> None:
    shutil.rmtree(target, ignore_errors=True)
    target.mkdir(parents=True)
    with tarfile.open(fileobj=io.BytesIO(archive), mode="r") as tar:
        tar.extractall(target, filter="data")


def _row(spec: SweepSpec, variant: Variant, result: dict, out: Path, threads: int) -> dict:
    row = {"variant": variant.name, "seed": variant.seed}
    row.update({text.split("=", 1)[0]: text.split("=", 1)[1] for text in variant.settings})
    summary_path = out / variant.name / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    if variant.seed is None:
        row["seed"] = summary.get("seed")
    status = summary.get("status", "failed") if result["returncode"] == 0 else f"failed: {result['error']}"
    row["status"] = status
    for key in COLUMNS[3:]:
        row[key] = summary.get(key)
    row["command"] = " ".join(["fissure", *spec.argv(variant, out / variant.name, threads)])
    return row


def _write_table(rows: list[dict], out: Path, wall: float, ray: str | None) -> None:
    from fissure.render.atomic import write_bytes, write_json

    keys = list(dict.fromkeys(k for row in rows for k in row if k != "command"))
    ordered = [k for k in COLUMNS[:2]] + [k for k in keys if k not in COLUMNS] + list(COLUMNS[2:])
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=ordered, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_bytes(out / TABLE_CSV, text.getvalue().encode())
    write_json(out / TABLE_JSON, {"variants": rows, "wall_s": round(wall, 3), "ray": ray})


def _write_sheet(rows: list[dict], variants: list[Variant], out: Path, frame: int | None) -> None:
    from fissure.app.run.outputs import numbered
    from fissure.render.contact_sheet import contact_sheet

    shown, labels = [], []
    for variant in variants:
        frames = numbered(out / variant.name / "frames", ".png")
        if not frames:
            continue
        pick = frames[-1] if frame is None else out / variant.name / "frames" / f"{frame:04d}.png"
        if pick.is_file():
            shown.append(pick)
            labels.append(variant.label())
    if shown:  # (small frames are enlarged, so that the labels can be read)
        contact_sheet(shown, labels, out / SHEET, min_width=SHEET_TILE_WIDTH, columns=min(4, len(shown)))


def setting_texts(given) -> list[str]:
    """The API's `set`: {key: [values]} (or {key: value}) or KEY=V1,V2,... texts."""
    from fissure.app.api import toml_value

    if given is None:
        return []
    if isinstance(given, str):
        raise UserError(f"set = {given!r}: expected a dict of key: [values] or a list of 'KEY=V1,V2' texts")
    if not isinstance(given, dict):
        return [str(t) for t in given]
    texts = []
    for key, values in given.items():
        values = values if isinstance(values, (list, tuple)) else [values]
        texts.append(f"{key}=" + ",".join(v if isinstance(v, str) else toml_value(v, key) for v in values))
    return texts


def sweep(scene, out=None, *, seeds=None, set=None, workers: int | None = None, ray: str | None = None,  # noqa: A002
          frame: int | None = None, preset: str | None = None, frames: int | None = None, res: str | None = None,
          precision: str = "f32", force: bool = False, progress=None) -> list[dict]:
    """`fissure sweep` from Python: `seeds` "1:16" or a list, `set` {key: [values]}; the table's rows."""
    from fissure.app.api import load
    from fissure.app.runtime import check_settings

    check_settings("cpu", None, precision)
    seeds = ",".join(map(str, seeds)) if isinstance(seeds, (list, tuple, range)) else seeds
    scene = str(scene)
    spec, variants = plan(SweepSpec(scene, preset=preset, frames=frames, res=res, precision=precision), seeds,
                          setting_texts(set))
    check_frame(spec, variants, frame)
    out = Path(out) if out is not None else Path("out") / f"{load(scene).name}_sweep"
    return run_sweep(spec, variants, out, workers=workers, ray=ray, frame=frame, force=force, progress=progress)
