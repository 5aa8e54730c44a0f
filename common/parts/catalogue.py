"""The catalogue of object models the cell knows (``common/parts/catalogue.json`` by default)."""

from __future__ import annotations

import json
from pathlib import Path

from common.errors import GeometryError, UnknownModel
from common.parts.model import ObjectModel
from common.parts.spec import model_from_spec

__all__ = ["DEFAULT_CATALOGUE", "Catalogue", "load_catalogue"]

DEFAULT_CATALOGUE = Path(__file__).with_name("catalogue.json")


class Catalogue:
    """Model id -> ``ObjectModel``; ``get`` raises ``UnknownModel`` listing the known ids."""

    def __init__(self, models: dict[str, ObjectModel], specs: dict[str, dict] | None = None):
        self._models = dict(models)
        self._specs = dict(specs or {})

    def get(self, model_id: str) -> ObjectModel:
        try:
            return self._models[model_id]
        except KeyError:
            raise UnknownModel(str(model_id), list(self._models)) from None

    def spec(self, model_id: str) -> dict:
        """The spec dict the model was built from (the shared bench format for the primitives)."""
        self.get(model_id)
        return dict(self._specs.get(model_id, {}))

    @property
    def ids(self) -> list[str]:
        return sorted(self._models)

    def __contains__(self, model_id: object) -> bool:
        return model_id in self._models

    def __len__(self) -> int:
        return len(self._models)

    @classmethod
    def from_specs(cls, specs: dict[str, dict], base_dir: str | Path | None = None) -> Catalogue:
        """From ``{model_id: spec}`` (e.g. the ``models`` JSON of a shared bench file)."""
        models = {mid: model_from_spec(s, mid, base_dir) for mid, s in specs.items()}
        return cls(models, specs)


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Read a catalogue JSON file ``{"models": {model_id: spec}}`` (default: ``DEFAULT_CATALOGUE``)."""
    p = Path(path) if path is not None else DEFAULT_CATALOGUE
    try:
        data = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise GeometryError(f"cannot read the catalogue '{p}': {exc}") from None
    specs = data.get("models") if isinstance(data, dict) else None
    if not isinstance(specs, dict):
        raise GeometryError(f"catalogue '{p}' must hold an object {{'models': {{id: spec}}}}")
    return Catalogue.from_specs(specs, base_dir=p.parent)
