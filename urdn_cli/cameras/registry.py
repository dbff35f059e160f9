"""Model registry: canonical name -> model class, and alias resolution."""

from __future__ import annotations

from .brown_conrady import BrownConrady
from .double_sphere import DoubleSphere
from .eucm import EUCM
from .kannala_brandt import KannalaBrandt
from .mei import Mei
from .model import CameraModel
from .polynomial import Polynomial
from .rectilinear import Rectilinear
from .stereographic import Stereographic
from .ucm import UCM

#: canonical name -> model class (``.params`` the parameter order, ``.aliases`` accepted names)
MODELS: dict[str, type[CameraModel]] = {
    m.name: m
    for m in (Rectilinear, Stereographic, BrownConrady, KannalaBrandt, Polynomial, UCM, EUCM, DoubleSphere, Mei)
}

_ALIASES: dict[str, str] = {}
for _m in MODELS.values():
    _ALIASES[_m.name] = _m.name
    for _a in _m.aliases:
        _ALIASES[_a] = _m.name


def known_names() -> str:
    """Every model with its accepted aliases: ``rectilinear (pinhole, pinhole_none), ...``."""
    return ", ".join(f"{n} ({', '.join(m.aliases)})" if m.aliases else n for n, m in MODELS.items())


def canonical(name: str) -> str:
    """Canonical model name for a name or alias (case-insensitive; ``-`` as ``_``, so Kalibr's
    ``pinhole-equi`` is an alias); ValueError if unknown, with the closest name and every alias."""
    key = str(name).strip().lower().replace("-", "_")
    if key not in _ALIASES:
        from ..errors import did_you_mean

        hint = did_you_mean(key, _ALIASES)
        raise ValueError(f"unknown camera model {name!r}{hint}; known: {known_names()}")
    return _ALIASES[key]


def get(name: str) -> type[CameraModel]:
    """The model class for a name or alias."""
    return MODELS[canonical(name)]
