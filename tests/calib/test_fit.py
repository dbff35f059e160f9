"""The model-to-model fit reaches the least-squares optimum, and reports the written model's residuals.

The reference is an independent fit: different starts (random, seeded), a finite-difference Jacobian,
scipy's trust region, and an independent projection: ``cv2.projectPoints`` for the rectilinear and
Brown-Conrady targets (OpenCV's formula, which like the solver's objective has no fold mask: a narrow
model is fitted to every ray in front of the camera), ``Camera.project`` for the others (whose fits
cover the whole image). The two are compared on the same objective: the RMS over the fitted rays.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from urdn_cli.calib import read_camera, write_camera
from urdn_cli.calib.fit import convert, fit_points, residuals, sample_grid, summarise
from urdn_cli.cameras import MODELS, Camera, create

from .fixtures import KITTI_02, WOODSCAPE_FV_PARAMS

KITTI = create("brown_conrady", 1392, 512, name="kitti_02", **KITTI_02)
FV = create("polynomial", 1280, 966, name="FV", **WOODSCAPE_FV_PARAMS)
NX = 20  # a small grid (20 × 7 or 20 × 15, plus the border) keeps the suite fast

#: independent starts: a generic camera of each family (focal from the image width), then perturbed
GENERIC = {
    "rectilinear": [1.0, 1.0], "stereographic": [1.0, 1.0], "brown_conrady": [1.0, 1.0, 0, 0, 0, 0, 0],
    "kannala_brandt": [1.0, 1.0, 0, 0, 0, 0], "ucm": [1.0, 1.0, 0.8], "eucm": [1.0, 1.0, 0.5, 1.0],
    "double_sphere": [1.0, 1.0, 0.1, 0.5], "mei": [1.0, 1.0, 0.8, 0, 0, 0, 0],
}


def _project_np(model: str, x: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Independent projections ``(N, 3) -> (N, 2)``: OpenCV for the narrow models, the papers' own
    formulas (in X, not in θ) for the others; no domain masks."""
    if model in ("rectilinear", "brown_conrady"):
        import cv2

        K = np.array([[x[0], 0, x[2]], [0, x[1], x[3]], [0, 0, 1.0]])
        D = np.array([x[4], x[5], x[6], x[7], x[8]]) if model == "brown_conrady" else np.zeros(5)
        uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
        return uv.reshape(-1, 2)
    if model == "mei":  # cv2.omnidir (Mei's unified model with radtan), zero skew
        import cv2

        K = np.array([[x[0], 0, x[2]], [0, x[1], x[3]], [0, 0, 1.0]])
        uv, _ = cv2.omnidir.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, float(x[4]),
                                          np.asarray(x[5:9], dtype=np.float64))
        return uv.reshape(-1, 2)
    px, py, pz = X[:, 0], X[:, 1], X[:, 2]
    rho = np.hypot(px, py)
    d = np.linalg.norm(X, axis=1)
    th = np.arctan2(rho, pz)
    if model == "polynomial":  # WoodScape: ρ(θ) in pixels, aspect ratio on v
        k1, k2, k3, k4, cx, cy, ar = x
        r = k1 * th + k2 * th**2 + k3 * th**3 + k4 * th**4
        return np.stack([cx + r * px / rho, cy + ar * r * py / rho], -1)
    fx, fy, cx, cy = x[:4]
    if model == "stereographic":
        mx, my = 2 * np.tan(th / 2) * px / rho, 2 * np.tan(th / 2) * py / rho
    elif model == "kannala_brandt":
        k = x[4:]
        r = th * (1 + k[0] * th**2 + k[1] * th**4 + k[2] * th**6 + k[3] * th**8)
        mx, my = r * px / rho, r * py / rho
    elif model == "ucm":  # Mei: x / (ξ‖X‖ + z)
        den = x[4] * d + pz
        mx, my = px / den, py / den
    elif model == "eucm":  # Khomutenko: x / (α√(β(x²+y²) + z²) + (1 − α) z)
        a, b = x[4], x[5]
        den = a * np.sqrt(b * rho**2 + pz**2) + (1 - a) * pz
        mx, my = px / den, py / den
    elif model == "double_sphere":  # Usenko: d2 = ‖(x, y, ξ d1 + z)‖, x / (α d2 + (1 − α)(ξ d1 + z))
        xi, a = x[4], x[5]
        zz = xi * d + pz
        den = a * np.sqrt(rho**2 + zz**2) + (1 - a) * zz
        mx, my = px / den, py / den
    else:
        raise AssertionError(model)
    return np.stack([fx * mx + cx, fy * my + cy], -1)


