"""Scene keys: how a setting of the simulation declares itself as a key of a scene file, and the
rules that check a value. A settings dataclass (a Material, the solver's settings, a term's
settings in sim.terms.registry) marks each field that a scene file may set with `key(default,
rule, aliases, doc)`; app's scene loader reads every table through these declarations and the
scene-key reference (docs/scenes.md) is generated from them, so a key's type, range, default,
misspellings and meaning live in one place.

A rule checks one value and can say in words what it expects, so that every message reads
`<key> = <value>: <what was expected>`; the loader supplies the key path, the rule the rest.
Type errors say "expected ...", range errors "must be ..."."""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
from dataclasses import MISSING, dataclass, field

_MAX_VALUE_CHARS = 60


def key(default=MISSING, rule=None, aliases: tuple[str, ...] = (), doc: str = "", default_text: str = "",
        range_text: str = ""):
    """A field read from the scene file: `rule` checks it, `aliases` feed the did-you-mean, `doc`
    is its meaning in the scene-key reference (`default_text` and `range_text` say the default and
    the range there where the value and the rule alone would not)."""
    return field(default=default, metadata={"rule": rule, "aliases": aliases, "doc": doc,
                                            "default_text": default_text, "range_text": range_text})


def file_keys(cls) -> dict[str, dataclasses.Field]:
    """The fields of `cls` that are keys in its TOML table, in declaration order."""
    return {f.name: f for f in dataclasses.fields(cls) if f.metadata.get("rule") is not None}


ABSENT = object()  # KeyProblem's value when the key was not given


class KeyProblem(Exception):
    """A value its own rule accepts but the other keys of its table do not. Settings whose keys
    depend on each other say so in a `check_keys(given)` method (`given`: the table as the file
    wrote it), which raises this naming the key: the scene loader reports it like a rule's, with
    `{table}` in the problem replaced by the table's path."""

    def __init__(self, key: str, problem: str, value=ABSENT):
        super().__init__(problem)
        self.key = key
        self.problem = problem
        self.value = value


