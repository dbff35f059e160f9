"""One contract suite for every camera model, parametrized over realistic parameter sets."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from urdn_cli.cameras import MODELS, Camera, create

from .cases import CASES, WIDE_MODELS

IDS = list(CASES)


def make(case: str) -> Camera:
    model, w, h, p = CASES[case]
    return create(model, w, h, **p)


def rays_at(theta: np.ndarray, seed: int = 0) -> np.ndarray:
    """Unit rays at incidence angles ``theta`` (N,) with random azimuths -> (N, 3)."""
    phi = np.random.default_rng(seed).uniform(0, 2 * np.pi, theta.shape)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors, accurate for tiny angles. (..., 3) x2 -> (...)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(-1))


def test_registry_has_the_nine_models_in_design_order():
    assert list(MODELS) == ["rectilinear", "stereographic", "brown_conrady", "kannala_brandt",
                            "polynomial", "ucm", "eucm", "double_sphere", "mei"]
    assert MODELS["brown_conrady"].params == ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    assert MODELS["polynomial"].params == ("k1", "k2", "k3", "k4", "cx", "cy", "aspect_ratio")
    assert MODELS["double_sphere"].params == ("fx", "fy", "cx", "cy", "xi", "alpha")
    assert MODELS["eucm"].params == ("fx", "fy", "cx", "cy", "alpha", "beta")


@pytest.mark.parametrize("alias,name", [("pinhole", "rectilinear"), ("opencv", "brown_conrady"),
                                        ("radtan", "brown_conrady"), ("plumb_bob", "brown_conrady"),
                                        ("opencv_fisheye", "kannala_brandt"), ("kb4", "kannala_brandt"),
                                        ("equidistant", "kannala_brandt"), ("radial_poly", "polynomial"),
                                        ("woodscape", "polynomial"), ("ds", "double_sphere"),
                                        ("omni_radtan", "mei"), ("mei", "mei"), ("omni", "ucm")])
def test_aliases(alias, name):
    cam = create(alias, 10, 10, **{k: 1.0 if k != "aspect_ratio" else 1.0 for k in MODELS[name].params})
    assert cam.model == name


@pytest.mark.parametrize("case", IDS)
def test_ray_roundtrip_over_the_domain(case):
    """unproject(project(X)) == X to 1e-12 rad where the map is well conditioned (θ <= max − 1e-3);
    in the last milliradian before the edge every ray still round-trips in pixels to 1e-9 px."""
    cam = make(case)
    tmax = cam.max_theta
    if cam.model in WIDE_MODELS:
        assert tmax > math.pi / 2, "fisheye models must reach past 90°"
    theta = np.linspace(0.0, tmax - 1e-3, 4001)
    rays = rays_at(theta)
    uv, valid = cam.project(rays)
    assert valid.mean() >= (0.999 if cam.model == "brown_conrady" else 1.0)
    back, bvalid = cam.unproject(uv)
    assert bvalid[valid].all()
    assert angle(back, rays)[valid].max() <= 1e-12
    # within ~1e-7 rad of a fold r(θ) is flat to float64 precision (δr ~ r''·δθ²): not resolvable
    edge = tmax - np.geomspace(1e-3, 1e-6, 200)
    rays = rays_at(edge, seed=1)
    uv, valid = cam.project(rays)
    back, bvalid = cam.unproject(uv)
    ok = valid & bvalid
    assert valid.mean() >= (0.4 if cam.model == "brown_conrady" else 1.0)
    assert bvalid[valid].all()
    # the angular error near a fold is bounded by the pixel error over the (vanishing) slope: check
    # the well-posed direction (pixels) to 1e-9 px and the ray where r'(θ) is not degenerate
    reproj, _ = cam.project(back)
    assert np.abs(reproj - uv)[ok].max() <= 1e-9 * max(1.0, np.abs(uv[ok]).max() / 1e4)


@pytest.mark.parametrize("case", IDS)
def test_pixel_roundtrip_whole_image(case):
    """project(unproject(p)) == p to 1e-9 px for every valid pixel of the image."""
    cam = make(case)
    grid = cam.pixel_grid()[::7, ::7]
    rays, valid = cam.unproject(grid)
    assert np.isfinite(rays).all()
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, atol=1e-14)
    uv, pvalid = cam.project(rays)
    assert pvalid[valid].all()
    assert np.abs(uv - grid)[valid].max() <= 1e-9


@pytest.mark.parametrize("case", IDS)
def test_float32_keeps_dtype_and_is_accurate(case):
    cam = make(case)
    grid = cam.pixel_grid(np.float32)[::9, ::9]
    rays, valid = cam.unproject(grid)
    assert rays.dtype == np.float32 and valid.dtype == np.bool_
    uv, pvalid = cam.project(rays)
    assert uv.dtype == np.float32
    ok = valid & pvalid
    assert ok.mean() > 0.99
    assert np.abs(uv - grid)[ok].max() <= 1e-3


@pytest.mark.parametrize("case", IDS)
@pytest.mark.parametrize("shape", [(), (5,), (2, 3, 4)])
def test_leading_shapes_numpy_and_torch(case, shape):
    cam = make(case)
    rng = np.random.default_rng(3)
    pts = rng.normal(size=shape + (3,))
    pts[..., 2] = np.abs(pts[..., 2]) + 1.0
    uv, valid = cam.project(pts)
    assert isinstance(uv, np.ndarray) and uv.shape == shape + (2,) and valid.shape == shape
    rays, rvalid = cam.unproject(uv)
    assert isinstance(rays, np.ndarray) and rays.shape == shape + (3,) and rvalid.shape == shape
    t = torch.from_numpy(pts)
    tuv, tvalid = cam.project(t)
    assert isinstance(tuv, torch.Tensor) and tuv.dtype == torch.float64 and tvalid.dtype == torch.bool
    np.testing.assert_allclose(tuv.numpy(), uv, rtol=0, atol=1e-12)
    trays, _ = cam.unproject(tuv.float())
    assert trays.dtype == torch.float32 and trays.shape == shape + (3,)


@pytest.mark.parametrize("case", IDS)
def test_gradcheck_project_and_unproject(case):
    cam = make(case)
    spec = cam.spec
    p = cam.param_tensor().clone().requires_grad_(True)
    theta = torch.linspace(0.1, min(cam.max_theta - 0.05, 1.3), 5, dtype=torch.float64)
    phi = torch.linspace(0.3, 5.0, 5, dtype=torch.float64)
    X = torch.stack([torch.sin(theta) * torch.cos(phi), torch.sin(theta) * torch.sin(phi), torch.cos(theta)], -1)
    X = (X * torch.linspace(1.0, 7.0, 5, dtype=torch.float64)[:, None]).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda pp, xx: spec.project(pp, xx)[0], (p, X))
    uv = spec.project(p.detach(), X.detach())[0].clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda pp, q: spec.unproject(pp, q)[0], (p, uv))


@pytest.mark.parametrize("case", IDS)
def test_validity_at_the_domain_edge(case):
    cam = make(case)
    tmax = cam.max_theta
    inside = rays_at(np.full(16, tmax - 1e-6))
    _, valid = cam.project(inside)
    # brown_conrady: max_theta is the radial fold; tangential terms bend the 2-D fold across it
    assert valid.mean() >= (0.25 if cam.model == "brown_conrady" else 1.0)
    if tmax < math.pi - 1e-9:
        outside = rays_at(np.full(16, tmax + 1e-6))
        uv, valid = cam.project(outside)
        assert not valid.any()
        assert np.isfinite(uv).all()
    # the origin and points far outside the domain: finite placeholders, invalid
    bad = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0] if tmax < math.pi - 1e-9 else [0.0, 0.0, 0.0]])
    uv, valid = cam.project(bad)
    assert np.isfinite(uv).all() and not valid.any()
    far = np.array([[1e7, -1e7], [-1e6, 3e6]])
    rays, rvalid = cam.unproject(far)
    assert np.isfinite(rays).all()
    max_radius = getattr(cam.spec, "max_radius", lambda p: 1.0)(cam.param_tensor())
    if math.isfinite(max_radius):  # a bounded image: pixels beyond its rim have no ray
        assert not rvalid.any()
    else:
        assert rvalid.all()


def test_brown_conrady_without_tangential_is_valid_up_to_the_radial_fold():
    model, w, h, p = CASES["brown_conrady_kitti02"]
    cam = create(model, w, h, **{**p, "p1": 0.0, "p2": 0.0})
    _, valid = cam.project(rays_at(np.full(64, cam.max_theta - 1e-6)))
    assert valid.all()
    _, valid = cam.project(rays_at(np.full(64, cam.max_theta + 1e-6)))
    assert not valid.any()


@pytest.mark.parametrize("model", ["rectilinear", "brown_conrady"])
def test_behind_the_camera_is_invalid(model):
    cam = make({"rectilinear": "rectilinear_kitti_rect", "brown_conrady": "brown_conrady_kitti02"}[model])
    uv, valid = cam.project(np.array([[0.1, 0.2, -1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    assert not valid.any() and np.isfinite(uv).all()


@pytest.mark.parametrize(
    "model,params,bad,word",
    [
        ("rectilinear", dict(fx=1.0, fy=1.0, cx=0.0, cy=0.0), dict(fx=math.nan), "fx"),
        ("rectilinear", dict(fx=1.0, fy=1.0, cx=0.0, cy=0.0), dict(cy=math.inf), "cy"),
        ("rectilinear", dict(fx=1.0, fy=1.0, cx=0.0, cy=0.0), dict(fy=0.0), "fy"),
        ("kannala_brandt", dict(fx=1.0, fy=1.0, cx=0.0, cy=0.0, k1=0, k2=0, k3=0, k4=0), dict(fx=-2.0), "fx"),
        ("eucm", dict(fx=1.0, fy=1.0, cx=0.0, cy=0.0, alpha=0.5, beta=1.0), dict(alpha=1.2), "alpha"),
        ("eucm", dict(fx=1.0, fy=1.0, cx=0.0, cy=0.0, alpha=0.5, beta=1.0), dict(beta=0.0), "beta"),
        ("double_sphere", dict(fx=1.0, fy=1.0, cx=0.0, cy=0.0, xi=0.1, alpha=0.5), dict(alpha=-0.1), "alpha"),
        ("polynomial", dict(k1=300, k2=0, k3=0, k4=0, cx=0, cy=0, aspect_ratio=1.0),
         dict(aspect_ratio=0), "aspect_ratio"),
    ],
)
def test_bad_parameters_name_the_parameter_and_model(model, params, bad, word):
    with pytest.raises(ValueError) as e:
        create(model, 10, 10, **{**params, **bad})
    assert word in str(e.value) and model in str(e.value)


def test_missing_and_unknown_parameter_names():
    with pytest.raises(ValueError, match=r"rectilinear.*missing parameter cy"):
        create("rectilinear", 10, 10, fx=1, fy=1, cx=0)
    with pytest.raises(ValueError, match=r"rectilinear.*unknown parameter k1"):
        create("rectilinear", 10, 10, fx=1, fy=1, cx=0, cy=0, k1=0.1)
    with pytest.raises(ValueError, match="unknown camera model 'fancy'"):
        create("fancy", 10, 10, fx=1)


@pytest.mark.parametrize("case", IDS)
def test_scaled_follows_the_pixel_centre_rule(case):
    cam = make(case)
    small = cam.scaled(cam.width // 2, cam.height // 4)
    sx, sy = small.width / cam.width, small.height / cam.height
    rays = rays_at(np.linspace(0, min(cam.max_theta - 0.05, 1.4), 50))
    uv, v = cam.project(rays)
    uv2, v2 = small.project(rays)
    assert (v == v2).all()
    expect = np.stack([(uv[:, 0] + 0.5) * sx - 0.5, (uv[:, 1] + 0.5) * sy - 0.5], -1)
    np.testing.assert_allclose(uv2[v], expect[v], atol=1e-9)
    crop = cam.cropped(10, 5, cam.width - 30, cam.height - 20)
    uv3, _ = crop.project(rays)
    np.testing.assert_allclose(uv3[v], uv[v] - [10, 5], atol=1e-9)
    with pytest.raises(ValueError, match="does not fit"):
        cam.cropped(0, 0, cam.width + 1, cam.height)


@pytest.mark.parametrize("case", IDS)
def test_dict_and_yaml_roundtrip(case):
    cam = make(case)
    d = cam.to_dict()
    assert d["format"] == "urdn-camera/1" and list(d["params"]) == list(cam.spec.params)
    assert Camera.from_dict(d) == cam
    again = Camera.from_yaml(cam.to_yaml())
    assert again.params == cam.params and again.geometry_sha256() == cam.geometry_sha256()


def _generic_stored(cam: Camera, grid: np.ndarray):
    """unproject → float32 → project, the definition every model's ``stored_rays`` must meet."""
    rays, valid = cam.unproject(grid)
    stored = rays.astype(np.float32)
    uv, ok = cam.project(stored.astype(np.float64))
    return stored, valid & ok, ((uv - grid) ** 2).sum(-1)


