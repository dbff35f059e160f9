"""Baking: round trip, validity, scale geometry, crop, against independent references."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from urdn_cli import lut
from urdn_cli.cameras import create

from .fixtures import KITTI_02, WOODSCAPE_FV, folding_kb, kitti02, woodscape_fv


@pytest.fixture(scope="module")
def kitti_table():
    return lut.bake(kitti02(), (1392, 512), scales=4)


@pytest.fixture(scope="module")
def fv_table():
    # 966 = 2·483: at 1280x966 only 2 scales divide evenly
    return lut.bake(woodscape_fv(), (1280, 966), scales=2)


def test_kitti02_valid_on_every_pixel_and_shapes(kitti_table):
    assert kitti_table.size == (1392, 512)
    assert kitti_table.num_scales == 4
    for s, (w, h) in enumerate([(1392, 512), (696, 256), (348, 128), (174, 64)]):
        rays, valid = kitti_table.rays(s), kitti_table.valid(s)
        assert rays.dtype == np.float32 and rays.shape == (h, w, 3)
        assert valid.dtype == np.bool_ and valid.shape == (h, w)
        assert valid.all(), f"scale {s}: {np.count_nonzero(~valid)} invalid pixels"
    with pytest.raises(IndexError):
        kitti_table.rays(4)


def test_kitti02_roundtrip_through_opencv(kitti_table):
    """Project the stored float32 rays with cv2.projectPoints (an independent implementation of the
    same Brown-Conrady model): every pixel centre comes back within 1e-4 px, at every scale."""
    for s in range(kitti_table.num_scales):
        cam = kitti_table.scale_camera(s)
        p = cam.params
        K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1.0]])
        D = np.array([p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]])
        rays = kitti_table.rays(s).astype(np.float64)
        uv, _ = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
        err = np.linalg.norm(uv.reshape(rays.shape[:2] + (2,)) - cam.pixel_grid(), axis=-1)
        assert err.max() < 1e-4, f"scale {s}: {err.max():.3e} px"
        assert kitti_table.roundtrip_list[s] == pytest.approx(err.max(), abs=1e-7)
        assert np.abs(np.linalg.norm(rays, axis=-1) - 1).max() < 1e-6


def test_kitti02_scale_camera_is_design_resize_rule(kitti_table):
    """Scale 1 pixel (i, j) sees what scale 0 sees at u = 2i + 0.5, v = 2j + 0.5 (the resize rule of
    docs/design.md, Conventions), and K scales as fx/2, (cx + 0.5)/2 − 0.5 (checked by hand)."""
    c1 = kitti_table.scale_camera(1)
    assert c1.params["fx"] == pytest.approx(KITTI_02["fx"] / 2)
    assert c1.params["cx"] == pytest.approx((KITTI_02["cx"] + 0.5) / 2 - 0.5)
    assert c1.params["k1"] == KITTI_02["k1"]
    rng = np.random.default_rng(1)
    i, j = rng.integers(0, 696, 200), rng.integers(0, 256, 200)
    full = np.stack([2 * i + 0.5, 2 * j + 0.5], -1).astype(np.float64)
    want, ok = kitti02().unproject(full)
    assert ok.all()
    got = kitti_table.rays(1)[j, i]
    assert np.abs(got - want).max() < 1e-6


def test_woodscape_fv_rays_past_90_degrees_at_the_periphery(fv_table):
    cam = woodscape_fv()
    rays, valid = fv_table.rays(0), fv_table.valid(0)
    assert valid.all()  # ρ(θ) still grows at the image corners (fold beyond 113°)
    theta = np.degrees(np.arccos(np.clip(rays[..., 2].astype(np.float64), -1, 1)))
    assert theta.max() > 110.0
    # the corners and the left/right edge centres see behind the camera plane
    for v, u in [(0, 0), (0, 1279), (965, 0), (965, 1279), (483, 0), (483, 1279)]:
        assert theta[v, u] > 90.0, (u, v, theta[v, u])
    # near the principal point it is almost the optical axis
    assert theta[479, 643] < 0.2  # (cx, cy) = (643.442, 479.407)
    # fraction of the image past 90°: a substantial periphery
    assert 0.05 < float((theta > 90).mean()) < 0.6
    info = fv_table.info(0)
    assert info.max_incidence_deg == pytest.approx(theta.max(), abs=1e-9)
    assert cam.max_theta > math.radians(info.max_incidence_deg)


def test_woodscape_fv_matches_polynomial_roots_and_closed_form_forward(fv_table):
    """θ of the stored ray equals the smallest positive real root of k4θ⁴+k3θ³+k2θ²+k1θ−ρ (np.roots)
    and the closed-form forward map puts the ray back on its pixel centre within 1e-4 px."""
    p = WOODSCAPE_FV
    rays = fv_table.rays(0).astype(np.float64)
    rng = np.random.default_rng(2)
    vs, us = rng.integers(0, 966, 300), rng.integers(0, 1280, 300)
    for v, u in zip(vs, us, strict=True):
        rho = math.hypot(u - p["cx"], (v - p["cy"]) / p["aspect_ratio"])
        roots = np.roots([p["k4"], p["k3"], p["k2"], p["k1"], -rho])
        real = roots[(np.abs(roots.imag) < 1e-9) & (roots.real >= 0)].real
        theta = real.min()
        x, y, z = rays[v, u]
        assert math.atan2(math.hypot(x, y), z) == pytest.approx(theta, abs=2e-7)
    # closed-form forward, all pixels, float64 numpy
    x, y, z = rays[..., 0], rays[..., 1], rays[..., 2]
    th = np.arctan2(np.hypot(x, y), z)
    rho = th * (p["k1"] + th * (p["k2"] + th * (p["k3"] + th * p["k4"])))
    phi = np.arctan2(y, x)
    u = p["cx"] + rho * np.cos(phi)
    v = p["cy"] + p["aspect_ratio"] * rho * np.sin(phi)
    grid = woodscape_fv().pixel_grid()
    err = np.hypot(u - grid[..., 0], v - grid[..., 1])
    assert err.max() < 1e-4
    assert fv_table.roundtrip_list[0] < 1e-4 and fv_table.roundtrip_list[1] < 1e-4


def test_valid_mask_covers_every_pixel_the_model_can_unproject():
    """A lens whose r(θ) folds inside the image: valid exactly where r < r* (closed form), equal to
    the model's own unproject mask, and invalid pixels hold a finite placeholder."""
    cam = folding_kb()
    table = lut.bake(cam, (320, 240), scales=2)
    theta_star = 1 / math.sqrt(0.3)
    r_star = theta_star * (1 - 0.1 * theta_star**2)
    assert r_star == pytest.approx(2 * theta_star / 3)
    for s in range(2):
        c = table.scale_camera(s)
        g = c.pixel_grid()
        r = np.hypot((g[..., 0] - c.params["cx"]) / c.params["fx"], (g[..., 1] - c.params["cy"]) / c.params["fy"])
        valid = table.valid(s)
        _, model_valid = c.unproject(g)
        np.testing.assert_array_equal(valid, model_valid)
        clear = np.abs(r - r_star) > 1e-6
        np.testing.assert_array_equal(valid[clear], (r < r_star)[clear])
        assert 0.3 < valid.mean() < 0.95
        assert np.isfinite(table.rays(s)).all()
        placeholder = table.rays(s)[~valid]
        assert (placeholder == np.array([0, 0, 1], np.float32)).all()
        assert table.roundtrip_list[s] < 1e-4
    assert table.info(0).max_incidence_deg < math.degrees(theta_star)
    assert table.info(0).max_incidence_deg > 100.0


