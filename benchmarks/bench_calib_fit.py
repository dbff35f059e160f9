"""Model-to-model fit speed: the Jacobian that ``urdn_cli.calib.fit`` uses against the alternatives,
as ratios in one process.

WoodScape FV (polynomial, 1280×966) -> double_sphere on the default 100-column grid (8888 pixels):
1. one Jacobian (17776 × 6): per-point reverse mode (urdn) vs ``torch.autograd.functional.jacobian``
   forward mode (vectorised) vs a scipy-style 2-point finite difference (P + 1 residual evaluations);
2. the whole ``least_squares`` from the same start with urdn's Jacobian vs ``jac="2-point"``
   (same residual function, same tolerances), and the RMS each reaches.

Run: ``python benchmarks/bench_calib_fit.py``.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from scipy.optimize import least_squares

from urdn_cli.calib import fit as F
from urdn_cli.cameras import MODELS
from urdn_cli.cameras.catalogue import woodscape_camera

DS = MODELS["double_sphere"]

FV = woodscape_camera()


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    torch.set_num_threads(1)
    uv_all, ok = F.sample_grid(FV, 100)
    uv = uv_all[ok]
    rays, _ = FV.unproject(uv)
    X, T = torch.from_numpy(rays), torch.from_numpy(uv)
    p = torch.tensor([329.5, 329.5, 643.4, 479.4, 0.05, 0.55], dtype=torch.float64)

    def fun_t(q):
        return (DS.unmasked_project(q, X) - T).reshape(-1)

    def ours():
        pe = p[:, None].expand(6, len(X)).clone().requires_grad_(True)
        out = DS.unmasked_project(pe, X)
        (gu,) = torch.autograd.grad(out[:, 0].sum(), pe, retain_graph=True)
        (gv,) = torch.autograd.grad(out[:, 1].sum(), pe)
        return torch.stack([gu.T, gv.T], 1).reshape(-1, 6)

    def fwd():
        return torch.autograd.functional.jacobian(fun_t, p, vectorize=True, strategy="forward-mode")

    def fd():
        with torch.no_grad():
            f0 = fun_t(p)
            cols = []
            for i in range(6):
                h = 1e-8 * max(1.0, abs(float(p[i])))
                q = p.clone()
                q[i] += h
                cols.append((fun_t(q) - f0) / h)
        return torch.stack(cols, -1)

    J = ours()
    print(f"Jacobian {tuple(J.shape)}: max |ours − forward mode| = {float((J - fwd()).abs().max()):.2e}, "
          f"max |ours − 2-point FD| relative = {float(((J - fd()).abs() / (J.abs() + 1)).max()):.2e}")
    t_ours, t_fwd, t_fd = best_of(ours), best_of(fwd, 3), best_of(fd)
    print(f"one Jacobian: urdn {t_ours * 1e3:.2f} ms; forward mode {t_fwd / t_ours:.1f}x slower; "
          f"2-point FD {t_fd / t_ours:.1f}x slower")

    lo, hi = DS.param_bounds()
    x0 = DS.initial_guesses((339.749, 339.749), (643.442, 479.407), rays, uv)[1]

    def fun(x):
        with torch.no_grad():
            return fun_t(torch.from_numpy(x)).numpy()

    def jac(x):
        nonlocal p
        p = torch.from_numpy(x)
        return ours().numpy()

    kw = dict(bounds=(lo, hi), method="trf", x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
    t = time.perf_counter()
    a = least_squares(fun, x0, jac=jac, **kw)
    t_a = time.perf_counter() - t
    t = time.perf_counter()
    b = least_squares(fun, x0, jac="2-point", **kw)
    t_b = time.perf_counter() - t
    n = len(uv)
    print(f"least_squares: urdn Jacobian {t_a:.2f} s (rms {np.sqrt(2 * a.cost / n):.6f} px, {a.nfev} evaluations); "
          f"2-point {t_b / t_a:.2f}x the time (rms {np.sqrt(2 * b.cost / n):.6f} px, {b.nfev} evaluations)")


if __name__ == "__main__":
    main()
