"""The lens catalogue: the real cameras urdn is tested and benchmarked on, defined once.

Each holds its published numbers. The synthetic presets, the tests and the benchmarks import them
from here.

- KITTI raw 2011_09_26 ``calib_cam_to_cam.txt``: cameras 00–03 as the file gives them. That is
  ``S``, ``K``, ``D``, ``R``, ``T`` and the rectified ``S_rect``, ``R_rect``, ``P_rect``.
  ``kitti_raw_camera`` is the brown_conrady camera at 1392×512. ``kitti_rect_camera`` is the
  rectilinear one from ``P_rect``, at 1242×375.
- WoodScape ``00000_FV.json``: the front camera, ``woodscape_camera``. Its intrinsic is radial_poly
  at 1280×966, with cx and cy as offsets from the image centre. Its extrinsic is a quaternion
  x, y, z, w and a translation.
- EuRoC cam0 as Basalt calibrates it in ``euroc_ds_calib.json``: ``euroc_ds_camera``, a double sphere
  at 752×480.

``lens(name)`` builds any of them by name, from ``LENSES``.
"""

from __future__ import annotations

from collections.abc import Callable

from .base import Camera

# ---- KITTI 2011_09_26, calib_cam_to_cam.txt (calib_time 09-Jan-2012 13:57:47) ----
KITTI_CALIB_TIME = "09-Jan-2012 13:57:47"
KITTI_CORNER_DIST = 9.950000e-02
KITTI_CAM = {
    "00": dict(
        S=[1.392000e03, 5.120000e02],
        K=[9.842439e02, 0, 6.900000e02, 0, 9.808141e02, 2.331966e02, 0, 0, 1],
        D=[-3.728755e-01, 2.037299e-01, 2.219027e-03, 1.383707e-03, -7.233722e-02],
        R=[1, 0, 0, 0, 1, 0, 0, 0, 1],
        T=[2.573699e-16, -1.059758e-16, 1.614870e-16],
        S_rect=[1.242000e03, 3.750000e02],
        R_rect=[9.999239e-01, 9.837760e-03, -7.445048e-03, -9.869795e-03, 9.999421e-01, -4.278459e-03,
                7.402527e-03, 4.351614e-03, 9.999631e-01],
        P_rect=[7.215377e02, 0, 6.095593e02, 0, 0, 7.215377e02, 1.728540e02, 0, 0, 0, 1, 0],
    ),
    "01": dict(
        S=[1.392000e03, 5.120000e02],
        K=[9.895267e02, 0, 7.020000e02, 0, 9.878386e02, 2.455590e02, 0, 0, 1],
        D=[-3.644661e-01, 1.790019e-01, 1.148107e-03, -6.298563e-04, -5.314062e-02],
        R=[9.993513e-01, 1.860866e-02, -3.083487e-02, -1.887662e-02, 9.997863e-01, -8.421873e-03,
           3.067156e-02, 8.998467e-03, 9.994890e-01],
        T=[-5.370000e-01, 4.822061e-03, -1.252488e-02],
        S_rect=[1.242000e03, 3.750000e02],
        R_rect=[9.996878e-01, -8.976826e-03, 2.331651e-02, 8.876121e-03, 9.999508e-01, 4.418952e-03,
                -2.335503e-02, -4.210612e-03, 9.997184e-01],
        P_rect=[7.215377e02, 0, 6.095593e02, -3.875744e02, 0, 7.215377e02, 1.728540e02, 0, 0, 0, 1, 0],
    ),
    "02": dict(
        S=[1.392000e03, 5.120000e02],
        K=[9.597910e02, 0, 6.960217e02, 0, 9.569251e02, 2.241806e02, 0, 0, 1],
        D=[-3.691481e-01, 1.968681e-01, 1.353473e-03, 5.677587e-04, -6.770705e-02],
        R=[9.999758e-01, -5.267463e-03, -4.552439e-03, 5.251945e-03, 9.999804e-01, -3.413835e-03,
           4.570332e-03, 3.389843e-03, 9.999838e-01],
        T=[5.956621e-02, 2.900141e-04, 2.577209e-03],
        S_rect=[1.242000e03, 3.750000e02],
        R_rect=[9.998817e-01, 1.511453e-02, -2.841595e-03, -1.511724e-02, 9.998853e-01, -9.338510e-04,
                2.827154e-03, 9.766976e-04, 9.999955e-01],
        P_rect=[7.215377e02, 0, 6.095593e02, 4.485728e01, 0, 7.215377e02, 1.728540e02, 2.163791e-01,
                0, 0, 1, 2.745884e-03],
    ),
    "03": dict(
        S=[1.392000e03, 5.120000e02],
        K=[9.037596e02, 0, 6.957519e02, 0, 9.019653e02, 2.242509e02, 0, 0, 1],
        D=[-3.639558e-01, 1.788651e-01, 6.029694e-04, -3.922424e-04, -5.382460e-02],
        R=[9.995599e-01, 1.699522e-02, -2.431313e-02, -1.704422e-02, 9.998531e-01, -1.809756e-03,
           2.427880e-02, 2.223358e-03, 9.997028e-01],
        T=[-4.731050e-01, 5.551470e-03, -5.250882e-03],
        S_rect=[1.242000e03, 3.750000e02],
        R_rect=[9.998321e-01, -7.193136e-03, 1.685599e-02, 7.232804e-03, 9.999712e-01, -2.293585e-03,
                -1.683901e-02, 2.415116e-03, 9.998553e-01],
        P_rect=[7.215377e02, 0, 6.095593e02, -3.395242e02, 0, 7.215377e02, 1.728540e02, 2.199936e00,
                0, 0, 1, 2.729905e-03],
    ),
}
# ---- WoodScape FV (00000_FV.json) ----
WOODSCAPE_FV = dict(
    quaternion=[0.5941767906169857, -0.5878843193897473, 0.3873184109007999, -0.3890121040340926],
    translation=[3.7484, 0.0, 0.6601699999999999],
    width=1280, height=966, k1=339.749, k2=-31.988, k3=48.275, k4=-7.201,
    cx_offset=3.942, cy_offset=-3.093, aspect_ratio=1.0,
)

