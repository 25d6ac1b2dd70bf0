"""Layers (docs/architecture.md): drivers/ imports neither hil nor station; hil and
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

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("drivers", "hil", "station")
FORBIDDEN = {"drivers": {"hil", "station"}, "hil": {"station"}, "station": {"hil"}}
_MODULE_STRING = re.compile(r"^(?:-m\s+)?((?:drivers|hil|station)(?:\.\w+)+|(?:drivers|hil|station)(?=:))(?::\w+)?$")


def _docstring_nodes(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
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
        elif (
            isinstance(node, ast.Call)
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if name in ("import_module", "__import__"):
                out.append((node.lineno, node.args[0].value))
        elif isinstance(node, (ast.List, ast.Tuple)):
            elts = node.elts
            for a, b in zip(elts, elts[1:]):
                if (
                    isinstance(a, ast.Constant)
                    and a.value == "-m"
                    and isinstance(b, ast.Constant)
                    and isinstance(b.value, str)
                ):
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
    one = "-m station.some_widget"
    target = "station.perf_tui:run"
    other = "hil:main"
    not_a_module = "hil and station"
'''
    mods = sorted(m for _, m in references(src, "drivers.x"))
    assert mods == sorted(
        [
            "hil.plant",
            "station",
            "hil.faults",
            "importlib",
            "station.perf_tui",
            "hil.cli",
            "hil.cli",
            "station.some_widget",
            "station.perf_tui",
            "hil",
        ]
    )
    assert [m for _, m in references("from ..link import keys\nfrom . import bus\n", "drivers.link.x")] == [
        "drivers.link",
        "drivers.link",
    ]
    assert [m for _, m in references("from .. import station\n", "hil.commands.x")] == ["hil"]


def test_drivers_imports_neither_hil_nor_station():
    assert violations("drivers") == []


def test_hil_imports_no_station_code():
    assert violations("hil") == [], "hil must not import station (start it as a program: `snorkel-hil station ...`)"


def test_station_imports_no_hil_code():
    assert violations("station") == [], (
        "station must not import hil (errors: drivers.errors; what it shows about the vehicle: its snapshot or the log)"
    )
