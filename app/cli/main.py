"""The `fissure` command. Each subcommand lives in its own module exposing `register(subparsers)`,
which adds its parser and sets `handler`; heavy imports (taichi) happen inside handlers so that
`fissure check` and `--help` stay fast."""
from __future__ import annotations

import argparse
import importlib
import sys

from fissure.app.errors import GoldenMismatch, NothingToDo, RunFailed, Terminated, UserError

COMMAND_MODULES = (
    "fissure.app.cli.run",  # run, render
    "fissure.app.cli.scene",  # check, scenes
    "fissure.app.cli.preview",  # preview
    "fissure.app.cli.ldem",  # ldem tension|sweep
    "fissure.app.cli.export",  # export
    "fissure.app.cli.golden",  # golden make|check
    "fissure.app.cli.sweep",  # sweep
)


class OneLineParser(argparse.ArgumentParser):
    """argparse prints usage plus the error; we print one line, like every other bad input."""

    def error(self, message):  # noqa: D401 - argparse API
        where = self.prog.removeprefix("fissure").strip()
        raise UserError(f"{where}: {message}" if where else message)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fissure")
    except PackageNotFoundError:  # run from a checkout without installing
        return "(not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="fissure", description="Physically based fracture for computer graphics.")
    parser.add_argument("--version", action="version", version=f"fissure {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _terminate(signum, frame):
    raise Terminated()


def main(argv=None) -> int:
    """The `fissure` command. SIGTERM stops a run like Ctrl-C while it runs; the caller's own
    SIGTERM handler is back when it returns (main may be called in-process)."""
    import signal

    earlier = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _main(argv)
    finally:
        signal.signal(signal.SIGTERM, earlier)


def _main(argv) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args) or 0)
    except UserError as err:
        print(f"fissure: error: {err}", file=sys.stderr)
        return err.exit_status
    except NothingToDo as err:
        print(f"fissure: {err}", file=sys.stderr)
        return err.exit_status
    except RunFailed as err:
        print(f"fissure: run failed: {err}", file=sys.stderr)
        return err.exit_status
    except GoldenMismatch as err:
        print(f"fissure: {err}", file=sys.stderr)
        return err.exit_status
    except Terminated:
        print("fissure: terminated", file=sys.stderr)
        return Terminated.exit_status
    except KeyboardInterrupt:
        print("fissure: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
