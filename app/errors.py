"""User-facing errors: each becomes one line on stderr and exit status 2."""


class UserError(Exception):
    """Bad input from the user (file, scene key, CLI flag). The message is one line that names
    the thing and what was expected; the CLI prints it without a traceback and exits with 2."""

    exit_status = 2


class RunFailed(Exception):
    """The simulation stopped (numerical blow-up, interruption); the message says where and when.
    Exit status 1: the input was fine, the run was not."""

    exit_status = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM (what `timeout` and job schedulers send), handled like Ctrl-C: the run stops
    between writes, records itself as terminated and exits with 143."""

    exit_status = 143


class NothingToDo(Exception):
    """A request already met (--resume of a complete run): said in one line, exit status 0."""

    exit_status = 0


class GoldenMismatch(Exception):
    """`fissure golden check` found frames that differ from the golden ones: the command prints
    one line per frame and exits with 1."""

    exit_status = 1
