"""ORB-SLAM3 settings YAML, ``Examples/*/*.yaml``. Read only.

``Camera.type``:

- ``PinHole``, OpenCV's ``fx fy cx cy k1 k2 p1 p2 [k3]``, reads as ``brown_conrady``;
- ``KannalaBrandt8``, ``fx fy cx cy k1 k2 k3 k4``, reads as ``kannala_brandt``;
- ``Rectified``, ``fx fy cx cy``, reads as ``rectilinear``.

There are two key styles. The older ``Camera.fx`` holds no image size. ORB-SLAM2 and ORB-SLAM3 before
``File.version: "1.0"`` use it. The newer has ``Camera1.fx`` and ``Camera2.fx``, with ``Camera.width``
and ``Camera.height``. ``--camera 1`` or ``2`` picks the camera of a stereo file; 1 by default. A file
with no size needs ``--size WxH``. ORB-SLAM's pixel origin is OpenCV's, as urdn's.
"""

from __future__ import annotations

from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from . import _yaml

WANTS = "Camera.type with Camera.fx or Camera1.fx"
SUFFIXES = ()
HOLDS = ("rectilinear", "brown_conrady", "kannala_brandt")
TAKES_SIZE = True
_TYPES = {"pinhole": "PinHole", "kannalabrandt8": "KannalaBrandt8", "rectified": "Rectified"}


def looks_like(doc) -> bool:
    data = doc.mapping()
    return isinstance(data, dict) and "Camera.type" in data and any(
        k in data for k in ("Camera.fx", "Camera1.fx"))


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False,
         size: tuple[int, int] | None = None) -> Camera:
    data = _yaml.load_mapping(text, path, "an ORB-SLAM3 settings")
    ct = V.key(data, "Camera.type", path)
    if not isinstance(ct, str) or ct.strip().lower() not in _TYPES:
        raise UserError(f"Camera.type {ct!r} is not supported (expected {', '.join(_TYPES.values())})", path)
    ct = _TYPES[ct.strip().lower()]
    new_style = "Camera1.fx" in data
    cid = "1" if camera is None else str(camera).strip().removeprefix("Camera").removeprefix("cam")
    if cid not in ("1", "2") or (cid == "2" and "Camera2.fx" not in data):
        have = "1, 2" if "Camera2.fx" in data else "1"
        raise UserError(f"no camera {camera!r} (the file has camera {have})", path)
    pre = f"Camera{cid}." if new_style else "Camera."

    def num(k: str) -> float:
        return V.number(V.key(data, pre + k, path), pre + k, path)

    f = {k: num(k) for k in ("fx", "fy", "cx", "cy")}
    if ct == "KannalaBrandt8":
        model, params = "kannala_brandt", {**f, **{k: num(k) for k in ("k1", "k2", "k3", "k4")}}
    elif ct == "PinHole":
        d = {k: num(k) for k in ("k1", "k2", "p1", "p2")}
        d["k3"] = num("k3") if pre + "k3" in data else 0.0
        model, params = "brown_conrady", {**f, **d}
    else:
        model, params = "rectilinear", f
    if "Camera.width" in data or "Camera.height" in data:
        w = V.size(V.key(data, "Camera.width", path), "Camera.width", path)
        h = V.size(V.key(data, "Camera.height", path), "Camera.height", path)
        if size is not None and tuple(size) != (w, h):
            raise UserError(f"--size {size[0]}x{size[1]} differs from the file's Camera.width/height {w}x{h}", path)
    elif size is not None:
        w, h = size
    else:
        raise UserError("ORB-SLAM3 settings of this style hold no image size (no Camera.width / "
                        "Camera.height): give it with --size WxH", path)
    try:
        return Camera(model, params, w, h, name=f"camera{cid}",
                      source={"file": str(path), "format": "orbslam", "camera": cid})
    except ValueError as e:
        raise UserError(str(e), path) from None
