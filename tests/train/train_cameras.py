"""Cameras and configs for the training tests: one small camera of every model (190° fisheye included),
and the tiny pinhole and short ``tiny`` schedule the trainer tests share (also from subprocess scripts,
as ``tests.train.train_cameras``)."""

from __future__ import annotations

from urdn_cli.cameras import create
from urdn_cli.cameras.catalogue import WOODSCAPE_FV as _FV

# every lens model, small enough for CPU tests; the wide ones see past 90°
CAMERAS = {
    "rectilinear": dict(width=64, height=48, fx=40.0, fy=40.0, cx=31.5, cy=23.5),
    "stereographic": dict(width=64, height=48, fx=18.0, fy=18.0, cx=31.5, cy=23.5),
    "brown_conrady": dict(
        width=96, height=32, fx=54.0, fy=54.0, cx=47.5, cy=15.5, k1=-0.37, k2=0.2, p1=0.001, p2=0.0005, k3=-0.07
    ),
    "kannala_brandt": dict(
        width=64, height=48, fx=20.0, fy=20.0, cx=31.5, cy=23.5, k1=0.02, k2=-0.005, k3=0.001, k4=-0.0002
    ),
    # WoodScape front camera (00000_FV.json's polynomial) at 96×72: 190° horizontal field of view
    "polynomial": dict(
        width=96,
        height=72,
        **{k: _FV[k] * 0.075 for k in ("k1", "k2", "k3", "k4")},
        cx=47.5,
        cy=35.5,
        aspect_ratio=1.0,
    ),
    "ucm": dict(width=64, height=48, fx=30.0, fy=30.0, cx=31.5, cy=23.5, xi=0.9),
    "eucm": dict(width=64, height=48, fx=25.0, fy=25.0, cx=31.5, cy=23.5, alpha=0.6, beta=1.1),
    "double_sphere": dict(width=64, height=48, fx=22.0, fy=22.0, cx=31.5, cy=23.5, xi=-0.18, alpha=0.59),
}


def camera(model: str, name: str | None = None):
    return create(model, name=name or model, **CAMERAS[model])


def rect64():
    """The 64×32 pinhole the trainer tests run on (resume, DDP, kill, callbacks)."""
    return create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")


def tiny_config(luts, *extra: str):
    """The ``tiny`` preset on a short schedule: batch 2, 4 steps over at most 3 epochs, a log line per
    step, no validation, samples or intermediate checkpoints; tables under ``luts``. ``extra``
    ``--set`` items come last (they win)."""
    from urdn_cli.train.config import build

    return build("tiny", sets=["batch_size=2", "max_steps=4", "epochs=3", "checkpoint_every=100", "log_every=1",
                               "sample_every=1000", "validate=false", f'luts="{luts}"', *extra])


def pin_and_bc():
    """Two 64×32 calibrations of two lens models (a pinhole and a barrel-distorted Brown-Conrady), for
    the runs that mix calibrations in a batch (the DDP tests)."""
    a = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="pin")
    b = create("brown_conrady", width=64, height=32, fx=38.0, fy=38.0, cx=32.5, cy=15.0, k1=-0.3, k2=0.1,
               p1=0.0, p2=0.0, k3=0.0, name="bc")
    return a, b