@pytest.mark.parametrize("case", IDS)
def test_stored_rays_match_unproject_round_float32_project(case):
    """A model's (possibly fused) ``stored_rays`` gives the rays, mask and round trip of the
    three-step definition; float32 rays project back within 1e-3 px everywhere they are valid."""
    cam = make(case)
    grid = cam.pixel_grid()[::5, ::5]
    rays, valid, err2 = cam.stored_rays(grid)
    want_rays, want_valid, want_err2 = _generic_stored(cam, grid)
    assert rays.dtype == np.float32 and rays.shape == grid.shape[:-1] + (3,)
    assert (valid == want_valid).mean() > 0.999  # the two may differ only on the fold itself
    both = valid & want_valid
    assert np.abs(rays - want_rays)[both].max() <= 2e-7
    np.testing.assert_allclose(np.sqrt(err2[both]), np.sqrt(want_err2[both]), atol=2e-6)
    assert np.sqrt(err2[valid]).max() <= 1e-3


@pytest.mark.parametrize("how", ["close", "crude", "garbage"])
def test_brown_conrady_stored_rays_from_a_guess_equal_the_full_solve(how):
    """Starting from a guess changes nothing beyond the solver tolerance, however bad the guess:
    pixels one Newton step does not certify get a second step, then a full solve."""
    cam = create("brown_conrady", 320, 120, fx=221.0, fy=220.0, cx=160.2, cy=60.3,
                 k1=-0.3691481, k2=0.1968681, p1=0.001353473, p2=0.0005677587, k3=-0.06770705)
    grid = cam.pixel_grid()
    ref_rays, ref_valid, ref_err2 = cam.stored_rays(grid)
    rng = np.random.default_rng(0)
    guess = {"close": ref_rays + rng.normal(0, 1e-4, ref_rays.shape),
             "crude": ref_rays + rng.normal(0, 2e-2, ref_rays.shape),
             "garbage": np.tile([0.0, 0.0, 1.0], grid.shape[:-1] + (1,)) + rng.normal(0, 0.5, ref_rays.shape)}[how]
    rays, valid, err2 = cam.stored_rays(grid, guess.astype(np.float32))
    assert valid.all() and ref_valid.all()
    assert np.abs(rays - ref_rays).max() <= 3e-7
    assert np.sqrt(err2).max() <= 1e-4


