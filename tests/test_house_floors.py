"""The house (docs/ARCHITECTURE.md, "Floors"): common -> sim -> services -> cli, each floor importing only its
own and the floors below, no circle between modules, no module taking another's private name, and every
package of the tree named in the architecture document."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FLOORS = {"common": 1, "sim": 2, "services": 3, "cli": 4}


def _modules() -> dict[str, Path]:
    out = {}
    for top in FLOORS:
        for f in (REPO / top).rglob("*.py"):
            name = ".".join(f.relative_to(REPO).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = f
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path) -> list[tuple[str, list[str]]]:
    """(imported module, names taken from it) for every import of ``module`` (relative ones resolved)."""
    pkg = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            for a in node.names:  # "from pkg import module" imports the module
                sub = f"{base}.{a.name}"
                out.append((sub, []) if sub in MODULES else (base, [a.name]))
    return out


def _edges() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {m: set() for m in MODULES}
    for m, f in MODULES.items():
        for target, _ in _imports(m, f):
            t = _resolve(target)
            if t and t != m:
                edges[m].add(t)
    return edges


def _floor(module: str) -> int:
    return FLOORS[module.split(".")[0]]


def test_every_import_stays_on_its_floor_or_goes_down():
    up = sorted(f"{a} -> {b}" for a, bs in _edges().items() for b in bs if _floor(b) > _floor(a))
    assert not up, "imports that run back up a floor:\n" + "\n".join(up)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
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
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_no_circles_between_modules():
    # a package's __init__ re-exporting its own modules is its public surface, not a circle
    edges = {m: {t for t in ts if not (m in t and MODULES[m].name == "__init__.py" and t.startswith(m + "."))}
             for m, ts in _edges().items()}
    assert not _cycles(edges)


def test_the_cycle_finder_finds_one():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_module_takes_another_modules_private_name():
    taken = sorted(f"{m}: {name} from {target}" for m, f in MODULES.items() for target, names in _imports(m, f)
                   for name in names if name.startswith("_") and not name.startswith("__")
                   and _resolve(target) not in (None, m))
    assert not taken


@pytest.mark.parametrize("package", sorted({".".join(f.relative_to(REPO).parts[:-1]) for f in
                                            (REPO / t / "__init__.py" for t in FLOORS)} |
                                           {".".join(p.relative_to(REPO).parts) for t in FLOORS
                                            for p in (REPO / t).glob("*/") if (p / "__init__.py").exists()}))
def test_every_package_is_in_the_architecture_document(package):
    text = (REPO / "docs" / "ARCHITECTURE.md").read_text()
    assert f"`{package.replace('.', '/')}/`" in text, f"docs/ARCHITECTURE.md does not name {package}/"