def test_crop_then_resize():
    """--crop X,Y,W,H in native pixels, then resize: pixel (u, v) of the table sees the native pixel
    x0 + (u + 0.5)·w/W − 0.5 (hand-derived from the resize rule of docs/design.md, Conventions)."""
    native = kitti02()
    crop = (96, 32, 1200, 448)
    table = lut.bake(native, (600, 224), scales=2, crop=crop)
    assert table.crop == crop
    assert table.calibration == native
    assert table.camera == native.cropped(*crop).scaled(600, 224)
    rng = np.random.default_rng(3)
    u, v = rng.integers(0, 600, 100), rng.integers(0, 224, 100)
    nat = np.stack([96 + (u + 0.5) * 2 - 0.5, 32 + (v + 0.5) * 2 - 0.5], -1)
    want, ok = native.unproject(nat)
    assert ok.all()
    assert np.abs(table.rays(0)[v, u] - want).max() < 1e-6
    with pytest.raises(ValueError, match="does not fit"):
        lut.bake(native, (600, 224), scales=2, crop=(800, 0, 1200, 448))


def test_closed_form_models_bake_too():
    cam = create("double_sphere", width=64, height=40, fx=20.0, fy=20.0, cx=31.5, cy=19.5, xi=-0.2, alpha=0.6)
    table = lut.bake(cam, (64, 40), scales=3)
    assert table.valid(0).all() and table.roundtrip_list[0] < 1e-4
    assert [table.rays(s).shape for s in range(3)] == [(40, 64, 3), (20, 32, 3), (10, 16, 3)]