@pytest.mark.parametrize("case", IDS)
def test_project_vjp_matches_project_and_its_autograd(case):
    """The fused projection of training's warp: same pixels and mask as ``project`` (through an
    affine output map), and a vector-Jacobian product equal to autograd's through ``project``,
    zero where invalid, finite everywhere (also behind the camera and past the fold)."""
    cam = make(case)
    spec = MODELS[cam.model]
    assert spec.has_project_vjp()  # every model has one; the warp's autograd fallback is for new models
    p = cam.param_tensor(torch.float64)
    rng = np.random.default_rng(3)
    theta = rng.uniform(0, min(cam.max_theta * 1.15, math.pi), 4000)
    pts = torch.from_numpy(rays_at(theta) * rng.uniform(0.5, 50, (4000, 1)))
    pts[:7] = torch.tensor([[0, 0, 1.0], [0, 0, 0], [1, 2, -3.0], [0, 0, -1.0], [1e-9, 0, 1], [3, 1, 1e-13], [5, 0, 0]])
    affine = (0.01, -1.0, 0.02, -1.0)
    uv, valid, vjp = spec.project_vjp(p, pts, affine)
    want, want_valid = spec.project(p, pts)
    assert torch.equal(valid, want_valid)
    assert torch.isfinite(uv).all()
    torch.testing.assert_close(uv[valid, 0], want[valid, 0] * 0.01 - 1, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(uv[valid, 1], want[valid, 1] * 0.02 - 1, atol=1e-10, rtol=1e-10)
    g = torch.from_numpy(rng.normal(size=(4000, 2)))
    x = pts.clone().requires_grad_(True)
    out, ok = spec.project(p, x)
    ((out[:, 0] * 0.01 * g[:, 0] + out[:, 1] * 0.02 * g[:, 1]) * ok).sum().backward()
    got = torch.stack(vjp(g[:, 0], g[:, 1]), -1)
    assert torch.isfinite(got).all()
    assert (got[~valid] == 0).all()
    torch.testing.assert_close(got[valid], x.grad[valid], atol=1e-9, rtol=1e-7)


# ----- what each model owns for fitting (calib/fit.py asks the model, never names it) -----
@pytest.mark.parametrize("case", IDS)
def test_unmasked_project_is_project_inside_the_domain(case):
    """The fit's smooth objective equals ``project`` wherever the point is valid, also with one
    parameter column per point (the layout the fit's Jacobian uses)."""
    cam = make(case)
    rays = rays_at(np.linspace(0.01, min(cam.max_theta, math.pi * 0.99) * 0.98, 400))
    uv, ok = cam.project(rays)
    assert ok.sum() > 300
    p = cam.param_tensor()
    X = torch.from_numpy(rays)
    raw = cam.spec.unmasked_project(p, X).numpy()
    np.testing.assert_allclose(raw[ok], uv[ok], rtol=0, atol=1e-8)
    cols = cam.spec.unmasked_project(p[:, None].expand(len(p), len(X)), X).numpy()
    np.testing.assert_array_equal(cols, raw)


@pytest.mark.parametrize("model", list(MODELS))
def test_bounds_hold_the_valid_parameters_and_the_guesses_are_cameras(model):
    """``param_bounds`` rejects what ``validate`` rejects (a bound's far side raises), and every
    ``initial_guesses`` vector of a pinhole-like profile is a valid camera inside the bounds."""
    spec = MODELS[model]
    lo, hi = spec.param_bounds()
    assert lo.shape == hi.shape == (len(spec.params),) and np.all(lo < hi)
    base = dict(CASES[next(c for c in IDS if CASES[c][0] == model)][3])
    for i, name in enumerate(spec.params):
        for edge, step in ((lo[i], -1.0), (hi[i], 1.0)):
            if math.isfinite(edge) and abs(edge) >= 1e-9:  # 0-edges are inclusive in validate
                with pytest.raises(ValueError, match=name):
                    spec.validate({**base, name: edge + step * max(abs(edge), 1e-3)})
    theta = np.linspace(0.01, 1.2, 200)
    rays = rays_at(theta)
    f, c = (300.0, 310.0), (320.0, 240.0)
    uv = np.stack([c[0] + f[0] * np.tan(theta) * rays[:, 0] / np.sin(theta),
                   c[1] + f[1] * np.tan(theta) * rays[:, 1] / np.sin(theta)], -1)
    guesses = spec.initial_guesses(f, c, rays, uv)
    assert guesses
    for x in guesses:
        assert np.all(x >= lo) and np.all(x <= hi)
        Camera(model, dict(zip(spec.params, x.tolist(), strict=True)), 640, 480)
    assert [m for m in MODELS if not MODELS[m].wide] == ["rectilinear", "brown_conrady"]
