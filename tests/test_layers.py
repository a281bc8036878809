"""The package layering: the domain packages never import the CLI package `geobdi`."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOWER_LAYERS = ("bus", "stations", "geometry_server")


def _imported_modules(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
    return out


def test_lower_layers_do_not_import_the_cli() -> None:
    offenders = []
    for package in LOWER_LAYERS:
        for path in sorted((ROOT / package).rglob("*.py")):
            for line, module in _imported_modules(path):
                if module == "geobdi" or module.startswith("geobdi."):
                    offenders.append(f"{path.relative_to(ROOT)}:{line}: imports {module}")
    assert offenders == []


def test_the_cli_still_offers_the_shared_names() -> None:
    from bus.errors import ConfigError, GeobdiError
    from bus.paths import DEFAULT_CELL_CONFIG
    from geobdi import argtypes, errors, paths

    assert errors.GeobdiError is GeobdiError and errors.ConfigError is ConfigError
    assert paths.DEFAULT_CELL_CONFIG == DEFAULT_CELL_CONFIG and DEFAULT_CELL_CONFIG.is_file()
    assert argtypes.endpoint("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"
