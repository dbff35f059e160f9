"""``check``: verify a table file against its embedded calibration, or one the caller gives.

Each check is independent and reported by name:

- ``sha256``: the embedded calibration text hashes to ``calibration_sha256``;
- ``model``: the ``model`` attribute is the calibration's model;
- ``calibration``, only with a calibration given: it is the embedded one. That is, the same geometry
  after the file's crop and resize;
- ``scale_s/size``, per scale s: the group's size attribute;
- ``scale_s/norms``: every stored ray is finite, and valid rays have unit norm within ``NORM_TOL``;
- ``scale_s/roundtrip``: every valid stored ray, projected back in float64, lands within
  ``ROUNDTRIP_PX`` of its pixel centre. The stored ``roundtrip_max_px`` says what was measured;
- ``scale_s/recompute``: a fresh solve from the calibration gives the same valid mask, and rays
  within ``RAY_TOL``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cameras import Camera
from .bake import solve_scale
from .store import from_raw, read, sha_ok
from .table import Lut, LutMismatch, ScaleInfo, training_camera

#: largest allowed distance (px) between a valid pixel centre and its stored ray's projection
ROUNDTRIP_PX = 1e-4
#: largest allowed | |ray| - 1 | of a valid stored ray (float32 storage rounds at ~1e-7)
NORM_TOL = 1e-6
#: largest allowed difference per component between stored and freshly solved rays
RAY_TOL = 1e-6


@dataclass
class Check:
    name: str
    ok: bool
    detail: str

    def to_dict(self) -> dict:
        return {"name": self.name, "ok": self.ok, "detail": self.detail}


@dataclass
class CheckReport:
    """Every check's outcome; ``ok`` when all passed."""

    path: Path
    checks: list[Check] = field(default_factory=list)
    scales: list[ScaleInfo] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def add(self, name: str, ok: bool, detail: str) -> None:
        self.checks.append(Check(name, bool(ok), detail))

    def to_dict(self) -> dict:
        return {"path": str(self.path), "ok": self.ok, "checks": [c.to_dict() for c in self.checks],
                "scales": [s.to_dict() for s in self.scales]}


def stored_roundtrip(cam: Camera, rays: np.ndarray, valid: np.ndarray) -> tuple[float, int]:
    """The max px distance, and the number of valid pixels whose ray projects outside the domain.

    They are of ``cam``'s stored float32 rays ``(H, W, 3)`` and their mask ``(H, W)``.
    """
    import torch

    with torch.no_grad():
        r = torch.from_numpy(np.ascontiguousarray(rays)).to(torch.float64)
        uv, ok = cam.project(r)
        v, u = torch.meshgrid(torch.arange(cam.height, dtype=torch.float64),
                              torch.arange(cam.width, dtype=torch.float64), indexing="ij")
        err = torch.linalg.vector_norm(uv - torch.stack([u, v], -1), dim=-1)
        m = torch.from_numpy(np.ascontiguousarray(valid))
        outside = int((m & ~ok).sum())
        sel = err[m & ok]
        return (float(sel.max()) if sel.numel() else 0.0), outside


def check(path: str | Path, calibration: Camera | None = None) -> CheckReport:
    """Verify the table at ``path``, as the module docstring says. UserError for an unreadable file."""
    raw = read(path)
    rep = CheckReport(Path(path))
    good = sha_ok(raw)
    rep.add("sha256", good, "embedded calibration matches calibration_sha256" if good
            else "embedded calibration does not hash to calibration_sha256: the file was modified")
    embedded = raw.calibration()
    rep.add("model", raw.attrs["model"] == embedded.model,
            f"model attribute {raw.attrs['model']!r}, calibration {embedded.model!r}")
    lut = from_raw(raw, verify_sha=False)
    train = lut.camera
    if calibration is not None:
        native = (calibration.width, calibration.height) == (embedded.width, embedded.height)
        crop = raw.crop if native else None
        try:
            lut.check_matches(expect=calibration, crop=crop)
            rep.add("calibration", True, "the given calibration is the embedded one")
        except LutMismatch as e:
            rep.add("calibration", False, str(e).removeprefix(f"{raw.path}: "))
        try:  # recompute from the calibration given
            train = training_camera(calibration, raw.size, crop)
        except ValueError as e:
            rep.add("calibration", False, f"the given calibration does not fit the table: {e}")
    for s in range(lut.num_scales):
        cam = train if s == 0 else train.scaled(*lut.scale_size(s))
        _check_scale(rep, s, lut, cam, raw.scale_attrs[s])
        rep.scales.append(lut.info(s))
    return rep


def _check_scale(rep: CheckReport, s: int, lut: Lut, cam: Camera, attrs: dict) -> None:
    name = f"scale_{s}"
    want = list(lut.scale_size(s))
    rep.add(f"{name}/size", attrs["size"] == want, f"size attribute {attrs['size']}, expected {want}")
    rays, valid = lut.rays(s), lut.valid(s)
    finite = bool(np.isfinite(rays).all())
    norms = np.linalg.norm(rays[valid].astype(np.float64), axis=-1)
    dev = float(np.abs(norms - 1.0).max()) if norms.size else 0.0
    rep.add(f"{name}/norms", finite and dev <= NORM_TOL,
            ("" if finite else "non-finite rays stored; ") + f"max | |ray| - 1 | = {dev:.2e} (limit {NORM_TOL:g})")
    rt, outside = stored_roundtrip(cam, rays, valid)
    stored_rt = attrs["roundtrip_max_px"]
    agree = bool(np.isfinite(stored_rt)) and abs(stored_rt - rt) <= 1e-6
    ok = rt <= ROUNDTRIP_PX and outside == 0 and agree
    detail = f"max {rt:.2e} px (limit {ROUNDTRIP_PX:g}), stored attribute {stored_rt:.2e}"
    if outside:
        detail += f", {outside} valid rays project outside the domain"
    rep.add(f"{name}/roundtrip", ok, detail)
    fresh_rays, fresh_valid, _ = solve_scale(cam)
    mask_diff = int((fresh_valid != valid).sum())
    both = fresh_valid & valid
    ray_diff = float(np.abs(fresh_rays[both] - rays[both]).max()) if both.any() else 0.0
    rep.add(f"{name}/recompute", mask_diff == 0 and ray_diff <= RAY_TOL,
            f"{mask_diff} valid-mask differences, max ray difference {ray_diff:.2e} (limit {RAY_TOL:g})")