# ---- EuRoC cam0, Basalt's double sphere calibration (euroc_ds_calib.json) ----
EUROC_DS = dict(width=752, height=480, fx=349.7560023050409, fy=348.72454229977035, cx=365.89440762590147,
                cy=249.32995565708703, xi=-0.2409573942178872, alpha=0.566996899163044)


def kitti_raw_camera(cam: str = "02") -> Camera:
    """KITTI camera ``cam``, raw, at 1392×512: brown_conrady."""
    c = KITTI_CAM[cam]
    K = c["K"]
    k1, k2, p1, p2, k3 = c["D"]
    return Camera("brown_conrady", dict(fx=K[0], fy=K[4], cx=K[2], cy=K[5], k1=k1, k2=k2, p1=p1, p2=p2,
                                        k3=k3), int(c["S"][0]), int(c["S"][1]), name=f"kitti_{cam}")


def kitti_rect_camera(cam: str = "02") -> Camera:
    """KITTI's rectified camera ``cam`` at 1242×375: rectilinear, from P_rect."""
    c = KITTI_CAM[cam]
    P = c["P_rect"]
    return Camera("rectilinear", dict(fx=P[0], fy=P[5], cx=P[2], cy=P[6]), int(c["S_rect"][0]),
                  int(c["S_rect"][1]), name=f"kitti_rect_{cam}")


def woodscape_camera() -> Camera:
    """WoodScape's FV polynomial camera at 1280×966. ``cx = W/2 − 0.5 + cx_offset``."""
    w = WOODSCAPE_FV
    return Camera("polynomial", dict(k1=w["k1"], k2=w["k2"], k3=w["k3"], k4=w["k4"],
                                     cx=w["width"] / 2 - 0.5 + w["cx_offset"],
                                     cy=w["height"] / 2 - 0.5 + w["cy_offset"],
                                     aspect_ratio=w["aspect_ratio"]),
                  w["width"], w["height"], name="woodscape_fv")


def euroc_ds_camera() -> Camera:
    """EuRoC cam0's double sphere camera at 752×480, as Basalt calibrates it."""
    e = dict(EUROC_DS)
    return Camera("double_sphere", {k: v for k, v in e.items() if k not in ("width", "height")}, e["width"],
                  e["height"], name="euroc_ds")


#: name -> the camera's constructor
LENSES: dict[str, Callable[[], Camera]] = {
    "kitti_02": kitti_raw_camera,
    "kitti_rect_02": kitti_rect_camera,
    "woodscape_fv": woodscape_camera,
    "euroc_ds": euroc_ds_camera,
}


def lens(name: str) -> Camera:
    """A catalogue camera by name, from ``LENSES``. ValueError naming the known ones."""
    if name not in LENSES:
        raise ValueError(f"unknown lens {name!r}; known: {', '.join(LENSES)}")
    return LENSES[name]()
