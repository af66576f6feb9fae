"""The scene-key reference (docs/scenes.md) from the declarations: every table's rows - key, type,
default, range, meaning - come from its dataclass's fields (sim.keys.key: rule, default, doc), so
the reference cannot drift from what the loader accepts.

    python -m fissure.app.scene.docs            # rewrite the tables of docs/scenes.md
    python -m fissure.app.scene.docs --check    # exit 1 if they are not what the declarations say

Only the rows of the tables under each `## [table]` heading are written; the prose around them,
and rows that name no key (a nested table, say), stay as they are."""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import MISSING, fields

from fissure.app.paths import repo_root
from fissure.sim.keys import (Axis, Boolean, Choice, FolderName, Integer, Keyframes, Outline, Real, Text, Vector, file_keys,
                      format_number)

HEADER = "| key | type | default | range | meaning |\n| --- | --- | --- | --- | --- |"
_ROW = re.compile(r"^\| `([^`]+)` \|")
DOCS = repo_root() / "docs" / "scenes.md"


def type_text(rule) -> str:
    if isinstance(rule, Vector):
        return f"{rule.n} {'integers' if isinstance(rule.item, Integer) else 'numbers'}"
    if isinstance(rule, Axis):
        return '`"x"`, `"y"`, `"z"` or 3 numbers'
    if isinstance(rule, Keyframes):
        return "list of [t, x, y, z]"
    if isinstance(rule, Outline):
        return "list of [x, y]"
    return {Real: "number", Integer: "integer", Boolean: "bool", Text: "string", Choice: "string",
            FolderName: "string"}[type(rule)]


def _value_text(value, in_list: bool = False) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (int, float)):
        if math.isinf(value):
            return "inf"
        return str(int(value)) if in_list and float(value).is_integer() else format_number(value)
    return "[" + ", ".join(_value_text(v, in_list=True) for v in value) + "]"


def look_default_text(name: str) -> str:
    """A look parameter's defaults (render.looks.PARAMS), per kind where they differ."""
    from fissure.render.looks import PARAMS

    per = {kind: v for kind, v in PARAMS.get(name, {}).items() if v is not None}
    if not per:
        return ""
    values = list(per.values())
    if all(v == values[0] for v in values):
        return f"`{_value_text(values[0])}`"
    return ", ".join(f"{kind} `{_value_text(v)}`" for kind, v in per.items())


def default_text(f, cls=None) -> str:
    given = f.metadata.get("default_text")
    if given:
        return given
    if cls is not None and cls.__name__ == "LookSpec" and look_default_text(f.name):
        return look_default_text(f.name)
    if f.default is MISSING:
        return "**required**"
    if f.default is None or f.default == ():
        return "none"
    return f"`{_value_text(f.default)}`"


def range_text(rule, each: bool = False) -> str:
    if isinstance(rule, (Real, Integer)):
        text = rule.bounds()
        text = text[3:] if text.startswith("in ") and not each else text
        if isinstance(rule, Real) and rule.allow_inf:
            text += ", `inf` allowed"
        return text
    if isinstance(rule, Vector):
        bounds = range_text(rule.item, each=True)
        parts = ([f"each {bounds}"] if bounds else []) + (["nonzero"] if rule.nonzero else [])
        return ", ".join(parts)
    if isinstance(rule, Choice):
        return ", ".join(f'`"{o}"`' for o in rule.options)
    if isinstance(rule, Text):
        return "non-empty" if rule.nonempty else ""
    if isinstance(rule, FolderName):
        return f"a folder name: 1-{rule.max_length} characters, no `/`, `\\` or control characters, not `.` or `..`"
    if isinstance(rule, Keyframes):
        return "t >= 0, increasing"
    if isinstance(rule, Axis):
        return "nonzero"
    return ""


def _ordered_keys(cls) -> dict:
    """`cls`'s keys, a material's own before the keys its tet terms declare (sim.terms.registry)."""
    from fissure.sim.terms import registry

    keys = file_keys(cls)
    term_keys = {f.name for k in registry.material_keys() if issubclass(cls, k) for f in fields(k)}
    return {**{n: f for n, f in keys.items() if n not in term_keys}, **{n: f for n, f in keys.items() if n in term_keys}}


def rows(cls) -> list[str]:
    out = []
    for name, f in _ordered_keys(cls).items():
        rule = f.metadata["rule"]
        cells = (f"`{name}`", f.metadata.get("type_text") or type_text(rule), default_text(f, cls),
                 f.metadata.get("range_text") or range_text(rule), f.metadata.get("doc", ""))
        out.append("|" + "|".join(f" {c.replace('|', chr(92) + '|')} " if c else " " for c in cells) + "|")
    return out


def _table_span(lines: list[str], start: int) -> tuple[int, int]:
    """The first key table after line `start`, up to the next heading: (first row, end)."""
    i = start
    while i < len(lines) and not lines[i].startswith("| key |"):
        if lines[i].startswith("## "):
            raise ValueError(f"no key table under {lines[start - 1]!r}")
        i += 1
    j = i + 2
    while j < len(lines) and lines[j].startswith("|"):
        j += 1
    return i, j


def updated(text: str, sections: dict) -> str:
    """`text` (docs/scenes.md) with every section's key table written from its dataclass."""
    lines = text.split("\n")
    for section, cls in sections.items():
        heading = next((k for k, line in enumerate(lines) if line.startswith(f"## `[{section}]`")), None)
        if heading is None:
            raise ValueError(f"docs/scenes.md has no heading ## `[{section}]`")
        i, j = _table_span(lines, heading + 1)
        keys = file_keys(cls)
        kept = [line for line in lines[i + 2:j] if not (_ROW.match(line) and _ROW.match(line)[1] in keys)]
        lines[i:j] = HEADER.split("\n") + rows(cls) + kept
    return "\n".join(lines)


def main(argv=None) -> int:
    from fissure.app.scene.load import SECTIONS

    parser = argparse.ArgumentParser(prog="python -m fissure.app.scene.docs", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/scenes.md's tables are out of date")
    args = parser.parse_args(argv)
    text = DOCS.read_text()
    new = updated(text, SECTIONS)
    if args.check:
        if new != text:
            print("docs/scenes.md: the key tables differ from the declarations (python -m fissure.app.scene.docs)",
                  file=sys.stderr)
            return 1
        return 0
    DOCS.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
