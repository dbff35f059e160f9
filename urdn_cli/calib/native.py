"""The native ``urdn-camera/1`` YAML of docs/design.md, File formats: every model, full float precision."""

from __future__ import annotations

from pathlib import Path

from ..cameras import MODELS, Camera
from ..errors import UserError
from . import _values as V
from . import _yaml


def looks_like(doc) -> bool:
    data = doc.mapping()
    return isinstance(data, dict) and (
        str(data.get("format", "")).startswith("urdn-camera") or ("model" in data and "params" in data)
    )


WANTS = "format: urdn-camera/1, or model and params"
SUFFIXES = ("*.yaml", "*.yml")


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    data = _yaml.safe_load(text, path)
    if isinstance(data, dict):
        params = data.get("params")
        if isinstance(params, dict):
            for k, v in params.items():
                if isinstance(v, (list, dict)):
                    raise UserError(f"params.{k}: expected one number, got {type(v).__name__}", path)
                V.number(v, f"params.{k}", path)  # strict: no booleans, no quoted strings
        for k in ("width", "height"):
            if k in data:
                V.size(data[k], k, path)
    try:
        cam = Camera.from_dict(data)
    except (ValueError, TypeError) as e:
        raise UserError(f"not a valid urdn-camera/1 calibration: {e}", path) from None
    if camera is not None and str(camera) != cam.name:
        raise UserError(f"no camera {camera!r} (the file holds camera {cam.name!r})", path)
    return cam


#: the models this format can hold
HOLDS = tuple(MODELS)


def write(camera: Camera) -> str:
    return camera.to_yaml()
