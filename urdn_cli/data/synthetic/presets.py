"""Camera presets for ``urdn synth`` and the rigs they are mounted on, with the real calibration numbers.

The KITTI numbers are those of the 2011_09_26 drives: ``calib_cam_to_cam.txt`` and
``calib_velo_to_cam.txt`` as KITTI ships them. They are written in here, so nothing is read from
outside the project at run time. The WoodScape numbers are those of a front-view, FV, calibration.

Frames:

- vehicle: ISO 8855, x forward, y left, z up, origin on the road at z = 0.
- KITTI: the Velodyne frame has the vehicle's axes. Its height above the road puts camera 02 1.65 m
  above the road, as in KITTI's set-up. ``T_cam00_from_velo`` is the real ``calib_velo_to_cam``.
  Camera 02 raw is ``x_02 = R_02·x_00 + T_02``. The rectified camera 02 is
  ``x_rect02 = R_rect_00·x_00 + K⁻¹·P_rect_02[:, 3]``. So ``P_rect_02·R_rect_00·T_cam00_from_velo``
  projects LiDAR points onto the rectified image, as the KITTI devkit does.
- WoodScape: ``T_vehicle_from_cam`` comes from the JSON extrinsic: quaternion x, y, z, w, and translation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...calib._values import from_rt as rigid
from ...calib._values import quat_to_matrix
from ...cameras import Camera
from ...cameras.catalogue import (  # noqa: F401 (the presets' lenses, defined once in the catalogue)
    KITTI_CALIB_TIME,
    KITTI_CAM,
    KITTI_CORNER_DIST,
    WOODSCAPE_FV,
    kitti_raw_camera,
    kitti_rect_camera,
    woodscape_camera,
)

# ---- KITTI 2011_09_26, calib_velo_to_cam.txt (calib_time 15-Mar-2012 11:37:16) ----
KITTI_VELO_CALIB_TIME = "15-Mar-2012 11:37:16"
KITTI_VELO_R = [7.533745e-03, -9.999714e-01, -6.166020e-04, 1.480249e-02, 7.280733e-04, -9.998902e-01,
                9.998621e-01, 7.523790e-03, 1.480755e-02]
KITTI_VELO_T = [-4.069766e-03, -7.631618e-02, -2.717806e-01]
KITTI_CAMERA_HEIGHT = 1.65  # camera 02 above the road, metres

PRESETS = ("kitti", "kitti_rect", "woodscape_fv")


def kitti_T_cam00_from_velo() -> np.ndarray:
    return rigid(KITTI_VELO_R, KITTI_VELO_T)


def kitti_T_cam02_from_cam00(cam: str = "02") -> np.ndarray:
    """Raw camera ``cam`` from camera 00: ``[R_xx | T_xx]``."""
    c = KITTI_CAM[cam]
    return rigid(c["R"], c["T"])


def kitti_T_rect_from_cam00(cam: str = "02") -> np.ndarray:
    """Rectified camera ``cam``'s frame from unrectified camera 00: ``[I | K⁻¹·P[:, 3]]·[R_rect_00 | 0]``."""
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
    """A camera mounted on the vehicle, with ``T_vehicle_from_cam`` ``(4, 4)`` and ``T_vehicle_from_lidar`` ``(4, 4)``.
    """

    camera: Camera
    T_vehicle_from_cam: np.ndarray
    T_vehicle_from_lidar: np.ndarray


def kitti_rigs(cam: str = "02") -> tuple[Rig, Rig]:
    """The raw camera ``cam``'s rig and the rectified camera ``cam``'s rig, both with KITTI's Velodyne."""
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
