"""Camera presets for ``urdn synth`` and the rigs they are mounted on, with the real calibration numbers.

The KITTI numbers are those of the 2011_09_26 drives (``calib_cam_to_cam.txt`` and
``calib_velo_to_cam.txt`` as KITTI ships them), written in here so that nothing is read from
outside the project at run time. The WoodScape numbers are those of a front-view (FV) calibration.

Frames:
- vehicle: ISO 8855, x forward, y left, z up, origin on the road (z = 0).
- KITTI: the Velodyne frame has the vehicle's axes; its height above the road is chosen so that
  camera 02 sits 1.65 m above the road (KITTI's set-up); ``T_cam00_from_velo`` is the real
  ``calib_velo_to_cam``; camera 02 raw is ``x_02 = R_02·x_00 + T_02``; the rectified camera 02 is
  ``x_rect02 = R_rect_00·x_00 + K⁻¹·P_rect_02[:, 3]`` (so ``P_rect_02·R_rect_00·T_cam00_from_velo``
  projects LiDAR points onto the rectified image, as the KITTI devkit does).
- WoodScape: ``T_vehicle_from_cam`` from the JSON extrinsic (quaternion x, y, z, w; translation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...calib._values import from_rt as rigid
from ...calib._values import matrix_to_quat, quat_to_matrix  # noqa: F401 (the writer's matrix_to_quat)
from ...cameras import Camera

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
# ---- KITTI 2011_09_26, calib_velo_to_cam.txt (calib_time 15-Mar-2012 11:37:16) ----
KITTI_VELO_CALIB_TIME = "15-Mar-2012 11:37:16"
KITTI_VELO_R = [7.533745e-03, -9.999714e-01, -6.166020e-04, 1.480249e-02, 7.280733e-04, -9.998902e-01,
                9.998621e-01, 7.523790e-03, 1.480755e-02]
KITTI_VELO_T = [-4.069766e-03, -7.631618e-02, -2.717806e-01]
KITTI_CAMERA_HEIGHT = 1.65  # camera 02 above the road, metres

# ---- WoodScape FV (00000_FV.json) ----
WOODSCAPE_FV = dict(
    quaternion=[0.5941767906169857, -0.5878843193897473, 0.3873184109007999, -0.3890121040340926],
    translation=[3.7484, 0.0, 0.6601699999999999],
    width=1280, height=966, k1=339.749, k2=-31.988, k3=48.275, k4=-7.201,
    cx_offset=3.942, cy_offset=-3.093, aspect_ratio=1.0,
)

PRESETS = ("kitti", "kitti_rect", "woodscape_fv")


def kitti_T_cam00_from_velo() -> np.ndarray:
    return rigid(KITTI_VELO_R, KITTI_VELO_T)


def kitti_T_cam02_from_cam00(cam: str = "02") -> np.ndarray:
    """Camera ``cam`` (raw) from camera 00: [R_xx | T_xx]."""
    c = KITTI_CAM[cam]
    return rigid(c["R"], c["T"])


def kitti_T_rect_from_cam00(cam: str = "02") -> np.ndarray:
    """Rectified camera ``cam`` frame from unrectified camera 00: [I | K⁻¹·P[:, 3]]·[R_rect_00 | 0]."""
    P = np.asarray(KITTI_CAM[cam]["P_rect"], dtype=np.float64).reshape(3, 4)
    t = np.linalg.solve(P[:, :3], P[:, 3])
    return rigid(KITTI_CAM["00"]["R_rect"], t)


def kitti_velo_height() -> float:
    """Height of the Velodyne above the road that puts camera 02's centre at 1.65 m."""
    T_velo_from_cam02 = np.linalg.inv(kitti_T_cam02_from_cam00() @ kitti_T_cam00_from_velo())
    return KITTI_CAMERA_HEIGHT - float(T_velo_from_cam02[2, 3])


def kitti_T_vehicle_from_velo() -> np.ndarray:
    return rigid(np.eye(3), [0.0, 0.0, kitti_velo_height()])


@dataclass(frozen=True)
class Rig:
    """A camera mounted on the vehicle. ``T_vehicle_from_cam`` (4, 4); ``T_vehicle_from_lidar`` (4, 4)."""

    camera: Camera
    T_vehicle_from_cam: np.ndarray
    T_vehicle_from_lidar: np.ndarray


def kitti_raw_camera(cam: str = "02") -> Camera:
    """KITTI camera ``cam`` raw (brown_conrady) at 1392×512."""
    c = KITTI_CAM[cam]
    K = c["K"]
    k1, k2, p1, p2, k3 = c["D"]
    return Camera("brown_conrady", dict(fx=K[0], fy=K[4], cx=K[2], cy=K[5], k1=k1, k2=k2, p1=p1, p2=p2,
                                        k3=k3), int(c["S"][0]), int(c["S"][1]), name=f"kitti_{cam}")


def kitti_rect_camera(cam: str = "02") -> Camera:
    """KITTI rectified camera ``cam`` (rectilinear from P_rect) at 1242×375."""
    c = KITTI_CAM[cam]
    P = c["P_rect"]
    return Camera("rectilinear", dict(fx=P[0], fy=P[5], cx=P[2], cy=P[6]), int(c["S_rect"][0]),
                  int(c["S_rect"][1]), name=f"kitti_rect_{cam}")


def woodscape_camera() -> Camera:
    """WoodScape FV polynomial camera at 1280×966 (cx = W/2 − 0.5 + cx_offset)."""
    w = WOODSCAPE_FV
    return Camera("polynomial", dict(k1=w["k1"], k2=w["k2"], k3=w["k3"], k4=w["k4"],
                                     cx=w["width"] / 2 - 0.5 + w["cx_offset"],
                                     cy=w["height"] / 2 - 0.5 + w["cy_offset"],
                                     aspect_ratio=w["aspect_ratio"]),
                  w["width"], w["height"], name="woodscape_fv")


def kitti_rigs(cam: str = "02") -> tuple[Rig, Rig]:
    """(raw camera ``cam`` rig, rectified camera ``cam`` rig), both with KITTI's Velodyne."""
    T_vehicle_from_velo = kitti_T_vehicle_from_velo()
    T_vehicle_from_cam00 = T_vehicle_from_velo @ np.linalg.inv(kitti_T_cam00_from_velo())
    raw = T_vehicle_from_cam00 @ np.linalg.inv(kitti_T_cam02_from_cam00(cam))
    rect = T_vehicle_from_cam00 @ np.linalg.inv(kitti_T_rect_from_cam00(cam))
    return (Rig(kitti_raw_camera(cam), raw, T_vehicle_from_velo),
            Rig(kitti_rect_camera(cam), rect, T_vehicle_from_velo))


def woodscape_T_vehicle_from_cam() -> np.ndarray:
    w = WOODSCAPE_FV
    return rigid(quat_to_matrix(w["quaternion"]), w["translation"])


# a LiDAR for the WoodScape layout (WoodScape has released none), mounted just above and behind the FV
# camera (as KITTI's Velodyne is close to its cameras), so that it sees what the camera sees: a roof
# LiDAR 2.5 m behind and 1.2 m above a bumper camera sees over parked cars the camera cannot see past
WOODSCAPE_LIDAR_POSITION = (3.55, 0.0, 1.0)


def woodscape_rig() -> Rig:
    return Rig(woodscape_camera(), woodscape_T_vehicle_from_cam(),
               rigid(np.eye(3), WOODSCAPE_LIDAR_POSITION))
