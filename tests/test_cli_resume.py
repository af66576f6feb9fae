"""Resuming and rerunning into a run folder: a killed run resumed gives the same bytes as one never
stopped, a rerun needs --force while the earlier run survives until the new one is complete, and one run at a
time holds a folder."""
import json

from helpers import ROOT

TINY = ROOT / "tests" / "data" / "tiny.toml"


def _same_files(a, b, folders=(("frames", ".png"), ("fragments", ".ply"))):
    """Names of the frame files that differ between two run folders (or exist in one only)."""
    from fissure.app.run.outputs import numbered

    names = {(f, p.name) for d in (a, b) for f, suffix in folders for p in numbered(d / f, suffix)}
    assert names, "no frame files to compare"
    return sorted(f"{f}/{n}" for f, n in names
                  if not ((a / f / n).is_file() and (b / f / n).is_file()
                          and (a / f / n).read_bytes() == (b / f / n).read_bytes()))


def test_a_killed_run_resumed_gives_the_same_bytes(tmp_path, capsys):
    """(the uninterrupted run and the resumed one in this process, in its pooled buffers: a
    checkpoint restores into buffers that held another run, and the bytes are those of a run
    never stopped)"""
    import signal
    import subprocess
    import sys
    import time

    from fissure.app.cli.main import main

    straight, killed = tmp_path / "straight", tmp_path / "killed"
    f64 = ["--frames", "8", "--precision", "f64"]
    assert main(["run", str(TINY), "--out", str(straight), "--quiet", *f64]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "fissure.app", "run", str(TINY), "--out", str(killed), *f64,
                             "--quiet", "--checkpoint-every", "1"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 240
    while not (killed / "frames" / "0004.png").exists():
        assert proc.poll() is None and time.time() < deadline, "the run did not get going"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)  # no handler, no summary: only the files written so far
    proc.communicate(timeout=60)
    assert (killed / "checkpoint.npz").is_file() and not (killed / "summary.json").exists()

    assert main(["run", str(TINY), "--out", str(killed), *f64, "--resume"]) == 0  # (in the straight run's buffers)
    assert "tiny: resuming at frame" in capsys.readouterr().err
    assert _same_files(straight, killed) == []
    summary = json.loads((killed / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["frames_written"] == 8 and summary["resumed_at_frames"][0] >= 4
    assert summary["steps"] == json.loads((straight / "summary.json").read_text())["steps"]
    assert not (killed / "checkpoint.npz").exists()  # a complete run needs none


def test_a_rerun_needs_force_and_the_earlier_run_survives_until_the_new_one_is_complete(tmp_path, monkeypatch, capsys):
    """(and a resume against another scene, or from a broken checkpoint, is refused in one line)"""
    from fissure.app.cli.main import main
    from fissure.sim.world import World

    out, other = tmp_path / "out", tmp_path / "other"
    tiny = ["run", str(TINY), "--precision", "f64", "--quiet"]
    assert main(tiny + ["--out", str(out)]) == 0
    capsys.readouterr()  # (its one warning: the bar is 2 cells thick, docs/physics.md#locking)
    (out / "frames" / "notes.txt").write_text("mine")
    (out / "frames" / "9999.png").write_bytes(b"mine too")  # numbered, but no frame of the 3-frame run
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(tiny + ["--out", str(out), "--seed", "11"]) == 2
    assert capsys.readouterr().err == (f"fissure: error: --out {out} holds a complete run of tiny (3 frames); --force "
                                       f"replaces it once the new run is complete, --resume continues it, or choose "
                                       f"another --out\n")
    real_step = World.step

    def stopping_step(self):
        if self.step_index >= 12:
            raise KeyboardInterrupt
        return real_step(self)

    monkeypatch.setattr(World, "step", stopping_step)
    assert main(tiny[:-1] + ["--out", str(out), "--seed", "11", "--force"]) == 130
    err = capsys.readouterr().err
    assert f"are in {out / '.fissure-next'} (the earlier run in {out} is as it was; --resume continues this one)" in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and ".fissure-next" not in p.parts} == before
    assert (out / ".fissure-next" / "checkpoint.npz").is_file()

    monkeypatch.setattr(World, "step", real_step)
    capsys.readouterr()
    assert main(tiny + ["--out", str(out), "--seed", "12", "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "checkpoint.npz was written for another scene" in err
    broken = tmp_path / "broken"
    (broken / "frames").mkdir(parents=True)
    (broken / "checkpoint.npz").write_bytes(b"not a zip file")
    assert main(tiny + ["--out", str(broken), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a readable checkpoint" in err
    cut = tmp_path / "cut"  # a real checkpoint cut short (a full disk, a copy killed half way)
    (cut / "frames").mkdir(parents=True)
    whole = (out / ".fissure-next" / "checkpoint.npz").read_bytes()
    (cut / "checkpoint.npz").write_bytes(whole[: len(whole) // 2])
    assert main(tiny + ["--out", str(cut), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a readable checkpoint" in err
    assert main(tiny + ["--out", str(out), "--seed", "11", "--resume"]) == 0
    assert main(tiny + ["--out", str(other), "--seed", "11"]) == 0
    assert _same_files(out, other) == ["frames/9999.png"] and not (out / ".fissure-next").exists()  # (the user's)
    assert (out / "frames" / "notes.txt").read_text() == "mine"  # not the run's: never touched
    assert (out / "frames" / "9999.png").read_bytes() == b"mine too"
    assert json.loads((out / "summary.json").read_text())["seed"] == 11
    capsys.readouterr()
    assert main(tiny + ["--out", str(out), "--seed", "11", "--resume"]) == 0
    assert capsys.readouterr().err == f"fissure: {out}: a complete run of tiny (3 frames); nothing to resume\n"


def test_one_run_at_a_time_holds_a_folder_and_the_lock_dies_with_its_holder(tmp_path, capsys):
    """A second run into a folder that a run is writing is refused in one line naming the holder's
    pid, and writes nothing; a holder killed with SIGKILL does not block the next run."""
    import os
    import signal
    import subprocess
    import sys

    from fissure.app.cli.main import main
    from fissure.app.run import outputs

    out = tmp_path / "out"
    tiny = ["run", str(TINY), "--precision", "f64", "--quiet", "--out", str(out)]
    busy = (f"fissure: error: --out {out}: another fissure run is writing there (pid {{}}); wait for it to end or "
            f"choose another folder\n")
    with outputs.folder_lock(out):  # held as another run would hold it
        assert main(tiny + ["--force"]) == 2
        assert capsys.readouterr().err == busy.format(os.getpid())
        assert [p.name for p in out.iterdir()] == [outputs.LOCK]
    assert not out.exists()  # made for the lock alone, and nothing was written: gone again
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys; from pathlib import Path; from app.run import outputs\n"
        "with outputs.folder_lock(Path(sys.argv[1])):\n"
        "    print('held', flush=True); sys.stdin.read()\n"), str(out)],
        cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        assert main(tiny) == 2
        assert capsys.readouterr().err == busy.format(holder.pid)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert (out / outputs.LOCK).is_file()  # left by the killed holder, and no obstacle
    assert main(tiny) == 0
    assert (out / "summary.json").is_file()
    capsys.readouterr()  # (the run's locking warning)
    with outputs.folder_lock(out):
        assert main(["render", str(out), "--quiet"]) == 2  # a re-render waits for no run either
        assert capsys.readouterr().err.startswith(f"fissure: error: render {out}: another fissure run is writing")


def test_a_rerun_stopped_before_its_first_checkpoint_does_not_offer_resume(tmp_path, monkeypatch, capsys):
    from fissure.app.cli.main import main
    from fissure.sim.world import World

    out = tmp_path / "out"
    tiny = ["run", str(TINY), "--precision", "f64", "--quiet", "--out", str(out)]
    assert main(tiny) == 0
    real_step = World.step

    def stopping_step(self):
        if self.step_index >= 2:  # in frame 1: no checkpoint yet
            raise KeyboardInterrupt
        return real_step(self)

    monkeypatch.setattr(World, "step", stopping_step)
    capsys.readouterr()
    assert main(tiny[:-3] + ["--out", str(out), "--force"]) == 130
    err = capsys.readouterr().err
    assert f"(the earlier run in {out} is as it was)" in err and "--resume" not in err


def test_a_stop_in_a_checkpoint_write_counts_the_frame_before_it_as_written(tmp_path, monkeypatch, capsys):
    """(it said "during frame 1 ... frames 0..0" with frame 1's files all written)"""
    from fissure.app.cli.main import main
    from fissure.app.run import checkpoint

    def stopped_save(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(checkpoint, "save", stopped_save)
    out = tmp_path / "out"
    assert main(["run", str(TINY), "--precision", "f64", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted while writing the checkpoint after frame 1 (t = " in err and "; frames 0..1 are in " in err
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["0000.png", "0001.png"]
