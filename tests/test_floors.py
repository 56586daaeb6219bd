"""Each floor imports only from the floors below it (read off the source, statically): inside the
package physics < control < config < sim < envs < render/replay; above it ``agents`` (training,
evaluation, the ``tmav`` CLI), and ``benchmarks`` on top. Tests import the installed packages only,
never ``benchmarks``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tmav_gym"

# module (or folder) -> the tmav_gym parts it may import
ALLOWED = {
    "physics": {"physics"},
    "control": {"physics", "control"},
    "config.py": {"physics"},
}


def _package_imports(source: str, rel: tuple[str, ...]) -> set[str]:
    """The first part below tmav_gym of every module that ``source``, the module at ``rel`` (its
    path below tmav_gym), imports: ``physics``, ``config``, ..."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the module's own folder
                base = list(rel[:-1])[: len(rel) - node.level]
                parts = base + (node.module.split(".") if node.module else [])
                if not parts:  # "from .. import x": the names are the parts
                    parts = [alias.name for alias in node.names]
                out.add(parts[0].removesuffix(".py"))
            elif node.module and node.module.split(".")[0] == "tmav_gym":
                parts = node.module.split(".")[1:] or [alias.name for alias in node.names]
                out.add(parts[0])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "tmav_gym" and len(parts) > 1:
                    out.add(parts[1])
                if parts[0] == "agents":
                    out.add("agents")
    return out


@pytest.mark.parametrize("floor", sorted(ALLOWED))
def test_a_floor_imports_only_from_below(floor):
    target = PACKAGE / floor
    files = sorted(target.glob("*.py")) if target.is_dir() else [target]
    for path in files:
        imported = {name.removesuffix(".py") for name in _package_imports(path.read_text(), path.relative_to(PACKAGE).parts)}
        allowed = {name.removesuffix(".py") for name in ALLOWED[floor]}
        assert imported <= allowed, f"{path.relative_to(PACKAGE)} imports {sorted(imported - allowed)}"


def test_the_checker_sees_an_upward_import():
    rel = ("physics", "probe.py")
    assert _package_imports("from ..envs import TetheredHoverEnv\n", rel) == {"envs"}
    assert _package_imports("from .. import sim\n", rel) == {"sim"}
    assert _package_imports("import tmav_gym.agents_like.x\nfrom tmav_gym.config import SimConfig\n", rel) == {
        "agents_like", "config"}
    assert _package_imports("from .tether import node_mass\n", rel) == {"physics"}


def _top_level_imports(source: str, strings: bool = True) -> set[str]:
    """The top-level module of every absolute import in ``source`` and, with ``strings``, of every
    dotted ``agents.``/``benchmarks.`` name in a string (how an ``importlib`` import would hide one)."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            out.update(alias.name.split(".")[0] for alias in node.names)
        elif strings and isinstance(node, ast.Constant) and isinstance(node.value, str):
            head = node.value.split(".")[0]
            if head in ("agents", "benchmarks") and "." in node.value and " " not in node.value:
                out.add(head)
    return out


def test_the_package_imports_no_agents_and_no_benchmarks():
    for path in sorted(PACKAGE.rglob("*.py")):
        bad = _top_level_imports(path.read_text()) & {"agents", "benchmarks"}
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_agents_and_tests_import_no_benchmarks():
    for path in sorted((ROOT / "agents").rglob("*.py")):
        if path.name == "cli.py":  # the tmav command runs everything, ``tmav bench`` included
            continue
        assert "benchmarks" not in _top_level_imports(path.read_text()), path.relative_to(ROOT)
    for path in sorted((ROOT / "tests").rglob("*.py")):  # a test may run a benchmark as a program
        assert "benchmarks" not in _top_level_imports(path.read_text(), strings=False), path.relative_to(ROOT)


def test_the_import_checker_sees_lazy_and_dotted_imports():
    assert _top_level_imports('import importlib\nimportlib.import_module("agents.evaluate")\n') == {"importlib", "agents"}
    assert _top_level_imports("from benchmarks.speed import run\nimport numpy as np\n") == {"benchmarks", "numpy"}
    assert _top_level_imports('print("agents and benchmarks.")\n') == set()
