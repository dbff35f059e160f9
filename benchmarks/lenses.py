"""The real lenses every benchmark uses, with their published numbers.

KITTI raw 2011_09_26 camera 02 (brown_conrady, 1392×512), WoodScape 00000_FV (polynomial,
1280×966, its JSON's cx/cy offsets applied to the image centre), and a EuRoC double sphere
(Basalt's calibration, 752×480). Benchmarks run as scripts, so ``from lenses import …`` finds this.
"""

from __future__ import annotations

from urdn_cli.cameras import Camera, create

KITTI02 = dict(fx=959.791, fy=956.9251, cx=696.0217, cy=224.1806,
               k1=-0.3691481, k2=0.1968681, p1=0.001353473, p2=0.0005677587, k3=-0.06770705)
WOODSCAPE_FV = dict(k1=339.749, k2=-31.988, k3=48.275, k4=-7.201, cx=640 - 0.5 + 3.942, cy=483 - 0.5 - 3.093,
                    aspect_ratio=1.0)
EUROC_DS = dict(fx=349.7, fy=349.6, cx=365.3, cy=249.5, xi=-0.2, alpha=0.59)


def kitti02() -> Camera:
    return create("brown_conrady", 1392, 512, name="kitti_02", **KITTI02)


def woodscape_fv() -> Camera:
    return create("polynomial", 1280, 966, name="woodscape_fv", **WOODSCAPE_FV)


def euroc_ds() -> Camera:
    return create("double_sphere", 752, 480, name="euroc_ds", **EUROC_DS)
