"""The catalogue of parts the cell knows: the paper's primitives (``common/parts/catalogue.json``, built in) and
the parts of a catalogue directory (one ``NAME/part.json`` each, written by ``binpick part add``).

Every spec the catalogue hands out has its files resolved to absolute paths (``spec.resolve_paths``), so a
spec sent to another process, or read from another working directory, names the same files.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from common.errors import GeometryError, UnknownModel
from common.parts.model import ObjectModel
from common.parts.spec import model_from_spec, resolve_paths

__all__ = ["BUILTIN_CATALOGUE", "CATALOGUE_ENV", "DEFAULT_CATALOGUE", "PART_FILE", "Catalogue", "default_catalogue_dir",
           "load_catalogue", "open_catalogue", "read_part_file"]

BUILTIN_CATALOGUE = Path(__file__).with_name("catalogue.json")
DEFAULT_CATALOGUE = BUILTIN_CATALOGUE  # the catalogue when none is given
PART_FILE = "part.json"
CATALOGUE_ENV = "BINPICK_CATALOGUE"


class Catalogue:
    """Model id -> ``ObjectModel``; ``get`` raises ``UnknownModel`` listing the known ids. ``source`` is the
    file or directory it was read from."""

    def __init__(self, models: dict[str, ObjectModel], specs: dict[str, dict] | None = None,
                 source: Path | None = None):
        self._models = dict(models)
        self._specs = dict(specs or {})
        self.source = source

    def get(self, model_id: str) -> ObjectModel:
        try:
            return self._models[model_id]
        except KeyError:
            raise UnknownModel(str(model_id), list(self._models)) from None

    def spec(self, model_id: str) -> dict:
        """The spec dict the model was built from, files absolute (the shared bench format for primitives)."""
        self.get(model_id)
        return dict(self._specs.get(model_id, {}))

    @property
    def ids(self) -> list[str]:
        return sorted(self._models)

    def __contains__(self, model_id: object) -> bool:
        return model_id in self._models

    def __len__(self) -> int:
        return len(self._models)

    def require(self, model_ids: list[str] | tuple[str, ...]) -> None:
        """Raise ``UnknownModel`` for the first of ``model_ids`` the catalogue does not know."""
        for m in model_ids:
            self.get(m)

    @classmethod
    def from_specs(cls, specs: dict[str, dict], base_dir: str | Path | None = None,
                   source: Path | None = None) -> Catalogue:
        """From ``{model_id: spec}`` (e.g. the ``models`` JSON of a shared bench file); relative files are
        resolved against ``base_dir``."""
        resolved = {mid: resolve_paths(s, base_dir) for mid, s in specs.items()}
        models = {mid: model_from_spec(s, mid) for mid, s in resolved.items()}
        return cls(models, resolved, source)


def _read_json(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise GeometryError(f"cannot read the {what} '{path}': {exc}") from None
    if not isinstance(data, dict):
        raise GeometryError(f"the {what} '{path}' must hold a JSON object")
    return data


def _file_specs(path: Path) -> dict[str, dict]:
    specs = _read_json(path, "catalogue").get("models")
    if not isinstance(specs, dict):
        raise GeometryError(f"catalogue '{path}' must hold an object {{'models': {{id: spec}}}}")
    return {mid: resolve_paths(s, path.parent) if isinstance(s, dict) else s for mid, s in specs.items()}


def read_part_file(part_dir: Path) -> dict:
    """A part directory's ``part.json``: ``{"format": 1, "name", "spec": {...}, "info": {...}}``."""
    data = _read_json(part_dir / PART_FILE, "part file")
    if not isinstance(data.get("spec"), dict) or not isinstance(data.get("name"), str):
        raise GeometryError(f"part file '{part_dir / PART_FILE}' lacks its 'name' or 'spec'")
    return data


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """The built-in primitives (``path`` None); a catalogue JSON file ``{"models": {model_id: spec}}``; or a
    catalogue directory: the built-in primitives and every part ``NAME/part.json`` in it (a part of the same
    name as a primitive replaces it). Relative paths name the same files from any working directory."""
    if path is None:
        return Catalogue.from_specs(_file_specs(BUILTIN_CATALOGUE), source=BUILTIN_CATALOGUE)
    p = Path(path).expanduser().resolve()
    if p.is_dir():
        specs = _file_specs(BUILTIN_CATALOGUE)
        for part_dir in sorted(d for d in p.iterdir() if (d / PART_FILE).is_file()):
            part = read_part_file(part_dir)
            specs[part["name"]] = resolve_paths(part["spec"], part_dir)
        return Catalogue.from_specs(specs, source=p)
    if not p.exists():
        raise GeometryError(f"catalogue '{path}' does not exist (a catalogue JSON file or a directory of parts)")
    return Catalogue.from_specs(_file_specs(p), source=p)


def default_catalogue_dir() -> Path:
    """Where ``binpick part add`` writes and the stack reads parts when no ``--catalogue`` is given:
    ``$BINPICK_CATALOGUE``, else ``./parts`` (absolute)."""
    return Path(os.environ.get(CATALOGUE_ENV) or "parts").expanduser().resolve()


def open_catalogue(path: str | Path | None = None, models: list[str] | tuple[str, ...] | None = None
                   ) -> tuple[Catalogue, Path | None]:
    """The catalogue a command works with, checked once at its start: ``path`` (a catalogue directory or
    JSON file; None: the default directory when it exists, else the built-in primitives) and, if given, every
    one of ``models`` in it. (catalogue, its absolute path or None for the built-in one); ``GeometryError`` /
    ``UnknownModel`` name the problem."""
    if path is None:
        d = default_catalogue_dir()
        path = d if d.is_dir() else None
    p = Path(path).expanduser().resolve() if path is not None else None
    cat = load_catalogue(p)
    cat.require(list(models or ()))
    return cat, p
