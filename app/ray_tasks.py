"""Work spread over Ray (the optional extra fissure[ray]): a connection, and tasks yielded as they
finish. `address` is "local" (a Ray instance started here, with `num_cpus` cores) or a running
cluster's address ("auto", "ray://head:10001", ...). Each task's function runs in a Ray worker
process, which starts Taichi itself (app.runtime.init_taichi: once per process)."""
from __future__ import annotations

import contextlib
import logging

from fissure.app.errors import UserError
from fissure.app.quiet import native_stderr_captured


def require():
    try:
        import ray
    except ImportError:
        raise UserError("--ray: Ray is not installed (pip install 'fissure[ray]')") from None
    return ray


@contextlib.contextmanager
def connected(address: str, num_cpus: int):
    """Ray, connected for the block (and shut down after it if this started it)."""
    ray = require()
    started_here = not ray.is_initialized()
    if started_here:
        local = address == "local"
        try:
            with native_stderr_captured():  # (Ray's C++ core logs a retry a second meanwhile)
                ray.init(address=None if local else address, num_cpus=num_cpus if local else None,
                         include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise UserError(f"--ray {address}: cannot connect ({str(err).strip().splitlines()[0]})") from None
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def completed(ray, function, calls: list[tuple], num_cpus: int):
    """Run function(*args) for each args of `calls` as Ray tasks of `num_cpus` cores each; yields
    (index into calls, result) as each finishes."""
    task = ray.remote(num_cpus=num_cpus)(function)
    pending = {task.remote(*args): i for i, args in enumerate(calls)}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        i = pending.pop(ready[0])
        yield i, ray.get(ready[0])
