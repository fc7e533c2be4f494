"""Scenario validation machinery: the error types, a TOML table reader whose typed getters name the
dotted key of every bad value, and the ``key=value`` overrides applied before validation.

Used by ``avid_warp.scenario`` (the public entry point, which re-exports the public names) and
``avid_warp.scenario.sections`` (the per-table parsers).
"""

import dataclasses
from dataclasses import dataclass
import math
import os
import re
import tomllib
import warnings

import numpy as np

from .._deprecated import AvidWarpDeprecationWarning
from ..constants import EGM2008_GM
from ..frames import Earth

_REQUIRED = object()


class ScenarioError(ValueError):
    """An invalid scenario: ``source`` (file), ``key`` (dotted path, "" for the whole file), message."""

    def __init__(self, source, key, message):
        self.source, self.key = source, key
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


class ScenarioTypeError(ScenarioError, TypeError):
    """A scenario value of the wrong type (also a ``TypeError``)."""


class ScenarioKeyDeprecationWarning(AvidWarpDeprecationWarning):
    """A scenario file uses a deprecated key (or population-file array) name; the message names the file,
    the dotted key and its new spelling. ``avid-warp run`` prints these on stderr."""


def warn_renamed_key(source, old, new):
    """Warn that the key ``old`` (dotted path) of the scenario ``source`` is now spelt ``new``."""
    warnings.warn(f"{source}: {old} is deprecated; use {new} (it will be removed in the next release)",
                  ScenarioKeyDeprecationWarning, stacklevel=3)


# ---------------------------------------------------------------------------------------------
# reading one table with key tracking


