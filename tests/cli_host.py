"""One long-lived `fissure` process per test worker, which runs command lines the way a fresh
process would (`python -m fissure.app ARGS`) and answers with their exit status, stdout and stderr.

Every fresh process pays about 4-6 s before its first step on this project's 2-core machines:
importing, starting Taichi, and turning the Python of about 80 kernels into Taichi IR (which
Taichi redoes in every process, cache or not). In one process the device buffers and their
compiled kernels are reused from run to run (sim.world.pool), so a second run of a scene kind
starts at once. Tests that need what only a fresh process shows (signals, environment variables,
other Taichi settings, the same bytes from two processes) ask `run_fissure(..., fresh=True)`.

Protocol: one JSON object a line on stdin ({"args": [...], "cwd": "..."}), one a line back on the
file descriptor given as argv[1] ({"returncode", "stdout", "stderr"}). The command's own fds 1 and
2 go to temporary files for the call, so what Taichi's C++ prints is captured as well, and fd 0
reads /dev/null."""
import json
import os
import sys
import tempfile
import traceback


def _call(args: list[str]) -> int:
    from fissure.app.cli.main import main

    try:
        return int(main(args) or 0)
    except SystemExit as stop:  # argparse's usage errors and --help
        code = stop.code
        if code is None:
            return 0
        if isinstance(code, int):
            return code
        print(code, file=sys.stderr)
        return 1
    except BaseException:  # what a fresh process would print before exiting 1
        traceback.print_exc()
        return 1


def _captured(args: list[str], cwd: str) -> dict:
    here = os.getcwd()
    saved = {fd: os.dup(fd) for fd in (0, 1, 2)}
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, open(os.devnull, "rb") as null:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(null.fileno(), 0)
        os.dup2(out.fileno(), 1)
        os.dup2(err.fileno(), 2)
        try:
            os.chdir(cwd)
            code = _call(args)
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            for fd, copy in saved.items():
                os.dup2(copy, fd)
                os.close(copy)
            os.chdir(here)
        texts = []
        for f in (out, err):
            f.seek(0)
            texts.append(f.read().decode("utf-8", errors="replace"))
    return {"returncode": code, "stdout": texts[0], "stderr": texts[1]}


def serve(reply_fd: int) -> None:
    requests = os.fdopen(os.dup(0), "r", encoding="utf-8")
    with os.fdopen(reply_fd, "w", encoding="utf-8") as replies:
        for line in requests:
            request = json.loads(line)
            replies.write(json.dumps(_captured(request["args"], request["cwd"])) + "\n")
            replies.flush()


if __name__ == "__main__":
    serve(int(sys.argv[1]))