@pytest.mark.parametrize(
    "size, scales, ok",
    [((608, 224), 4, True), ((1392, 512), 4, True), ((1280, 966), 2, True), ((1280, 966), 3, False),
     ((610, 224), 4, False), ((7, 5), 1, True)],
)
def test_divisibility_rule(size, scales, ok):
    problem = lut.divisibility_problem(size, scales)
    assert (problem is None) == ok
    if not ok:
        with pytest.raises(ValueError, match="not divisible"):
            lut.bake(create("rectilinear", width=size[0], height=size[1], fx=10, fy=10, cx=1, cy=1),
                     size, scales)


def test_nearest_divisible_sizes_named():
    assert lut.nearest_divisible_sizes((610, 224), 4) == [(608, 224), (616, 224)]
    assert lut.nearest_divisible_sizes((1280, 966), 4) == [(1280, 968), (1280, 960)]
    assert lut.nearest_divisible_sizes((1283, 961), 3) == [(1284, 960), (1280, 960), (1284, 964), (1280, 964)]
    msg = lut.divisibility_problem((610, 224), 4)
    assert "608x224" in msg and "616x224" in msg and "by 8" in msg
    assert lut.divisibility_problem((608, 224), 0) is not None


def _folding_brown_conrady():
    """Barrel strong enough that the radial fold (normalised radius 0.57) lies inside the image:
    about 13 % of the pixels are valid, the rest past the fold."""
    return create("brown_conrady", 320, 240, fx=100.0, fy=100.0, cx=159.5, cy=119.5,
                  k1=-0.45, k2=0.0, p1=0.001, p2=0.0, k3=0.0)


@pytest.mark.parametrize("case", ["kitti_96x32", "kitti_696x256", "folding_320x240"])
def test_coarse_to_fine_equals_solving_every_scale_on_its_own(case):
    """Each finer scale starts from the upsampled coarser table; the result is the table a fresh
    full solve of that scale gives: same masks (also ``unproject``'s, past a fold inside the
    image), rays within 1e-6 (float32 storage), also for tiny coarsest scales with a poor guess."""
    from urdn_cli.lut.bake import solve_scale

    cam, size = {"kitti_96x32": (kitti02(), (96, 32)), "kitti_696x256": (kitti02(), (696, 256)),
                 "folding_320x240": (_folding_brown_conrady(), (320, 240))}[case]
    table = lut.bake(cam, size, scales=4)
    for s in range(4):
        scam = table.camera if s == 0 else table.camera.scaled(*table.scale_size(s))
        rays, valid, rt = solve_scale(scam)
        assert np.array_equal(valid, table.valid(s))
        assert np.array_equal(scam.unproject(scam.pixel_grid())[1], table.valid(s))
        both = valid & table.valid(s)
        assert both.mean() > 0.1
        assert np.abs(rays - table.rays(s))[both].max() <= 1e-6
        assert table.roundtrip_list[s] <= 1e-4 and rt <= 1e-4


def test_upsample_rays_is_bilinear_at_the_finer_pixel_centres():
    """The guess: a linear field in pixel coordinates comes back exactly, border included
    (extrapolated, not clamped), at the pixel centres of docs/design.md (Conventions) u = (u' + 0.5)/2 − 0.5."""
    from urdn_cli.lut.bake import upsample_rays

    v, u = np.mgrid[0:5, 0:7].astype(np.float32)
    coarse = np.stack([0.1 * u - 0.02 * v, 0.03 * u + 0.2 * v, np.full_like(u, 2.0)], -1)
    up = upsample_rays(coarse, 14, 10).numpy()
    V, U = np.mgrid[0:10, 0:14].astype(np.float64)
    uc, vc = (U + 0.5) / 2 - 0.5, (V + 0.5) / 2 - 0.5
    np.testing.assert_allclose(up[..., 0], (0.1 * uc - 0.02 * vc) / 2, atol=1e-6)
    np.testing.assert_allclose(up[..., 1], (0.03 * uc + 0.2 * vc) / 2, atol=1e-6)
    assert (up[..., 2] == 1).all()
    assert upsample_rays(coarse, 15, 10) is None