def _objective_rms(model: str, x: np.ndarray, rays: np.ndarray, uv: np.ndarray) -> float:
    """RMS over the fitted rays (those in front for a narrow target), by the independent projection."""
    m = rays[:, 2] > 1e-6 if model in ("rectilinear", "brown_conrady") else np.ones(len(rays), bool)
    r = np.linalg.norm(_project_np(model, x, rays[m]) - uv[m], axis=1)
    return float(np.sqrt(np.mean(r**2))) if np.isfinite(r).all() else np.inf


def _independent(source: Camera, model: str, seed: int = 0, n_starts: int = 2) -> float:
    uv_all, ok = sample_grid(source, NX)
    uv = uv_all[ok]
    rays, _ = source.unproject(uv)
    lo, hi = MODELS[model].param_bounds()
    use = rays[:, 2] > 1e-6 if model in ("rectilinear", "brown_conrady") else np.ones(len(rays), bool)
    w, h = source.width, source.height

    def fun(x):
        r = (_project_np(model, x, rays[use]) - uv[use]).ravel()
        return np.where(np.isfinite(r), r, 1e4)

    rng = np.random.default_rng(seed)
    f0 = w / 4 if source.model == "polynomial" else w / 1.5
    best = np.inf
    for _ in range(n_starts):
        if model == "polynomial":
            x0 = np.array([f0, 0, 0, 0, (w - 1) / 2, (h - 1) / 2, 1.0])
        else:
            g = GENERIC[model]
            x0 = np.array([f0 * g[0], f0 * g[1], (w - 1) / 2, (h - 1) / 2, *g[2:]], dtype=float)
            if model in ("ucm", "double_sphere", "mei"):
                x0[:2] *= 1 + x0[4]
        x0 = x0 * rng.uniform(0.9, 1.1, x0.shape) + (x0 == 0) * rng.normal(0, 0.01, x0.shape)
        x0 = np.clip(x0, lo + 1e-6, hi - 1e-6)
        sol = least_squares(fun, x0, jac="3-point", bounds=(lo, hi), method="trf", x_scale="jac",
                            max_nfev=400, xtol=1e-12, ftol=1e-12, gtol=1e-12)
        best = min(best, _objective_rms(model, sol.x, rays, uv))
    return best


CASES = [(src, m) for src in (KITTI, FV) for m in MODELS if m != src.model]


@pytest.mark.parametrize("source,model", CASES, ids=[f"{s.name}-{m}" for s, m in CASES])
def test_fit_reaches_the_least_squares_optimum(source, model):
    ours = convert(source, model, nx=NX)
    ref = _independent(source, model)
    uv_all, ok, regular = sample_grid(source, NX, with_regular=True)
    rays, _ = source.unproject(uv_all[ok])
    x = np.array([ours.camera.params[k] for k in MODELS[model].params])
    mine = _objective_rms(model, x, rays, uv_all[ok])
    assert np.isfinite(ref) and np.isfinite(mine)
    assert mine <= max(ref * 1.02, ref + 0.01), (mine, ref)
    if ours.coverage == 1.0:  # the reported rms is over the uniform grid, the border max over the border
        reg = regular[ok]
        assert _objective_rms(model, x, rays[reg], uv_all[ok][reg]) == pytest.approx(ours.rms_px, rel=1e-9)
        border = np.linalg.norm(_project_np(model, x, rays[~reg]) - uv_all[ok][~reg], axis=1)
        assert border.max() == pytest.approx(ours.border_max_px, rel=1e-9)
    assert 0 < ours.coverage <= 1
    if model not in ("rectilinear", "brown_conrady") or source is KITTI:
        assert ours.coverage == 1.0


def test_reported_residuals_are_those_of_the_written_model(tmp_path):
    for source, model in ((FV, "double_sphere"), (KITTI, "kannala_brandt"), (FV, "rectilinear")):
        res = convert(source, model, nx=NX)
        out = write_camera(res.camera, tmp_path / f"{source.name}_{model}.yaml")
        back = read_camera(out)
        assert back.fit["rms_px"] == res.rms_px and back.fit["source_model"] == source.model
        uv_all, ok, regular = sample_grid(source, NX, with_regular=True)
        rays, _ = source.unproject(uv_all[ok])
        again = summarise(residuals(back, rays, uv_all[ok])[regular[ok]])
        for k in ("rms_px", "p99_px", "max_px", "coverage"):
            assert again[k] == pytest.approx(back.fit[k], rel=1e-12, abs=1e-12), k


