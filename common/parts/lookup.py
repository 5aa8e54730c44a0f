"""The model a viewer draws for a model id: from the spec a request carried (a user's part, wherever its
catalogue was) or else from the default catalogue (``$BINPICK_CATALOGUE``, else ``./parts``, plus the
built-in primitives); None when neither knows it. Cached, so a mesh file is read once a process."""

from __future__ import annotations

import json
from functools import lru_cache

from common.errors import BinpickError
from common.parts.catalogue import load_catalogue
from common.parts.model import ObjectModel
from common.parts.spec import model_from_spec

__all__ = ["PARTS_METADATA", "catalogue_specs", "part_model", "recording_parts"]

PARTS_METADATA = "binpick.parts"
"""The MCAP metadata record holding ``{model_id: spec JSON}`` of the catalogue a session ran with."""


@lru_cache(maxsize=1)
def _catalogue():
    return load_catalogue()


@lru_cache(maxsize=64)
def _model(model_id: str, spec_json: str) -> ObjectModel | None:
    try:
        return model_from_spec(json.loads(spec_json), model_id) if spec_json else _catalogue().get(model_id)
    except BinpickError:
        return None


def part_model(model_id: str, spec: dict | None = None) -> ObjectModel | None:
    """The part ``model_id`` built from ``spec`` if given, else the default catalogue's; None if unknown."""
    return _model(model_id, json.dumps(spec, sort_keys=True) if spec else "")


def catalogue_specs(catalogue: str | None) -> dict[str, dict]:
    """``{model_id: spec}`` (files absolute) of the catalogue at ``catalogue``; {} for None (the built-in
    primitives, which every viewer knows)."""
    if catalogue is None:
        return {}
    cat = load_catalogue(catalogue)
    return {mid: cat.spec(mid) for mid in cat.ids}


def recording_parts(metadata: dict[str, dict[str, str]]) -> dict[str, dict]:
    """The part specs a recording's metadata holds (``PARTS_METADATA``; {} if none or unreadable)."""
    out = {}
    for mid, text in metadata.get(PARTS_METADATA, {}).items():
        try:
            spec = json.loads(text)
        except json.JSONDecodeError:
            continue
        if isinstance(spec, dict):
            out[mid] = spec
    return out
