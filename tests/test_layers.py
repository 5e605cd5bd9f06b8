"""The layers import one way: models <- systems <- diagrams <- analysis <- cli (nothing imports cli)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["models", "systems", "diagrams", "analysis", "cli"]
LOOKUPS = ("cfg.raw[", ".raw[\"", ".section(")
TOP_LEVEL = set(LAYERS)


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name


def _modules(layer: str):
    return sorted((ROOT / layer).rglob("*.py"))


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_go_down_the_layers(layer):
    allowed = set(LAYERS[: LAYERS.index(layer) + 1])
    upward = []
    for path in _modules(layer):
        for lineno, module in _imports(path):
            parts = module.split(".")
            if parts[0] == "legvision" and len(parts) > 1 and parts[1] in TOP_LEVEL and parts[1] not in allowed:
                upward.append(f"{path.relative_to(ROOT)}:{lineno} imports {module}")
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_every_import_uses_the_namespace():
    """`from models...` would import a second copy of a module (and of its exception classes)."""
    files = [p for layer in LAYERS + ["tests", "examples"] for p in (ROOT / layer).rglob("*.py")]
    bare = [f"{p.relative_to(ROOT)}:{n} imports {m}" for p in files for n, m in _imports(p) if m.split(".")[0] in TOP_LEVEL]
    assert not bare, "\n".join(bare)


def test_the_checker_sees_an_upward_import(tmp_path):
    """The walker itself: an upward import planted in a module is reported."""
    planted = tmp_path / "m.py"
    planted.write_text("from legvision.analysis.stability import default_box\nimport legvision.cli.main\n")
    assert [m for _, m in _imports(planted)] == ["legvision.analysis.stability", "legvision.cli.main"]


def test_configuration_is_read_through_the_schema():
    """No string lookups of configuration tables outside models/config.py."""
    offenders = [f"{p.relative_to(ROOT)}:{n}" for layer in LAYERS + ["tests", "examples"] for p in (ROOT / layer).rglob("*.py")
                 if p not in (ROOT / "models" / "config.py", Path(__file__).resolve())
                 for n, line in enumerate(p.read_text().splitlines(), 1) if any(s in line for s in LOOKUPS)]
    assert not offenders, offenders
