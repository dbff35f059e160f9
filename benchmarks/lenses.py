"""The real lenses every benchmark uses: the lens catalogue's (``urdn_cli.cameras.catalogue``).

KITTI raw 2011_09_26 camera 02 (brown_conrady, 1392×512), WoodScape 00000_FV (polynomial,
1280×966, its JSON's cx/cy offsets applied to the image centre), and EuRoC cam0's double sphere
(Basalt's calibration, 752×480). Benchmarks run as scripts, so ``from lenses import …`` finds this.
"""

from __future__ import annotations

from urdn_cli.cameras import Camera
from urdn_cli.cameras.catalogue import euroc_ds_camera, kitti_raw_camera, woodscape_camera

KITTI02 = dict(kitti_raw_camera().params)
WOODSCAPE_FV = dict(woodscape_camera().params)
EUROC_DS = dict(euroc_ds_camera().params)


def kitti02() -> Camera:
    return kitti_raw_camera()


def woodscape_fv() -> Camera:
    return woodscape_camera()


def euroc_ds() -> Camera:
    return euroc_ds_camera()
