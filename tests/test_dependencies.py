"""Dependencies: every third-party import is declared in pyproject.toml (runtime code in ``dependencies``, tests
in the ``test`` extra too), every declared package is used, and constraints.txt pins each declared package at
the version installed here (the environment the suite passes on)."""

from __future__ import annotations

import ast
import importlib.metadata as md
import re
import sys
import tomllib
from functools import lru_cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# The project's packages and the tests' helper modules (tests/*.py, imported by name from the tests).
FIRST_PARTY = {"cli", "common", "services", "sim", "tests"} | {f.stem for f in (REPO / "tests").glob("*.py")}
# Installed by cmeel (the Python modules live under cmeel.prefix), so their metadata names no top-level module.
CMEEL_MODULES = {"coal": "coal", "pinocchio": "pin"}
# Declared but never imported by name, and why.
USED_INDIRECTLY = {"zstandard": "mcap writes zstd-compressed chunks through it"}


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(req: str) -> str:
    return _norm(re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0])


def _project() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]


def _imports(dirs: tuple[str, ...]) -> set[str]:
    out: set[str] = set()
    for d in dirs:
        for f in (REPO / d).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    out |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    out.add(node.module.split(".")[0])
    return {m for m in out if m not in sys.stdlib_module_names and m not in FIRST_PARTY}


@lru_cache(maxsize=1)
def _top_levels() -> dict[str, list[str]]:
    found = {k: list(v) for k, v in md.packages_distributions().items()}
    # Python 3.11's packages_distributions infers top-level names from .py files only: a distribution that is
    # one extension module at the top (manifold3d: manifold3d.cpython-311-*.so) is named by that file.
    for dist in md.distributions():
        for f in dist.files or ():
            if len(f.parts) == 1 and f.suffix in (".so", ".pyd"):
                found.setdefault(f.name.split(".")[0], []).append(dist.metadata["Name"])
    return found


def _distribution(module: str) -> str:
    if module in CMEEL_MODULES:
        return CMEEL_MODULES[module]
    dists = _top_levels().get(module)
    assert dists, f"'{module}' is imported but no installed distribution provides it"
    return _norm(dists[0])


def test_every_runtime_import_is_a_declared_dependency():
    declared = {_requirement_name(r) for r in _project()["dependencies"]}
    missing = {m: _distribution(m) for m in _imports(("cli", "common", "services", "sim"))
               if _distribution(m) not in declared}
    assert not missing, f"imported but not in [project] dependencies: {missing}"


def test_every_test_import_is_declared_in_the_test_extra_or_the_dependencies():
    p = _project()
    declared = {_requirement_name(r) for r in p["dependencies"] + p["optional-dependencies"]["test"]}
    missing = {m: _distribution(m) for m in _imports(("tests",)) if _distribution(m) not in declared}
    assert not missing, f"imported by tests but not declared: {missing}"


def test_every_declared_dependency_is_used():
    used = {_distribution(m) for m in _imports(("cli", "common", "services", "sim", "tests"))}
    p = _project()
    declared = {_requirement_name(r) for r in p["dependencies"]}
    tools = {"pytest-timeout", "ruff"}  # a pytest plugin and the linter: run, not imported
    unused = declared - used - set(USED_INDIRECTLY) - tools
    assert not unused, f"declared but never imported: {unused}"


def test_constraints_pin_every_declared_package_at_the_installed_version():
    pins = {}
    for line in (REPO / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: '{line}' is not NAME==VERSION"
            pins[_norm(name)] = version
    p = _project()
    for req in p["dependencies"] + p["optional-dependencies"]["test"]:
        name = _requirement_name(req)
        assert name in pins, f"{name} is declared but not pinned in constraints.txt"
        assert md.version(name) == pins[name], f"{name}: installed {md.version(name)}, pinned {pins[name]}"
