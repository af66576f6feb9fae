"""How a benchmark runs another checkout's code with this interpreter (`--checkout DIR`).

A checkout whose root is the `fissure` package (its `__init__.py`) is imported through a folder
holding one link, `fissure -> DIR`, put first on PYTHONPATH: the editable install maps `fissure`
to this repository, and a folder on PYTHONPATH is found before it. An older checkout (top-level
`app`, `sim`, `render`) runs as `python -m app` from its root."""
from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path


def is_checkout(path: Path) -> bool:
    return (path / "app" / "__main__.py").is_file()


def environment(checkout: Path, env: dict | None = None) -> dict:
    """The environment under which `python -m ...` run from `checkout` imports its code."""
    env = dict(os.environ if env is None else env)
    if (checkout / "__init__.py").is_file():
        digest = hashlib.sha256(str(checkout).encode()).hexdigest()[:12]
        links = Path(tempfile.gettempdir()) / f"fissure-checkout-{digest}"
        links.mkdir(exist_ok=True)
        link = links / "fissure"
        if not link.is_symlink():
            link.symlink_to(checkout, target_is_directory=True)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(links), env.get("PYTHONPATH")]))
    return env


def fissure_command(checkout: Path) -> list[str]:
    """`python -m <the CLI>` of that checkout (run it from the checkout with `environment`)."""
    module = "fissure.app" if (checkout / "__init__.py").is_file() else "app"
    return [sys.executable, "-m", module]