def test_coverage_is_honest_for_a_190_degree_lens():
    res = convert(FV, "rectilinear", nx=NX)
    uv_all, ok, regular = sample_grid(FV, NX, with_regular=True)
    rays, _ = FV.unproject(uv_all[ok & regular])
    in_front = (rays[:, 2] > 1e-6).mean()
    assert res.coverage == pytest.approx(in_front)
    # the FV lens sees far past 90°: the pixels in front are ~82 % of the image (every 2nd pixel: 81.9 %)
    assert 0.79 < res.coverage < 0.85
    assert res.rms_px > 50  # and badly


def test_same_model_returns_the_source_unchanged():
    res = convert(KITTI, "opencv")
    assert res.camera is KITTI and res.rms_px == 0 and res.coverage == 1


def test_exact_model_is_recovered():
    # a KB4 camera rendered from Double Sphere parameters has an exact DS representation: fit -> 0 px
    ds = create("double_sphere", 752, 480, fx=349.7560023050409, fy=348.72454229977035, cx=365.89440762590147,
                cy=249.32995565708703, xi=-0.2409573942178872, alpha=0.566996899163044)
    eucm = convert(ds, "eucm", nx=NX)
    back = convert(eucm.camera, "double_sphere", nx=NX)
    assert back.rms_px < eucm.rms_px + 1e-6
    st = create("stereographic", 640, 480, fx=250.0, fy=250.0, cx=319.5, cy=239.5)
    # stereographic r = 2 tan(θ/2) is EUCM with α = 0.5, β = 1 and UCM with ξ = 1 (f doubled)
    for model, want in (("eucm", {"alpha": 0.5, "beta": 1.0, "fx": 250.0}), ("ucm", {"xi": 1.0, "fx": 500.0})):
        r = convert(st, model, nx=NX)
        assert r.rms_px < 1e-6
        for k, v in want.items():
            assert r.camera.params[k] == pytest.approx(v, rel=1e-6), (model, k)


def test_fit_from_correspondences_is_robust_to_outliers():
    rng = np.random.default_rng(3)
    uv = np.stack([rng.uniform(0, 1391, 400), rng.uniform(0, 511, 400)], -1)
    rays, ok = KITTI.unproject(uv)
    uv, rays = uv[ok], rays[ok]
    noisy = uv + rng.normal(0, 0.3, uv.shape)
    noisy[:20] += rng.uniform(30, 60, (20, 2))  # 5% gross outliers
    res = fit_points(noisy, rays * rng.uniform(1, 50, (len(rays), 1)), "brown_conrady", (1392, 512))
    for k in ("fx", "fy", "cx", "cy"):
        assert res.camera.params[k] == pytest.approx(KITTI.params[k], abs=1.5), k
    clean = residuals(res.camera, rays, uv)
    assert np.sqrt(np.mean(clean**2)) < 0.3  # against the noise-free pixels
    assert res.max_px > 30  # the report is honest about the outliers


def test_max_angle_fits_the_centre_and_reports_what_is_given_up():
    full = convert(FV, "rectilinear", nx=NX)
    c60 = convert(FV, "rectilinear", nx=NX, max_angle_deg=60)
    uv_all, ok, regular = sample_grid(FV, NX, with_regular=True)
    rays, _ = FV.unproject(uv_all[ok & regular])
    within = (np.degrees(np.arccos(rays[:, 2])) < 60).mean()
    assert c60.coverage == pytest.approx(within) and c60.coverage < full.coverage
    assert c60.rms_px < full.rms_px / 5  # a usable pinhole for the centre of the fisheye
    assert c60.camera.fit["max_angle_deg"] == 60
    # the pinhole's f·tan θ must sit between the fisheye's ρ(θ) slopes: k1 = 339.7 px at the axis and
    # ρ(60°)/tan 60° = (339.749·1.0472 − 31.988·1.0966 + 48.275·1.1484 − 7.201·1.2026)/1.7321 ≈ 212 px at the edge
    assert 212 < c60.camera.params["fx"] < 339.749