class Invalid(Exception):
    """A value broke a rule. `problem` reads after `<key> = <value>: `; `index` and `value` name
    the element of a list that broke it, so the message can point at `key[index]`."""

    def __init__(self, problem: str, index: int | None = None, value=None):
        super().__init__(problem)
        self.problem = problem
        self.index = index
        self.value = value


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def format_number(x: float) -> str:
    """Short and exact: 1e8 rather than 100000000.0, 0.005 rather than 5e-3."""
    if isinstance(x, int) or math.isnan(x):
        return str(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    plain = repr(x)
    if len(plain) <= 7 and "e" not in plain:
        return plain
    digits = next(p for p in range(17) if float(f"{x:.{p}e}") == x)
    mantissa, exponent = f"{x:.{digits}e}".split("e")
    return min(plain, f"{mantissa}e{int(exponent)}", key=len)


def format_value(value) -> str:
    """A value as TOML would spell it, on one line, cut short if long."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif is_number(value):
        text = format_number(value)
    elif isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(format_value(v) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k} = {format_value(v)}" for k, v in value.items()) + "}"
    else:
        text = str(value)
    return text if len(text) <= _MAX_VALUE_CHARS else text[: _MAX_VALUE_CHARS - 3] + "..."


def _normalised(name: str) -> str:
    return "".join(c for c in name.lower() if c.isalnum())


def suggest(word: str, choices, aliases: dict[str, tuple[str, ...]] | None = None,
            have: str = "allowed") -> str:
    """What to say about an unknown name: a known synonym or a close spelling (difflib,
    case-insensitive) as `did you mean 'x'?`, otherwise the list `<have>: a, b`."""
    choices = list(choices)
    for target, names in (aliases or {}).items():
        if _normalised(word) in {_normalised(n) for n in names}:
            return f"did you mean '{target}'?"
    lowered = {c.lower(): c for c in choices}
    close = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=0.6)
    if close:
        return f"did you mean '{lowered[close[0]]}'?"
    return f"{have}: {', '.join(choices) if choices else 'none'}"


def _bounds_text(ge, gt, le, lt, fmt) -> str:
    lo, hi = (ge if ge is not None else gt), (le if le is not None else lt)
    if lo is not None and hi is not None:
        if fmt is str and ge is not None and le is not None:
            return f"in {lo}..{hi}"
        return f"in {'[' if ge is not None else '('}{fmt(lo)}, {fmt(hi)}{']' if le is not None else ')'}"
    if lo is not None:
        return f"{'>=' if ge is not None else '>'} {fmt(lo)}"
    if hi is not None:
        return f"{'<=' if le is not None else '<'} {fmt(hi)}"
    return ""


def _check_bounds(x, ge, gt, le, lt, text) -> None:
    if ((ge is not None and x < ge) or (gt is not None and x <= gt)
            or (le is not None and x > le) or (lt is not None and x >= lt)):
        raise Invalid(f"must be {text}")


def _phrase(noun: str, bounds: str) -> str:
    return f"{noun} {bounds}" if bounds else noun


@dataclass(frozen=True)
class Real:
    """A finite number (TOML integer or float; never a bool) within optional bounds."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    allow_inf: bool = False

    def bounds(self) -> str:
        return _bounds_text(self.ge, self.gt, self.le, self.lt, format_number)

    def describe(self, plural: bool = False) -> str:
        return _phrase("numbers" if plural else "a number", self.bounds())

    def check(self, value) -> float:
        if not is_number(value):
            raise Invalid(f"expected {self.describe()}")
        x = float(value)
        if math.isnan(x) or (math.isinf(x) and not self.allow_inf):
            raise Invalid(f"must be a finite number{' ' + self.bounds() if self.bounds() else ''}")
        _check_bounds(x, self.ge, self.gt, self.le, self.lt, self.bounds())
        return x


@dataclass(frozen=True)
class Integer:
    """A TOML integer (not a float such as 24.0, not a bool), bounds inclusive."""

    ge: int | None = None
    le: int | None = None

    def bounds(self) -> str:
        return _bounds_text(self.ge, None, self.le, None, str)

    def describe(self, plural: bool = False) -> str:
        return _phrase("integers" if plural else "an integer", self.bounds())

    def check(self, value) -> int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise Invalid(f"expected {self.describe()}")
        _check_bounds(value, self.ge, None, self.le, None, self.bounds())
        return value


@dataclass(frozen=True)
class Boolean:
    def describe(self, plural: bool = False) -> str:
        return "true or false"

    def check(self, value) -> bool:
        if not isinstance(value, bool):
            raise Invalid(f"expected {self.describe()}")
        return value


@dataclass(frozen=True)
class Text:
    nonempty: bool = False

    def describe(self, plural: bool = False) -> str:
        return "a non-empty string" if self.nonempty else "a string"

    def check(self, value) -> str:
        if not isinstance(value, str) or (self.nonempty and not value):
            raise Invalid(f"expected {self.describe()}")
        return value


@dataclass(frozen=True)
class FolderName:
    """A string that names one folder inside another (a scene's outputs go to out/NAME): not
    empty, not `.` or `..`, no path separator or control character, at most `max_length`
    characters, so that no name reaches outside the folder it is joined to."""

    max_length: int = 100

    def describe(self, plural: bool = False) -> str:
        return (f"a name of 1 to {self.max_length} characters with no / or \\ or control character, "
                "not . or ..")

    def check(self, value) -> str:
        if not isinstance(value, str) or not value:
            raise Invalid(f"expected {self.describe()}")
        if value in (".", "..") or any(c in "/\\" or ord(c) < 32 or ord(c) == 127 for c in value):
            raise Invalid(f"must be {self.describe()} (it names the folder out/NAME)")
        if len(value) > self.max_length:
            raise Invalid(f"must be at most {self.max_length} characters (it has {len(value)})")
        return value


@dataclass(frozen=True)
class Choice:
    options: tuple[str, ...]

    def describe(self, plural: bool = False) -> str:
        return "one of " + ", ".join(json.dumps(o) for o in self.options)

    def check(self, value) -> str:
        if not isinstance(value, str):
            raise Invalid(f"expected {self.describe()}")
        if value not in self.options:
            hint = suggest(value, self.options)
            raise Invalid(f"must be {self.describe()}" + (f" ({hint})" if hint.startswith("did") else ""))
        return value


@dataclass(frozen=True)
class Vector:
    """A TOML array of exactly `n` items, each checked by `item`; returned as a tuple."""

    n: int
    item: Real | Integer = Real()
    nonzero: bool = False

    def describe(self, plural: bool = False) -> str:
        return f"a list of {self.n} {self.item.describe(plural=True)}"

    def check(self, value) -> tuple:
        if not isinstance(value, (list, tuple)) or len(value) != self.n:
            raise Invalid(f"expected {self.describe()}")
        items = []
        for i, element in enumerate(value):
            try:
                items.append(self.item.check(element))
            except Invalid as bad:
                raise Invalid(bad.problem, index=i, value=element) from None
        if self.nonzero and not any(items):
            raise Invalid("must not be the zero vector")
        return tuple(items)


@dataclass(frozen=True)
class Axis:
    """A direction: "x", "y" or "z", or a nonzero list of 3 numbers."""

    def describe(self, plural: bool = False) -> str:
        return '"x", "y", "z" or a nonzero list of 3 numbers'

    def check(self, value):
        if isinstance(value, str):
            if value in ("x", "y", "z"):
                return value
            raise Invalid(f"expected {self.describe()}")
        if not isinstance(value, (list, tuple)):
            raise Invalid(f"expected {self.describe()}")
        return Vector(3, Real(), nonzero=True).check(value)


@dataclass(frozen=True)
class Keyframes:
    """A non-empty TOML array of [t, x, y, z] lists, t >= 0 and strictly increasing."""

    def describe(self, plural: bool = False) -> str:
        return "a list of [t, x, y, z] lists (t >= 0, increasing)"

    def check(self, value) -> tuple:
        if not isinstance(value, (list, tuple)) or not value:
            raise Invalid(f"expected {self.describe()}")
        frames = []
        for i, item in enumerate(value):
            try:
                frame = Vector(4, Real()).check(item)
            except Invalid as bad:
                raise Invalid(f"expected [t, x, y, z] ({bad.problem})", index=i, value=item) from None
            if frame[0] < 0 or (frames and frame[0] <= frames[-1][0]):
                raise Invalid("times must be >= 0 and increase", index=i, value=item)
            frames.append(frame)
        return tuple(frames)


@dataclass(frozen=True)
class Outline:
    """A closed polygon: a list of at least 3 [x, y] points (the last joins the first)."""

    def describe(self, plural: bool = False) -> str:
        return "a list of at least 3 [x, y] points"

    def check(self, value) -> tuple:
        if not isinstance(value, (list, tuple)) or len(value) < 3:
            raise Invalid(f"expected {self.describe()}")
        points = []
        for i, item in enumerate(value):
            try:
                points.append(Vector(2, Real()).check(item))
            except Invalid as bad:
                raise Invalid(f"expected [x, y] ({bad.problem})", index=i, value=item) from None
        return tuple(points)
