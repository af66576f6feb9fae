"""`--set KEY=VALUE`: a scene key changed from the command line, before the scene is validated,
so a value set there is checked exactly like the same value in the file (docs/cli.md "--set").

KEY is the key's dotted path in the file: `materials.steak.strength`, `solver.cg_tol`,
`render.surface`. An entry of an array of tables (`[[objects]]`, `[[constraints]]`, `[[props]]`,
`[[colliders]]`, an object's `[[objects.regions]]`) is chosen by its `name` or its index from 0:
`objects.slab.cell_size`, `constraints.0.velocity`. A table the file lacks is created
(`contact.pieces=true`). VALUE is a TOML value (`2e8`, `true`, `[0.0, 1.0, 0.0]`, `"tets"`); a
bare word that is not one is taken as a string (`render.surface=tets`). A key a preset also sets
(an object's `cell_size`, `render.res`, `render.supersample`, `render.shadow_map`, `scene.frames`,
`scene.fps`) keeps the value set here whatever the preset: file < preset < --set."""
from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass

from fissure.app.errors import UserError

# what a [presets.NAME] table changes, by the path --set pins it with (SceneSpec._apply_preset)
PRESET_KEYS = {("render", "res"), ("render", "supersample"), ("render", "shadow_map"), ("scene", "frames"),
               ("scene", "fps")}


def add_set_flag(parser) -> None:
    """The `--set KEY=VALUE` flag of run, check and preview (repeatable)."""
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="settings",
                        help="change a scene key, checked as in the file: e.g. --set materials.steak.strength=2e8 "
                             "--set objects.slab.cell_size=0.02 (repeatable; wins over the preset)")


@dataclass(frozen=True)
class Setting:
    text: str  # KEY=VALUE as given
    path: tuple[str, ...]
    value: object


def parse_setting(text: str) -> Setting:
    """KEY=VALUE -> Setting, or one line naming what is wrong."""
    key, sep, raw = str(text).partition("=")
    key = key.strip()
    path = tuple(key.split("."))
    if not sep or not key or any(not part.strip() for part in path):
        raise UserError(f"--set {text}: expected KEY=VALUE with a dotted scene key, e.g. materials.steak.strength=2e8")
    return Setting(str(text), tuple(p.strip() for p in path), _value(raw.strip(), text))


def _value(raw: str, text: str):
    if not raw:
        raise UserError(f"--set {text}: no value after '='")
    try:
        return tomllib.loads(f"value = {raw}")["value"]
    except tomllib.TOMLDecodeError:
        if any(c in raw for c in "[]{}\"'=,") or raw[0].isdigit() or raw[0] in "+-.":
            raise UserError(f"--set {text}: {raw} is not a TOML value (a number, true/false, \"text\" or "
                            "[an, array])") from None
        return raw  # a bare word: a string


def apply_settings(raw: dict, settings: list[Setting]) -> tuple[dict, frozenset]:
    """A copy of the parsed scene file with the settings in, and the paths among them that a preset
    must leave alone (("objects", i, "cell_size") for an object's, PRESET_KEYS for the rest)."""
    raw = copy.deepcopy(raw)
    pinned = set()
    for setting in settings:
        table, key, where = _parent(raw, setting)
        table[key] = setting.value
        if where in PRESET_KEYS or (len(where) == 3 and where[0] == "objects" and where[2] == "cell_size"):
            pinned.add(where)
    return raw, frozenset(pinned)


def _parent(raw: dict, setting: Setting) -> tuple[dict, str, tuple]:
    """(the table that holds the setting's last key, that key, the path with array entries as
    indices)."""
    node, where, parts = raw, [], setting.path
    i = 0
    while i < len(parts) - 1:
        part, shown = parts[i], ".".join(parts[: i + 1])
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if isinstance(child, list):
            if i + 2 >= len(parts):
                raise UserError(f"--set {setting.text}: {shown} is an array of tables: name an entry (by its name "
                                "or its index from 0) and a key in it")
            index = _entry(child, parts[i + 1], setting, shown)
            node, where, i = child[index], where + [part, index], i + 2
            continue
        if not isinstance(child, dict):
            raise UserError(f"--set {setting.text}: {shown} is a value, not a table")
        node, where, i = child, where + [part], i + 1
    if not isinstance(node, dict):
        raise UserError(f"--set {setting.text}: {'.'.join(parts[:-1])} is not a table")
    return node, parts[-1], tuple(where) + (parts[-1],)


def _entry(entries: list, selector: str, setting: Setting, shown: str) -> int:
    """The index of the entry of an array of tables that `selector` names (its name, or an index)."""
    names = [e.get("name") if isinstance(e, dict) else None for e in entries]
    if selector in names:
        return names.index(selector)
    if selector.isdigit() and int(selector) < len(entries):
        return int(selector)
    have = ", ".join(f"{k} ({n})" if n else str(k) for k, n in enumerate(names))
    raise UserError(f"--set {setting.text}: {shown} has no entry {selector!r} (it has {have})")
