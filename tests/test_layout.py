"""The package's layout rules (docs/architecture.md), checked on the source: no import cycles, lazy
imports only where a comment says what they buy, every package declared, kernels free of host code,
one definition of every kernel id, no file over 800 lines, public API only in tools and examples."""

import ast
import os
import re
import subprocess
import sys
import tomllib

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAX_LINES = 800


def _package_modules():
    """{dotted name: (path, is_package)} of avid_warp (kernels mapped to avid_warp.kernels)."""
    out = {}
    for top, prefix in (("avid_warp", "avid_warp"), ("kernels", "avid_warp.kernels")):
        for d, dirs, files in os.walk(os.path.join(ROOT, top)):
            dirs[:] = [x for x in dirs if x != "__pycache__"]
            rel = os.path.relpath(d, os.path.join(ROOT, top))
            pkg = prefix if rel == "." else prefix + "." + rel.replace(os.sep, ".")
            for f in files:
                if f.endswith(".py"):
                    name = pkg if f == "__init__.py" else f"{pkg}.{f[:-3]}"
                    out[name] = (os.path.join(d, f), f == "__init__.py")
    return out


MODULES = _package_modules()


def _imports(name):
    """[(target module, is_local, line, source line)] of the avid_warp imports in module ``name``."""
    path, is_pkg = MODULES[name]
    src = open(path, encoding="utf-8").read()
    lines = src.split("\n")
    tree = ast.parse(src)
    parents = {c: p for p in ast.walk(tree) for c in ast.iter_child_nodes(p)}
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        up, local = node, False
        while up in parents and not local:
            up = parents[up]
            local = isinstance(up, (ast.FunctionDef, ast.AsyncFunctionDef))
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif node.level:
            base = name.split(".") if is_pkg else name.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            mod = ".".join(base + ([node.module] if node.module else []))
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names]
        else:
            mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names]
        for t in targets:
            if t.startswith("avid_warp") and t in MODULES:
                context = lines[node.lineno - 2: node.end_lineno]
                out.append((t, local, node.lineno, "\n".join(context)))
    return out


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return comps


def _is_ancestor(a, b):
    """A package importing its own submodule (or a submodule its package) is not a cycle of design."""
    return b.startswith(a + ".") or a.startswith(b + ".")


def test_no_import_cycles_counting_function_local_imports():
    graph = {m: {t for t, _, _, _ in _imports(m) if t != m and not _is_ancestor(m, t)} for m in MODULES}
    assert _cycles(graph) == []


def test_function_local_imports_say_what_they_buy():
    """A function-local import of package code hides the dependency graph; it is allowed only with a
    ``# lazy:`` comment (on the statement or the line before) saying what it buys."""
    bare = [f"{MODULES[m][0]}:{line}" for m in MODULES for t, local, line, text in _imports(m)
            if local and "# lazy:" not in text]
    assert bare == []


def test_every_package_is_declared_in_pyproject():
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        declared = set(tomllib.load(f)["tool"]["setuptools"]["packages"])
    found = {m for m, (_, is_pkg) in MODULES.items() if is_pkg}
    assert found - declared == set()


def test_kernels_import_no_host_code():
    host = [(m, t) for m in MODULES if m.startswith("avid_warp.kernels")
            for t, _, _, _ in _imports(m) if not t.startswith("avid_warp.kernels")]
    assert host == []


def test_no_file_over_the_line_limit():
    long = {path: n for path, _ in MODULES.values() if (n := len(open(path, encoding="utf-8").readlines())) > MAX_LINES}
    assert long == {}


def test_kernel_ids_are_defined_once():
    """Ids shared by kernels and host live in kernels/ids.py; a host module may re-export one
    (``SHAPE_BOX = ids.SHAPE_BOX``) but never restate its number."""
    literal = re.compile(r"^_?(SHAPE|STATUS|FLAG|MODE|FRAME|TOI|STAT|EVENT|GRAVITY)_\w+\s*=\s*-?\d", re.M)
    settings = {"TOI_MAX_ITERATIONS", "TOI_REL_TOL"}  # numerical settings of the search, not ids
    restated = [(m, hit.group(0)) for m, (path, _) in MODULES.items()
                if not m.startswith("avid_warp.kernels")
                for hit in literal.finditer(open(path, encoding="utf-8").read())
                if hit.group(0).split("=")[0].strip() not in settings]
    assert restated == []


@pytest.mark.parametrize("folder", ["tools", "examples"])
def test_tools_and_examples_use_public_names_only(folder):
    private = []
    for f in sorted(os.listdir(os.path.join(ROOT, folder))):
        if not f.endswith(".py"):
            continue
        tree = ast.parse(open(os.path.join(ROOT, folder, f), encoding="utf-8").read())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("avid_warp"):
                parts = node.module.split(".") + [a.name for a in node.names]
                private += [f"{f}:{node.lineno}" for p in parts if p.startswith("_") and not p.startswith("__")]
    assert private == []


def test_host_api_imports_without_warp():
    """``import avid_warp`` and the host layers load no Warp (0.3-0.5 s): Warp initialises at the first
    simulation or kernel."""
    code = ("import sys, avid_warp, avid_warp.sim, avid_warp.scenario, avid_warp.io.recorder, avid_warp.coords, "
            "avid_warp.events, avid_warp.collision.screen; print('warp' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"


def test_moved_modules_are_the_same_objects_with_a_warning():
    """Every old module path gives the module at its new path (one object, so a monkeypatch through
    either name is seen by both) and warns naming the new path."""
    code = """
import importlib, json, warnings
import avid_warp
out = {}
for old, new in avid_warp._MOVED.items():
    module = importlib.import_module("avid_warp." + new)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        alias = importlib.import_module("avid_warp." + old)
    out[old] = [alias is module, [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning)],
                module.__spec__.name]
print(json.dumps(out))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    import json

    import avid_warp

    result = json.loads(out.stdout)
    assert set(result) == set(avid_warp._MOVED)
    for old, (same, messages, spec_name) in result.items():
        new = avid_warp._MOVED[old]
        assert same and spec_name == f"avid_warp.{new}", old
        assert len(messages) == 1 and f"avid_warp.{new}" in messages[0], (old, messages)
