"""The conversion plot's data: radial profiles and the residual map, checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from urdn_cli.calib.fit import convert, residuals
from urdn_cli.calib.plot import max_incidence, plot_conversion, radial_profile, residual_map
from urdn_cli.cameras import create

from .fixtures import WOODSCAPE_FV_PARAMS

FV = create("polynomial", 1280, 966, name="FV", **WOODSCAPE_FV_PARAMS)


def test_radial_profile_is_r_of_theta_in_pixels():
    th = np.array([0.0, 0.3, 1.0, 1.9])
    want = 339.749 * th - 31.988 * th**2 + 48.275 * th**3 - 7.201 * th**4
    np.testing.assert_allclose(radial_profile(FV, th), want, atol=1e-9)
    pin = create("rectilinear", 640, 480, fx=300.0, fy=300.0, cx=319.5, cy=239.5)
    r = radial_profile(pin, np.array([0.5, math.radians(95)]))
    assert r[0] == pytest.approx(300 * math.tan(0.5)) and np.isnan(r[1])  # past 90°: not representable


def test_max_incidence_of_the_fv_lens():
    # the corner (0, 965) is the farthest from the principal point (643.442, 479.407): its ρ gives θ
    rho = math.hypot(643.442, 965 - 479.407)
    th = max_incidence(FV)
    assert 339.749 * th - 31.988 * th**2 + 48.275 * th**3 - 7.201 * th**4 == pytest.approx(rho, abs=1e-6)
    assert 110 < math.degrees(th) < 115


def test_residual_map_matches_the_fit_residuals(tmp_path):
    res = convert(FV, "rectilinear", nx=12)
    m = residual_map(FV, res.camera, step=40)
    assert m.shape == (math.ceil(966 / 40), math.ceil(1280 / 40))
    uv = FV.pixel_grid()[::40, ::40]
    rays, _ = FV.unproject(uv.reshape(-1, 2))
    np.testing.assert_allclose(m.ravel(), residuals(res.camera, rays, uv.reshape(-1, 2)), equal_nan=True)
    assert np.isnan(m[0, 0]) and np.isfinite(m[m.shape[0] // 2, m.shape[1] // 2])  # corner is past 90°
    png = plot_conversion(FV, res.camera, tmp_path / "p.png", res.report())
    assert png.stat().st_size > 10_000 and not list(tmp_path.glob(".p.png*"))
