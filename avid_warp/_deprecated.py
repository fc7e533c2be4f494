"""Old names kept for one release: keyword arguments, attributes, dict keys and module paths.

Every alias warns with ``AvidWarpDeprecationWarning`` (a ``DeprecationWarning``) naming the new
spelling, and gives exactly what the new name gives. The test suite turns this warning into an error
(``pyproject.toml``), so only ``tests/test_deprecations*.py`` may use an old name. Removing the aliases
next release means deleting their rows here and in those tests. The table of names is in
``docs/architecture.md``.
"""

import functools
import importlib
import importlib.abc
import importlib.util
import sys
import warnings


class AvidWarpDeprecationWarning(DeprecationWarning):
    """An avid_warp name that is going away; the message names its replacement."""


def warn_renamed(old, new, *, stacklevel=3):
    """Warn that ``old`` is now spelt ``new`` (stacklevel 3: the caller of the function that warns)."""
    warnings.warn(f"{old} is deprecated; use {new} (it will be removed in the next release)",
                  AvidWarpDeprecationWarning, stacklevel=stacklevel)


def renamed_kwargs(**old_to_new):
    """Decorator: keyword ``old`` still works as ``new`` with a warning; both given is a TypeError."""

    def wrap(func):
        @functools.wraps(func)
        def inner(*args, **kwargs):
            for old, new in old_to_new.items():
                if old in kwargs:
                    if new in kwargs:
                        raise TypeError(f"{func.__qualname__}() got both {old}= (deprecated) and {new}=; "
                                        f"give only {new}=")
                    warn_renamed(f"{func.__qualname__}({old}=)", f"{new}=")
                    kwargs[new] = kwargs.pop(old)
            return func(*args, **kwargs)

        inner.__deprecated_kwargs__ = dict(old_to_new)
        return inner

    return wrap


class alias_attr:
    """Class attribute ``old = alias_attr("new")``: reading or writing ``obj.old`` warns and goes to
    ``obj.new``."""

    def __init__(self, new):
        self.new = new
        self.old = None

    def __set_name__(self, owner, name):
        self.old = f"{owner.__name__}.{name}"

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        warn_renamed(self.old, f"{type(obj).__name__}.{self.new}", stacklevel=3)
        return getattr(obj, self.new)

    def __set__(self, obj, value):
        warn_renamed(self.old, f"{type(obj).__name__}.{self.new}", stacklevel=3)
        setattr(obj, self.new, value)


class AliasDict(dict):
    """A dict whose old keys (``ALIASES`` old -> new, set per subclass or instance) still read, with a
    warning. Only the new keys are stored, so iteration and ``len`` show the new names only."""

    ALIASES = {}

    def _new_key(self, key):
        new = self.ALIASES.get(key) if isinstance(key, str) else None
        if new is not None and not dict.__contains__(self, key):
            warn_renamed(f"key {key!r}", repr(new), stacklevel=4)
            return new
        return key

    def __getitem__(self, key):
        return dict.__getitem__(self, self._new_key(key))

    def get(self, key, default=None):
        return dict.get(self, self._new_key(key), default)

    def __contains__(self, key):
        if isinstance(key, str) and key in self.ALIASES and not dict.__contains__(self, key):
            return dict.__contains__(self, self.ALIASES[key])
        return dict.__contains__(self, key)


def alias_dict(values, aliases):
    """``values`` (a dict) as an ``AliasDict`` that also reads the old keys of ``aliases`` (old -> new)."""
    out = type("AliasDict", (AliasDict,), {"ALIASES": dict(aliases)})(values)
    return out


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports of a moved module's old path (``avid_warp.collision.screen``) give the module at its new path,
    the same module object (so a monkeypatch through either name is seen by both), with a warning."""

    def __init__(self, moved):
        self.moved = dict(moved)
        self._own_spec = {}

    def find_spec(self, fullname, path=None, target=None):
        if fullname in self.moved:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        new = self.moved[spec.name]
        warn_renamed(f"module {spec.name}", new, stacklevel=8)
        module = importlib.import_module(new)
        self._own_spec[id(module)] = module.__spec__
        return module

    def exec_module(self, module):
        # The module is the one already executed at its new path, registered under the old name too.
        # importlib has just set its __spec__ to the alias's; give it back its own.
        module.__spec__ = self._own_spec.pop(id(module), module.__spec__)


def register_moved_modules(moved):
    """Install the finder for ``moved`` ({old dotted path: new dotted path}) once per process."""
    for finder in sys.meta_path:
        if isinstance(finder, _MovedModuleFinder):
            finder.moved.update(moved)
            return finder
    finder = _MovedModuleFinder(moved)
    sys.meta_path.insert(0, finder)
    return finder
