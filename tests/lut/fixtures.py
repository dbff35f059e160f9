"""Cameras with real calibration numbers, written in (not read from the reference folder)."""

from __future__ import annotations

from urdn_cli.cameras import Camera, create

# KITTI raw 2011_09_26 calib_cam_to_cam.txt, camera 02: K_02, D_02 (k1 k2 p1 p2 k3), S_02 1392x512
KITTI_02 = dict(fx=959.791, fy=956.9251, cx=696.0217, cy=224.1806,
                k1=-0.3691481, k2=0.1968681, p1=0.001353473, p2=0.0005677587, k3=-0.06770705)
# WoodScape 00000_FV.json: radial_poly k1..k4 (pixels), principal point = centre + (3.942, -3.093)
WOODSCAPE_FV = dict(k1=339.749, k2=-31.988, k3=48.275, k4=-7.201,
                    cx=1280 / 2 - 0.5 + 3.942, cy=966 / 2 - 0.5 - 3.093, aspect_ratio=1.0)


def kitti02() -> Camera:
    return create("brown_conrady", width=1392, height=512, name="kitti_02", **KITTI_02)


def woodscape_fv() -> Camera:
    return create("polynomial", width=1280, height=966, name="woodscape_FV", **WOODSCAPE_FV)


def folding_kb() -> Camera:
    """Kannala-Brandt with r(θ) = θ(1 + k1θ²), k1 = -0.1: r stops growing at θ* = 1/√(−3k1)
    (104.6°), r* = 2θ*/3 = 1.2172 focal units, inside this 320x240 image (corner radius 2.0)."""
    return create("kannala_brandt", width=320, height=240, name="kb_fold", fx=100.0, fy=100.0,
                  cx=159.5, cy=119.5, k1=-0.1, k2=0.0, k3=0.0, k4=0.0)
