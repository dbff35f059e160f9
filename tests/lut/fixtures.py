"""Cameras with real calibration numbers, written in (not read from the reference folder)."""

from __future__ import annotations

from dataclasses import replace

from urdn_cli.cameras import Camera, create
from urdn_cli.cameras.catalogue import kitti_raw_camera, woodscape_camera

# the lens catalogue's: KITTI raw 2011_09_26 camera 02 (K_02, D_02, S_02 1392x512) and WoodScape
# 00000_FV.json (radial_poly k1..k4 in pixels, principal point = centre + (3.942, -3.093))
KITTI_02 = dict(kitti_raw_camera().params)
WOODSCAPE_FV = dict(woodscape_camera().params)


def kitti02() -> Camera:
    return kitti_raw_camera()


def woodscape_fv() -> Camera:
    return replace(woodscape_camera(), name="woodscape_FV")


def folding_kb() -> Camera:
    """Kannala-Brandt with r(θ) = θ(1 + k1θ²), k1 = -0.1: r stops growing at θ* = 1/√(−3k1)
    (104.6°), r* = 2θ*/3 = 1.2172 focal units, inside this 320x240 image (corner radius 2.0)."""
    return create("kannala_brandt", width=320, height=240, name="kb_fold", fx=100.0, fy=100.0,
                  cx=159.5, cy=119.5, k1=-0.1, k2=0.0, k3=0.0, k4=0.0)
