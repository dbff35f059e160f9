"""The native ``urdn-camera/1`` YAML (DESIGN.md): every model, full float precision."""

from __future__ import annotations

from pathlib import Path

from ..cameras import MODELS, Camera
from ..errors import UserError


def looks_like(data: object) -> bool:
    return isinstance(data, dict) and (
        str(data.get("format", "")).startswith("urdn-camera") or ("model" in data and "params" in data)
    )


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise UserError(f"not valid YAML: {str(e).splitlines()[0]}", path) from None
    if isinstance(data, dict):
        for k, v in (data.get("params") or {}).items() if isinstance(data.get("params"), dict) else ():
            if isinstance(v, (list, dict)):
                raise UserError(f"params.{k}: expected one number, got {type(v).__name__}", path)
    try:
        cam = Camera.from_dict(data)
    except (ValueError, TypeError) as e:
        raise UserError(f"not a valid urdn-camera/1 calibration: {e}", path) from None
    if camera is not None and str(camera) != cam.name:
        raise UserError(f"no camera {camera!r} (the file holds camera {cam.name!r})", path)
    return cam


#: the models this format can hold (values may restrict further: see ``can_hold``)
HOLDS = tuple(MODELS)


def can_hold(camera: Camera) -> str | None:
    return None


def write(camera: Camera) -> str:
    return camera.to_yaml()
