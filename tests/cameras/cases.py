"""Realistic parameter sets per model for the contract suite (real cameras where published)."""

from __future__ import annotations

import math

from urdn_cli.cameras.catalogue import euroc_ds_camera, kitti_raw_camera, woodscape_camera

_KITTI02, _FV, _DS = kitti_raw_camera(), woodscape_camera(), euroc_ds_camera()

# name -> (model, width, height, params)
CASES: dict[str, tuple[str, int, int, dict[str, float]]] = {
    "rectilinear_kitti_rect": ("rectilinear", 1242, 375,
                               dict(fx=721.5377, fy=721.5377, cx=609.5593, cy=172.854)),
    "stereographic_wide": ("stereographic", 1280, 960, dict(fx=320.0, fy=318.0, cx=640.2, cy=479.1)),
    # KITTI raw camera 02 (2011_09_26 calib_cam_to_cam.txt: K_02, D_02; the lens catalogue's)
    "brown_conrady_kitti02": ("brown_conrady", _KITTI02.width, _KITTI02.height, dict(_KITTI02.params)),
    # a 190° Kannala-Brandt fisheye (coefficients of a typical automotive lens)
    "kannala_brandt_190": ("kannala_brandt", 1280, 966, dict(
        fx=330.0, fy=329.0, cx=641.2, cy=480.3, k1=0.015, k2=-0.004, k3=0.0012, k4=-0.0002)),
    # WoodScape FV (00000_FV.json): cx = W/2 - 0.5 + cx_offset, cy = H/2 - 0.5 + cy_offset
    "polynomial_woodscape_fv": ("polynomial", _FV.width, _FV.height, dict(_FV.params)),
    "ucm_xi_below_1": ("ucm", 752, 480, dict(fx=700.0, fy=698.0, cx=376.0, cy=240.0, xi=0.9)),
    "ucm_xi_above_1": ("ucm", 752, 480, dict(fx=900.0, fy=900.0, cx=376.0, cy=240.0, xi=1.6)),
    # Basalt EuRoC EUCM calibration
    "eucm_euroc": ("eucm", 752, 480, dict(fx=460.76484651566468, fy=459.4051018049483,
                                         cx=365.8937161309615, cy=249.33499869752445,
                                         alpha=0.5903365915227143, beta=1.127468196965374)),
    # Basalt EuRoC Double Sphere calibration (euroc_ds_calib.json, cam0)
    "double_sphere_euroc": ("double_sphere", _DS.width, _DS.height, dict(_DS.params)),
    # VINS-Fusion config/euroc/cam0_mei.yaml (CamOdoCal MEI of the EuRoC cam0): xi > 1, the sphere's rim binds
    "mei_euroc_vins": ("mei", 752, 480, dict(fx=2.1387619122017772e+03, fy=2.1315886210259278e+03,
                                             cx=3.6119856633263799e+02, cy=2.4827644773395667e+02,
                                             xi=3.6313355285286337e+00, k1=1.1757726639872075e+00,
                                             k2=1.5491281051140213e+01, p1=-8.1237172954550494e-04,
                                             p2=6.7297684030310243e-04)),
    # xi < 1 with the distortion's radial fold at |m| ≈ 1.95 (θ ≈ 116°), outside the image
    "mei_xi_below_1": ("mei", 752, 480, dict(fx=500.0, fy=498.0, cx=376.0, cy=240.0, xi=0.9, k1=-0.1, k2=0.002,
                                             p1=0.0, p2=0.0)),
}

WIDE_MODELS = {"stereographic", "kannala_brandt", "polynomial", "ucm", "eucm", "double_sphere", "mei"}
DEG = math.pi / 180
