"""The code's layers (docs/design.md, "The code's layers"): which package may import which, and
no import circles. Every import counts, a function's own included: a lazy import is still a
dependency."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("orchestrator", "fmus", "benchmarks", "examples")

# layer -> the packages it must not import (a prefix matches the package and its modules)
FORBIDDEN = {
    "orchestrator.core": ("fmus", "orchestrator.study", "orchestrator.cli", "benchmarks", "examples"),
    "orchestrator.study": ("orchestrator.cli", "benchmarks", "examples"),
    "fmus": ("orchestrator", "benchmarks", "examples"),
    "fmus.models": (
        "fmus.slaves",
        "fmus.native",
        "fmus.build",
        "fmus.bundle",
        "pythonfmu",
        "pythonfmu3",
        "fmpy",
    ),
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {
        _module_name(p): p
        for pkg in PACKAGES
        for p in sorted((ROOT / pkg).rglob("*.py"))
        if "__pycache__" not in p.parts and "fixtures" not in p.parts
    }


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports, absolute, ``from x import y`` as both ``x`` and ``x.y``."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _base(name, path, node)
            found.add(base)  # the package itself, or the module its names come from
            found.update(f"{base}.{a.name}" for a in node.names)
    return found


def _module_imports(name: str, path: Path) -> set[str]:
    """The modules of ours ``name`` depends on: ``from pkg import mod`` is an arrow to ``pkg.mod``
    alone (not to ``pkg``'s ``__init__``), ``from mod import name`` to ``mod``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in MODULES)
        elif isinstance(node, ast.ImportFrom):
            base = _base(name, path, node)
            subs = {f"{base}.{a.name}" for a in node.names} & set(MODULES)
            out |= subs
            if len(subs) < len(node.names) and base in MODULES:
                out.add(base)
    out.discard(name)
    return out


def _base(name: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module of ``from ... import``, relative imports resolved."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    base = node.module or ""
    if node.level:
        up = package.split(".")[: len(package.split(".")) - node.level + 1]
        base = ".".join(up + ([base] if base else []))
    return base


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


MODULES = _modules()
IMPORTS = {name: _imports(name, path) for name, path in MODULES.items()}


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(layer):
    wrong = sorted(
        f"{name} imports {target}"
        for name, targets in IMPORTS.items()
        if _within(name, layer)
        for target in targets
        for banned in FORBIDDEN[layer]
        if _within(target, banned)
    )
    assert not wrong, wrong


def test_the_rule_sees_a_violation():
    """The scan finds what the rule forbids: a relative and a function-level import."""
    code = "def f():\n    from ..study import metrics\n    import fmus.models.uef\n"
    fake = ROOT / "orchestrator" / "core" / "_probe_layers.py"
    try:
        fake.write_text(code)
        found = _imports("orchestrator.core._probe_layers", fake)
    finally:
        fake.unlink()
    assert {"orchestrator.study.metrics", "fmus.models.uef"} <= found


def test_no_import_circles():
    """Among our modules (a package's ``__init__`` counted as a module of its own)."""
    edges = {n: _module_imports(n, p) for n, p in MODULES.items()}
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                circles.append(sorted(group))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(edges):
        if v not in index:
            visit(v)
    assert not circles, circles


def test_importing_the_core_loads_no_study_and_no_fmus():
    """At run time too: every core module imported, nothing of the study or of ``fmus`` loaded
    (the package's public API is loaded on first use)."""
    core = sorted(n for n in MODULES if _within(n, "orchestrator.core"))
    code = (
        "import sys\n"
        + "".join(f"import {n}\n" for n in core)
        + "bad = sorted(m for m in sys.modules if m.split('.')[0] == 'fmus'"
        + " or m.startswith('orchestrator.study'))\n"
        + "print(len(bad)); print(bad)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert proc.stdout.splitlines()[0] == "0", proc.stdout


def test_no_module_over_600_lines():
    long = {
        n: len(p.read_text().splitlines())
        for n, p in MODULES.items()
        if n.split(".")[0] in ("fmus", "orchestrator")
    }
    assert not {n: k for n, k in long.items() if k > 600}
