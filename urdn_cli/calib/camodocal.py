"""CamOdoCal camera YAML, as VINS-Mono, VINS-Fusion and LVI-SAM ship it in ``config/*/cam0_*.yaml``.

``%YAML:1.0``, ``model_type``, ``camera_name``, ``image_width``, ``image_height``, and per model:

- ``MEI``: ``mirror_parameters.xi``; ``distortion_parameters`` k1 k2 p1 p2; ``projection_parameters``
  gamma1 gamma2 u0 v0. It reads as ``mei`` with fx = gamma1, fy = gamma2, cx = u0, cy = v0.
  KITTI-360's fisheyes use it;
- ``KANNALA_BRANDT``: ``projection_parameters`` k2 k3 k4 k5 mu mv u0 v0. It reads as
  ``kannala_brandt``: ``θ_d = θ + k2θ³ + k3θ⁵ + k4θ⁷ + k5θ⁹``. urdn's k1..k4 are CamOdoCal's k2..k5,
  fx = mu and fy = mv;
- ``PINHOLE``: ``distortion_parameters`` k1 k2 p1 p2; ``projection_parameters`` fx fy cx cy. It reads
  as ``brown_conrady`` with k3 = 0.

CamOdoCal's pixel origin is OpenCV's, as urdn's. It is written back in the same layout.
"""

from __future__ import annotations

from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from . import _yaml

WANTS = "model_type (MEI, KANNALA_BRANDT or PINHOLE) and projection_parameters"
SUFFIXES = ()
HOLDS = ("brown_conrady", "kannala_brandt", "mei")
_TYPES = ("MEI", "KANNALA_BRANDT", "PINHOLE")


def looks_like(doc) -> bool:
    data = doc.mapping()
    return isinstance(data, dict) and "model_type" in data and "projection_parameters" in data


def restrict(camera: Camera) -> str | None:
    if camera.model == "brown_conrady" and camera.params["k3"] != 0:
        return "CamOdoCal's PINHOLE has no k3 (this camera's k3 is not zero)"
    return None


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    data = _yaml.load_mapping(text, path, "a CamOdoCal camera")
    mt = V.key(data, "model_type", path)
    if not isinstance(mt, str) or mt.strip().upper() not in _TYPES:
        raise UserError(f"model_type {mt!r} is not supported (expected {', '.join(_TYPES)})", path)
    mt = mt.strip().upper()
    name = data.get("camera_name")
    name = name if isinstance(name, str) and name else "camera"
    if camera is not None and str(camera) != name:
        raise UserError(f"no camera {camera!r} (the file holds camera {name!r})", path)
    w = V.size(V.key(data, "image_width", path), "image_width", path)
    h = V.size(V.key(data, "image_height", path), "image_height", path)

    def block(key: str, names: tuple[str, ...]) -> dict[str, float]:
        b = V.key(data, key, path)
        return {n: V.number(V.key(b, n, path, key), f"{key}.{n}", path) for n in names}

    pp = "projection_parameters"
    if mt == "MEI":
        xi = block("mirror_parameters", ("xi",))["xi"]
        d = block("distortion_parameters", ("k1", "k2", "p1", "p2"))
        q = block(pp, ("gamma1", "gamma2", "u0", "v0"))
        model, params = "mei", {"fx": q["gamma1"], "fy": q["gamma2"], "cx": q["u0"], "cy": q["v0"], "xi": xi, **d}
    elif mt == "KANNALA_BRANDT":
        q = block(pp, ("k2", "k3", "k4", "k5", "mu", "mv", "u0", "v0"))
        model, params = "kannala_brandt", {"fx": q["mu"], "fy": q["mv"], "cx": q["u0"], "cy": q["v0"],
                                           "k1": q["k2"], "k2": q["k3"], "k3": q["k4"], "k4": q["k5"]}
    else:
        d = block("distortion_parameters", ("k1", "k2", "p1", "p2"))
        q = block(pp, ("fx", "fy", "cx", "cy"))
        model, params = "brown_conrady", {**q, **d, "k3": 0.0}
    try:
        return Camera(model, params, w, h, name=name,
                      source={"file": str(path), "format": "camodocal", "camera": name})
    except ValueError as e:
        raise UserError(str(e), path) from None


def write(camera: Camera) -> str:
    p = camera.params

    def num(v: float) -> str:
        return repr(float(v))

    head = (f"%YAML:1.0\n---\nmodel_type: {{}}\ncamera_name: {camera.name}\nimage_width: {camera.width}\n"
            f"image_height: {camera.height}\n")
    if camera.model == "mei":
        d = [p.get(k, 0.0) for k in ("k1", "k2", "p1", "p2")]
        return (head.format("MEI") + f"mirror_parameters:\n   xi: {num(p['xi'])}\n"
                "distortion_parameters:\n" + "".join(f"   {k}: {num(v)}\n" for k, v in zip(("k1", "k2", "p1", "p2"),
                                                                                           d, strict=True))
                + f"projection_parameters:\n   gamma1: {num(p['fx'])}\n   gamma2: {num(p['fy'])}\n"
                f"   u0: {num(p['cx'])}\n   v0: {num(p['cy'])}\n")
    if camera.model == "kannala_brandt":
        return (head.format("KANNALA_BRANDT") + "projection_parameters:\n"
                + "".join(f"   k{i + 2}: {num(p[f'k{i + 1}'])}\n" for i in range(4))
                + f"   mu: {num(p['fx'])}\n   mv: {num(p['fy'])}\n   u0: {num(p['cx'])}\n   v0: {num(p['cy'])}\n")
    d = [p.get(k, 0.0) for k in ("k1", "k2", "p1", "p2")]
    return (head.format("PINHOLE") + "distortion_parameters:\n"
            + "".join(f"   {k}: {num(v)}\n" for k, v in zip(("k1", "k2", "p1", "p2"), d, strict=True))
            + "projection_parameters:\n" + "".join(f"   {k}: {num(p[k])}\n" for k in ("fx", "fy", "cx", "cy")))
