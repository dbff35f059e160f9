"""``urdn synth --layout odometry``: sequences rendered through KITTI's rectified cameras.

They are written in the KITTI odometry layout with their ground-truth poses. The loop is
``data/layouts/kitti_odometry.py``'s ``write_synthetic``. This module holds ``camera_matrices``.

Sequence s is ``sequences/%02d``, at 10 Hz by default. It holds ``image_2``, and ``image_3`` with
``--stereo``. ``calib.txt`` holds KITTI's rectified ``P_rect_00..03``, scaled to the render size, and
``Tr = R_rect_00·[R | T]_velo→cam00``. ``times.txt`` holds the capture times from the first frame. The
poses, ``poses/NN.txt``, are camera 0's, as the benchmark's are: ``inv(W_0)·W_i``. Here
``W_i = T_world_from_vehicle(t_i) · T_vehicle_from_cam2 · T_cam2_from_cam0``. Camera 2 sits at
``X_2 = X_0 + K⁻¹·P2[:, 3]``.

The splits are Monodepth2's ``splits/odom``:

- train and val lines of whole sequences: frames with both neighbours, both sides with ``--stereo``;
- each test sequence's ``test_files_NN.txt``: frames 0..N−2, side l, as Monodepth2's ``test_files_09.txt``;
- their union, ``test_files.txt``.
"""

from __future__ import annotations

import numpy as np


def camera_matrices(kitti_cams: dict) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """``({"P0".."P3": (3, 4)}, Tr (3, 4))`` of the scaled KITTI calibration entries ``kitti_cams``."""
    from . import presets as Pr

    P = {f"P{int(c)}": np.asarray(kitti_cams[c]["P_rect"], dtype=np.float64).reshape(3, 4)
         for c in ("00", "01", "02", "03")}
    R_rect = np.eye(4)
    R_rect[:3, :3] = np.asarray(kitti_cams["00"]["R_rect"], dtype=np.float64).reshape(3, 3)
    Tr = (R_rect @ Pr.kitti_T_cam00_from_velo())[:3]
    return P, Tr
