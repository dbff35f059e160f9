"""Property tests (hypothesis): random lenses of each iterative family round-trip."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from urdn_cli.cameras import create


@settings(max_examples=25, deadline=None)
@given(k1=st.floats(-0.05, 0.05), k2=st.floats(-0.01, 0.01), k3=st.floats(-0.002, 0.002),
       k4=st.floats(-0.0005, 0.0005), seed=st.integers(0, 1000))
def test_random_kannala_brandt_roundtrips(k1, k2, k3, k4, seed):
    cam = create("kannala_brandt", 1000, 1000, fx=300, fy=301, cx=500, cy=499, k1=k1, k2=k2, k3=k3, k4=k4)
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, cam.max_theta - 1e-3, 200)
    phi = rng.uniform(0, 2 * math.pi, 200)
    X = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    uv, valid = cam.project(X)
    assert valid.all()
    back, bvalid = cam.unproject(uv)
    assert bvalid.all()
    assert np.abs(cam.project(back)[0] - uv).max() <= 1e-9


@settings(max_examples=25, deadline=None)
@given(k1=st.floats(-0.5, 0.1), k2=st.floats(-0.1, 0.3), p1=st.floats(-2e-3, 2e-3),
       p2=st.floats(-2e-3, 2e-3), k3=st.floats(-0.1, 0.05))
def test_random_brown_conrady_pixels_roundtrip(k1, k2, p1, p2, k3):
    cam = create("brown_conrady", 320, 240, fx=300, fy=300, cx=160, cy=120, k1=k1, k2=k2, p1=p1, p2=p2, k3=k3)
    grid = cam.pixel_grid()[::11, ::11]
    rays, valid = cam.unproject(grid)
    uv, pvalid = cam.project(rays)
    assert pvalid[valid].all()
    if valid.any():
        assert np.abs(uv - grid)[valid].max() <= 1e-9
