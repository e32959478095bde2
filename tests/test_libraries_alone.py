"""The libraries stand alone: `retarget`, `render` and `worldmodel` import neither `h2r` nor each other, and their
own tests (``tests/<library>``) import only their library (h2r's tests of them: ``tests/stages``,
``tests/worldmodel_cli``)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

LIBRARIES = ("retarget", "render", "worldmodel")
TESTS = Path(__file__).resolve().parent

# Imports every module of one library with h2r made unimportable; prints the top-level packages then loaded.
_IMPORT_ALL = """
import importlib, importlib.abc, json, pkgutil, sys

class NoH2R(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "h2r" or name.startswith("h2r."):
            raise ImportError(f"{name} imported")

sys.meta_path.insert(0, NoH2R())
library = importlib.import_module(sys.argv[1])
for info in pkgutil.walk_packages(library.__path__, library.__name__ + "."):
    importlib.import_module(info.name)
print(json.dumps(sorted({name.split(".")[0] for name in sys.modules})))
"""


@pytest.mark.parametrize("library", LIBRARIES)
def test_the_library_imports_without_h2r_or_the_other_libraries(library):
    result = subprocess.run([sys.executable, "-c", _IMPORT_ALL, library], capture_output=True, text=True,
                            cwd=TESTS.parent, check=False)
    assert result.returncode == 0, result.stderr
    loaded = set(json.loads(result.stdout.splitlines()[-1]))
    assert library in loaded
    assert loaded & ({"h2r", *LIBRARIES} - {library}) == set()


def _imported_packages(path: Path) -> set[str]:
    packages = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            packages |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            packages.add(node.module.split(".")[0])
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and (node.value == "h2r" or node.value.startswith("h2r.")):
            packages.add("h2r")  # importorskip("h2r.robots"), a subprocess's "-m h2r ..."
    return packages


@pytest.mark.parametrize("library", LIBRARIES)
def test_the_library_tests_import_only_their_library(library):
    files = sorted((TESTS / library).glob("*.py"))
    assert files
    others = {"h2r", *LIBRARIES} - {library}
    assert {path.name: sorted(_imported_packages(path) & others) for path in files} == {p.name: [] for p in files}
