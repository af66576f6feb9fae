"""Reading one scene file's tables: every problem is one UserError line that starts with the file's
label and names the key path; a table's keys are read through its dataclass's declarations
(sim.keys)."""
from __future__ import annotations

import re
from dataclasses import MISSING

from fissure.app.errors import UserError
from fissure.sim.keys import ABSENT, Invalid, KeyProblem, file_keys, format_value, suggest

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def join(path: str, key) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    key = key if _BARE_KEY.fullmatch(key) else format_value(key)
    return f"{path}.{key}" if path else key


def _is_table_like(value) -> bool:
    return isinstance(value, dict) or (isinstance(value, list) and bool(value)
                                       and all(isinstance(v, dict) for v in value))


class Reader:
    """Reads one file's tables; knows the file's label so every message starts with it."""

    def __init__(self, label: str):
        self.label = label

    def fail(self, path: str, problem: str, value=ABSENT):
        shown = "" if value is ABSENT else f" = {format_value(value)}"
        raise UserError(f"{self.label}: {path}{shown}: {problem}")

    def check(self, rule, value, path: str):
        try:
            return rule.check(value)
        except Invalid as bad:
            if bad.index is not None:
                self.fail(join(path, bad.index), bad.problem, bad.value)
            self.fail(path, bad.problem, value)

    def reject_unknown(self, table: dict, path: str, allowed, aliases=None) -> None:
        for name, value in table.items():
            if name not in allowed:
                kind = "table" if _is_table_like(value) else "key"
                hint = suggest(name, allowed, aliases)
                self.fail(join(path, name), f"unknown {kind} ({hint})",
                          ABSENT if kind == "table" else value)

    def table(self, raw: dict, name: str) -> dict:
        """An optional top-level [name] table ({} when absent)."""
        value = raw.get(name, {})
        if not isinstance(value, dict):
            self.fail(name, "expected a table", value)
        return value

    def fields(self, cls, table: dict, path: str, nested: dict | None = None, **defaults) -> dict:
        """The values of `cls`'s file keys from `table`: checked, or defaulted when absent.
        `nested` names the sub-tables (with their aliases) the caller reads itself."""
        keys = file_keys(cls)
        nested = nested or {}
        aliases = {**{n: f.metadata["aliases"] for n, f in keys.items()}, **nested}
        self.reject_unknown(table, path, [*keys, *nested], aliases)
        values = {}
        for name, f in keys.items():
            rule = f.metadata["rule"]
            if name in table:
                values[name] = self.check(rule, table[name], join(path, name))
            elif name in defaults:
                values[name] = defaults[name]
            elif f.default is MISSING:
                self.fail(join(path, name), f"missing (expected {rule.describe()})")
            else:
                values[name] = f.default
        return values

    def only_for(self, table: dict, keys, path: str, whom: str) -> None:
        for name in keys:
            if name in table:
                self.fail(join(path, name), f"only for {whom}", table[name])

    def named_tables(self, raw: dict, name: str, required: bool) -> dict[str, dict]:
        """[name.KEY] tables, in file order."""
        value = raw.get(name, {})
        if not isinstance(value, dict):
            self.fail(name, f"expected a table of [{name}.NAME] tables", value)
        if required and not value:
            self.fail(name, f"missing (expected at least one [{name}.NAME] table)")
        for key, table in value.items():
            if not isinstance(table, dict):
                self.fail(join(name, key), f"expected a table ([{name}.{key}])", table)
        return value

    def table_array(self, raw: dict, name: str, required: bool) -> list[dict]:
        """[[name]] tables, in file order."""
        value = raw.get(name, [])
        if not isinstance(value, list) or not all(isinstance(t, dict) for t in value):
            self.fail(name, f"expected an array of tables ([[{name}]])", value)
        if required and not value:
            self.fail(name, f"missing (expected at least one [[{name}]] table)")
        return value

    def unique_names(self, specs, path: str) -> None:
        seen = {}
        for i, spec in enumerate(specs):
            if spec.name in seen:
                self.fail(join(join(path, i), "name"),
                          f"duplicate name ({join(path, seen[spec.name])} has it too)", spec.name)
            seen[spec.name] = i



def read_settings(r: Reader, cls, table: dict, path: str, defaults: dict | None = None, **values):
    """A settings dataclass from its table (`defaults` for its keys the table leaves out, `values`
    for its fields that are no keys), with the checks across its keys it declares (check_keys:
    sim.keys.KeyProblem)."""
    settings = cls(**r.fields(cls, table, path, **(defaults or {})), **values)
    if hasattr(settings, "check_keys"):
        try:
            settings.check_keys(table)
        except KeyProblem as bad:
            r.fail(join(path, bad.key), bad.problem.replace("{table}", path), bad.value)
    return settings


