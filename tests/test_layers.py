"""Layers (design.md, docs/architecture.md): drivers/ imports neither hil nor station; hil and
station never import each other.  The scan reads the AST of every module of the three packages
and counts as a reference:

- ``import x`` / ``from x import y`` anywhere (module level, inside functions, under ``if``);
- ``importlib.import_module("x")`` and ``__import__("x")`` with a literal name;
- module paths in string literals: ``"pkg.mod"``, ``"pkg.mod:func"``, ``"-m pkg.mod"``, and a
  ``"-m"`` element followed by ``"pkg.mod"`` in a list or tuple (a command line).

Docstrings are prose and are not scanned.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("drivers", "hil", "station")
FORBIDDEN = {"drivers": {"hil", "station"}, "hil": {"station"}, "station": {"hil"}}
_MODULE_STRING = re.compile(r"^(?:-m\s+)?((?:drivers|hil|station)(?:\.\w+)+|(?:drivers|hil|station)(?=:))(?::\w+)?$")


def _docstring_nodes(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                ids.add(id(first.value))
    return ids


def _resolve_relative(module: str | None, level: int, importer: str) -> str:
    parts = importer.split(".")[:-level]  # the importer's package, ``level`` steps up
    return ".".join(parts + ([module] if module else []))


def references(source: str, importer: str) -> list[tuple[int, str]]:
    """(line, module path) of every module the source refers to (see the module docstring)."""
    tree = ast.parse(source)
    docs = _docstring_nodes(tree)
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve_relative(node.module, node.level, importer) if node.level else (node.module or "")
            out.append((node.lineno, mod))
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if name in ("import_module", "__import__"):
                out.append((node.lineno, node.args[0].value))
        elif isinstance(node, (ast.List, ast.Tuple)):
            elts = node.elts
            for a, b in zip(elts, elts[1:]):
                if isinstance(a, ast.Constant) and a.value == "-m" and isinstance(b, ast.Constant) \
                        and isinstance(b.value, str):
                    out.append((b.lineno, b.value))
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            m = _MODULE_STRING.match(node.value.strip())
            if m:
                out.append((node.lineno, m.group(1)))
    return sorted(set(out))  # a literal can be both a call argument and a module string


def violations(package: str) -> list[tuple[str, int, str]]:
    """(file, line, module) of every reference from ``package`` to a package it must not import."""
    found = []
    for path in sorted((ROOT / package).rglob("*.py")):
        rel = path.relative_to(ROOT)
        importer = ".".join(rel.with_suffix("").parts)
        for line, mod in references(path.read_text(), importer):
            if mod.split(".")[0] in FORBIDDEN[package]:
                found.append((str(rel), line, mod))
    return sorted(set(found))


def test_the_scan_sees_every_form_of_reference():
    src = '''
"""docstring naming hil.plant is prose"""
import hil.plant
from station import review
def f():
    from hil.faults import apply_fault_command
    import importlib
    importlib.import_module("station.perf_tui")
    __import__("hil.cli")
    cmd = [sys.executable, "-m", "hil.cli", "run"]
    one = "-m station.fake_vehicle"
    target = "station.perf_tui:run"
    other = "hil:main"
    not_a_module = "hil and station"
'''
    mods = sorted(m for _, m in references(src, "drivers.x"))
    assert mods == sorted(["hil.plant", "station", "hil.faults", "importlib", "station.perf_tui", "hil.cli",
                           "hil.cli", "station.fake_vehicle", "station.perf_tui", "hil"])
    assert [m for _, m in references("from ..link import keys\nfrom . import bus\n", "drivers.link.x")] == [
        "drivers.link", "drivers.link"]
    assert [m for _, m in references("from .. import station\n", "hil.commands.x")] == ["hil"]


def test_drivers_imports_neither_hil_nor_station():
    assert violations("drivers") == []


# RATCHET. The hil <-> station references left, (file, module) pairs, all being removed in
# parallel work (issue 10 phase 2 and the station rewrite): station still uses hil's errors,
# config loader, metrics and runner; hil's CLI (hil/commands) and hil/run_log.py start station
# code.  No new one may appear; when the last goes, the strict xfail below fails (XPASS) and must
# become a plain test.
KNOWN_HIL_STATION = {
    ("hil/commands/bench.py", "station.bench_tui"),
    ("hil/commands/log.py", "station.log_metrics"),
    ("hil/commands/perf.py", "station.perf_tui"),
    ("hil/commands/perf.py", "station.review"),
    ("hil/commands/review.py", "station.review"),
    ("hil/commands/station.py", "station.app"),
    ("hil/run_log.py", "station.recorder_sub"),
    ("station/log_metrics.py", "hil.errors"),
    ("station/log_metrics.py", "hil.config"),
    ("station/log_metrics.py", "hil.metrics"),
    ("station/perf_tui.py", "hil.runner"),
    ("station/perf_tui.py", "hil.transport.bus_run"),
    ("station/recorder_sub.py", "hil.errors"),
    ("station/review.py", "hil.errors"),
    ("station/review.py", "hil.config"),
}


def _hil_station() -> list[tuple[str, int, str]]:
    return violations("hil") + violations("station")


def test_no_new_hil_station_reference_beyond_the_known_ones():
    new = [v for v in _hil_station() if (v[0], v[2]) not in KNOWN_HIL_STATION]
    assert new == [], f"new hil<->station references (forbidden; station has drivers.errors for errors): {new}"


@pytest.mark.xfail(strict=True, reason="hil<->station references still exist (KNOWN_HIL_STATION); when this "
                                       "passes, delete this xfail mark and KNOWN_HIL_STATION: the rule is then hard")
def test_hil_and_station_never_import_each_other():
    assert _hil_station() == []