def _type_name(value):
    return {bool: "a boolean", int: "an integer", float: "a float", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


class _Table:
    """One TOML table under validation: typed getters that name the dotted key, then ``finish``."""

    def __init__(self, data, path, ctx):
        self.data, self.path, self.ctx = data, path, ctx
        self.used = set()

    def key(self, name):
        return f"{self.path}.{name}" if self.path else name

    def fail(self, name, message, type_error=False):
        cls = ScenarioTypeError if type_error else ScenarioError
        raise cls(self.ctx.source, self.key(name) if name else self.path, message)

    def has(self, name):
        return name in self.data

    def renamed(self, old, new, *, deg=False):
        """The key to read for ``new``: ``old``, its deprecated spelling, when only that is given (it warns,
        naming the file and the dotted key), else ``new``. Both given: ScenarioError naming both.
        ``deg``: the ``_deg`` forms (``old_deg`` / ``new_deg``) count as the same key."""
        olds = (old, old + "_deg") if deg else (old,)
        news = (new, new + "_deg") if deg else (new,)
        have_old = [k for k in olds if k in self.data]
        have_new = [k for k in news if k in self.data]
        if have_old and have_new:
            self.fail(have_old[0], f"give either {self.key(have_new[0])} or its deprecated old name "
                                   f"{self.key(have_old[0])}, not both")
        if not have_old:
            return new
        for k in have_old:
            warn_renamed_key(self.ctx.source, self.key(k), self.key(new + k[len(old):]))
        return old

    def _absent(self, name, default, what):
        """Mark ``name`` read; True when it is absent and ``default`` applies (error if required)."""
        self.used.add(name)
        if name in self.data:
            return False
        if default is _REQUIRED:
            unread = sorted(set(self.data) - self.used)
            hint = f"; unrecognised so far here: {', '.join(unread)}" if unread else ""
            self.fail(name, f"is required ({what}){hint}")
        return True

    def raw(self, name, default=_REQUIRED, what="a value"):
        return default if self._absent(name, default, what) else self.data[name]

    def number(self, name, default=_REQUIRED, *, lo=None, hi=None, lo_open=False, unit=""):
        """A finite float in [lo, hi] (``lo_open``: > lo); TOML integers are accepted."""
        rng = _range_text(lo, hi, lo_open, unit)
        if self._absent(name, default, f"a number{rng}"):
            return default
        value = self.data[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(name, f"must be a number{rng}, got {_type_name(value)} {value!r}", True)
        value = float(value)
        if not math.isfinite(value):
            self.fail(name, f"must be finite{rng}, got {value!r}")
        if (lo is not None and (value < lo or (lo_open and value == lo))) or (hi is not None and value > hi):
            self.fail(name, f"must be{rng}, got {value!r}")
        return value

    def integer(self, name, default=_REQUIRED, *, lo=None, hi=None):
        rng = _range_text(lo, hi, False, "")
        if self._absent(name, default, f"an integer{rng}"):
            return default
        value = self.data[name]
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(name, f"must be an integer{rng}, got {_type_name(value)} {value!r}", True)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            self.fail(name, f"must be an integer{rng}, got {value!r}")
        return value

    def boolean(self, name, default=_REQUIRED):
        if self._absent(name, default, "true or false"):
            return default
        value = self.data[name]
        if not isinstance(value, bool):
            self.fail(name, f"must be true or false, got {_type_name(value)} {value!r}", True)
        return value

    def string(self, name, default=_REQUIRED, *, choices=None, upper=False):
        """A non-empty string; with ``choices``, one of them (case-insensitive, returned normalised)."""
        what = f"one of {list(choices)}" if choices else "a string"
        if self._absent(name, default, what):
            return default
        value = self.data[name]
        if not isinstance(value, str):
            self.fail(name, f"must be {what}, got {_type_name(value)} {value!r}", True)
        if choices is not None:
            norm = value.upper() if upper else value.lower()
            if norm not in choices:
                self.fail(name, f"must be one of {list(choices)}, got {value!r}")
            return norm
        if not value:
            self.fail(name, "must be a non-empty string, got ''")
        return value

    def array(self, name, shape, default=_REQUIRED, *, unit=""):
        """A float array of ``shape`` (-1: any length >= 1)."""
        want = "x".join("N" if s == -1 else str(s) for s in shape)
        what = f"an array of {want} numbers{f' [{unit}]' if unit else ''}"
        if self._absent(name, default, what):
            return default
        value = self.data[name]
        if not _is_numeric_nest(value):
            self.fail(name, f"must be {what}, got {_type_name(value)} {value!r}", True)
        try:
            arr = np.array(value, dtype=np.float64)
        except ValueError:  # ragged nesting
            self.fail(name, f"must be {what}, got a ragged array {value!r}")
        ok = arr.ndim == len(shape) and all(s in (-1, n) for s, n in zip(shape, arr.shape)) and arr.size > 0
        if not ok:
            self.fail(name, f"must be {what}, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            self.fail(name, f"must hold finite numbers, got {value!r}")
        return arr

    def angle(self, name, default=_REQUIRED, *, lo=None, hi=None, per=""):
        """An angle [rad] (``per="/s"``: a rate [rad/s]) given as ``name`` or ``name_deg`` (deg), not both."""
        if self.has(name) and self.has(name + "_deg"):
            self.fail(name, f"give either {name} [rad] or {name}_deg [deg], not both")
        self.used.update((name, name + "_deg"))
        if self.has(name + "_deg"):
            lo_d = None if lo is None else math.degrees(lo)
            hi_d = None if hi is None else math.degrees(hi)
            return math.radians(self.number(name + "_deg", lo=lo_d, hi=hi_d, unit="deg" + per))
        if not self.has(name) and default is _REQUIRED:
            self.fail(name, f"is required (a number [rad{per}], or {name}_deg in deg{per})")
        return self.number(name, default, lo=lo, hi=hi, unit="rad" + per)

    def table(self, name, default=_REQUIRED):
        if self._absent(name, default, "a table"):
            return None if default is None else _Table(dict(default), self.key(name), self.ctx)
        value = self.data[name]
        if not isinstance(value, dict):
            self.fail(name, f"must be a table, got {_type_name(value)} {value!r}", True)
        return _Table(value, self.key(name), self.ctx)

    def tables(self, name):
        value = self.raw(name, [], "an array of tables")
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.fail(name, f"must be an array of tables ([[{name}]]), got {_type_name(value)}", True)
        return [_Table(v, f"{self.key(name)}[{i}]", self.ctx) for i, v in enumerate(value)]

    def path_to_file(self, name):
        """An existing file named relative to the scenario file (or absolute); its absolute path."""
        text = self.string(name)
        path = text if os.path.isabs(text) else os.path.join(self.ctx.base_dir, text)
        if not os.path.isfile(path):
            self.fail(name, f"file not found: {text!r} (looked for {os.path.abspath(path)!r}; paths are "
                            "relative to the scenario file)")
        return os.path.abspath(path)

    def finish(self, allowed=None):
        """Reject every key that was not read (or not in ``allowed``)."""
        known = set(allowed) if allowed is not None else self.used
        extra = sorted(set(self.data) - known)
        if extra:
            names = [f"{k} (or {k}_deg)" if k + "_deg" in known else k for k in sorted(known)
                     if not (k.endswith("_deg") and k[:-4] in known)]
            accepted = ", ".join(names) or "none"
            self.fail(extra[0], f"unknown key (accepted here: {accepted})")


def config_from_table(table, cls, *, keys=None, rename=None, defaults=None, values=None):
    """``cls(**fields)`` from the keys of ``table``: the API's dataclass ``cls`` gives the defaults
    (``dataclasses.fields``), the ranges and the messages; the table checks only the TOML type.

    keys:     TOML keys read (default: every init field of ``cls``, under its own name);
    rename:   {TOML key: field name} where they differ (e.g. ``{"dt": "h_max"}``);
    defaults: {field: value} used where the key is absent, instead of the API's default (a field
              without either is required);
    values:   {field: value} set by the caller, not read from the table.

    A field's TOML type follows its annotation (or its default's type): float -> a finite number
    (integers accepted), int -> an integer, bool -> true/false, str -> a string (lower-cased: the
    API's choices are lower-case names). A ``ValueError`` / ``TypeError`` of ``cls`` becomes a
    ``ScenarioError`` / ``ScenarioTypeError`` at the key its message names (else at the table), with
    the API's message.
    """
    rename, defaults = dict(rename or {}), dict(defaults or {})
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    keys = tuple(fields) if keys is None else tuple(keys)
    out = dict(values or {})
    for key in keys:
        name = rename.get(key, key)
        f = fields[name]
        if name in defaults:
            default = defaults[name]
        elif f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = _REQUIRED
        kind = f.type if isinstance(f.type, type) else type(default)
        if not table.has(key) and default is not _REQUIRED:
            if name in defaults:
                out[name] = default
            continue  # the API's own default applies
        if kind is bool:
            out[name] = table.boolean(key, default)
        elif kind is int:
            out[name] = table.integer(key, default)
        elif kind is str:
            out[name] = table.string(key, default).lower()
        elif kind is float:
            out[name] = table.number(key, default)
        else:
            out[name] = table.raw(key, default)
    try:
        return cls(**out)
    except (ValueError, TypeError) as exc:
        names = {rename.get(k, k): k for k in keys}
        table.fail(_key_named(str(exc), names), str(exc), isinstance(exc, TypeError))


def _key_named(message, names):
    """The TOML key (of {field: key}) whose field the API's ``message`` names first ("" if none)."""
    best = None
    for name, key in names.items():
        m = re.search(rf"(?<![\w]){re.escape(name)}(?![\w])", message)
        if m is not None and (best is None or (m.start(), -len(name)) < best[0]):
            best = ((m.start(), -len(name)), key)
    return "" if best is None else best[1]


def _range_text(lo, hi, lo_open, unit):
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"
    if lo is not None:
        return f" {'>' if lo_open else '>='} {lo:g}{u}"
    if hi is not None:
        return f" <= {hi:g}{u}"
    return f" [{unit}]" if unit else ""


def _is_numeric_nest(value):
    if isinstance(value, list):
        return len(value) > 0 and all(_is_numeric_nest(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass
class _Context:
    """What the section parsers share: the file, the simulation frame, Earth, gravity's GM (``orbit_mu``:
    None for a uniform field, which has no orbit), the minimum altitude, the device of the memory check, the
    atmosphere model (None: none, so no object may have a drag area or an aero table), the radiation-pressure
    model (None: no object may have cr or srp_area) and the aero tables read so far ({absolute path or
    constant coefficients: AeroTable}, one object per distinct table: the simulation packs them by identity)."""

    source: str
    base_dir: str
    frame: str = "ECI"
    earth: Earth = None
    mu: float = EGM2008_GM
    orbit_mu: float = EGM2008_GM
    min_altitude: float = 0.0
    device: object = None
    atmosphere: object = None
    srp: object = None
    aero_tables: dict = dataclasses.field(default_factory=dict)


# ---------------------------------------------------------------------------------------------
# overrides


_SEGMENT = re.compile(r"([A-Za-z0-9_-]+)((?:\[\d+\])*)")


def parse_override(text):
    """``"key=value"`` -> (key, value); the value is read as a TOML value (bare words as strings)."""
    if not isinstance(text, str) or "=" not in text:
        raise ValueError(f"override must be 'key=value' (e.g. gravity.degree=8), got {text!r}")
    key, value = (s.strip() for s in text.split("=", 1))
    if not key:
        raise ValueError(f"override must name a key before '=', got {text!r}")
    try:
        return key, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return key, value  # e.g. frame=ECF: a bare word is a string


def _split_key(key, source):
    steps = []
    for part in key.split("."):
        m = _SEGMENT.fullmatch(part)
        if m is None:
            raise ScenarioError(source, key, "override key must be dotted names with [index] (e.g. "
                                             "bodies[0].shape.radius)")
        steps.append(m.group(1))
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return steps


def copy_tables(value):
    """A copy of parsed TOML (or any nest of dicts and lists): new tables and arrays, the leaves shared
    (str, numbers, bools and date-times are immutable); what ``apply_overrides`` may change in place."""
    if isinstance(value, dict):
        return {k: copy_tables(v) for k, v in value.items()}
    if isinstance(value, list):
        return [copy_tables(v) for v in value]
    return value


def apply_overrides(data, overrides, source="<overrides>"):
    """Set dotted keys of the parsed TOML ``data`` (in place): ``overrides`` is a dict {key: value} or a
    sequence of "key=value" strings. Missing tables are created; indices must exist."""
    items = overrides.items() if isinstance(overrides, dict) else (parse_override(o) for o in overrides)
    for key, value in items:
        steps = _split_key(key, source)
        node, done = data, []
        for step, nxt in zip(steps[:-1], steps[1:]):
            node = _child(node, step, nxt, done, key, source)
            done.append(step)
        last = steps[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ScenarioError(source, key, f"index [{last}] does not exist")
        elif not isinstance(node, dict):
            raise ScenarioError(source, key, f"{_path_text(done)} is not a table")
        node[last] = value
    return data


def _child(node, step, nxt, done, key, source):
    if isinstance(step, int):
        if not isinstance(node, list) or step >= len(node):
            have = len(node) if isinstance(node, list) else 0
            raise ScenarioError(source, key, f"{_path_text(done)}[{step}] does not exist (there are {have})")
        return node[step]
    if not isinstance(node, dict):
        raise ScenarioError(source, key, f"{_path_text(done)} is not a table")
    if step not in node:
        if isinstance(nxt, int):
            raise ScenarioError(source, key, f"{_path_text(done + [step])} does not exist")
        node[step] = {}
    return node[step]


def _path_text(steps):
    out = ""
    for s in steps:
        out += f"[{s}]" if isinstance(s, int) else (f".{s}" if out else s)
    return out or "the scenario"


def _toml_text(value):
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_text(v)}" for k, v in value.items()) + "}"
    return repr(value)
