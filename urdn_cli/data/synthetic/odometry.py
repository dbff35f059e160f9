"""``urdn synth --layout odometry``: sequences rendered through KITTI's rectified cameras and written in the
KITTI odometry layout (``data/layouts/kitti_odometry.py``) with their ground-truth poses.

Sequence s is ``sequences/%02d`` (``image_2``, and ``image_3`` with ``--stereo``), at 10 Hz by default;
``calib.txt`` holds KITTI's rectified ``P_rect_00..03`` scaled to the render size and
``Tr = R_rect_00·[R | T]_velo→cam00``; ``times.txt`` the capture times from the first frame. The poses
(``poses/NN.txt``) are camera 0's, as the benchmark's: ``inv(W_0)·W_i`` with ``W_i = T_world_from_vehicle(t_i)
· T_vehicle_from_cam2 · T_cam2_from_cam0`` (camera 2 sits at ``X_2 = X_0 + K⁻¹·P2[:, 3]``). Splits:
Monodepth2's ``splits/odom``: train and val lines (frames with both neighbours; both sides with
``--stereo``) of whole sequences, the test sequences' ``test_files_NN.txt`` (frames 0..N−2, side l, as
Monodepth2's ``test_files_09.txt``) and their union ``test_files.txt``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def camera_matrices(kitti_cams: dict) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """({"P0".."P3": (3, 4)}, Tr (3, 4)) of the scaled KITTI calibration entries ``kitti_cams``."""
    from . import presets as Pr

    P = {f"P{int(c)}": np.asarray(kitti_cams[c]["P_rect"], dtype=np.float64).reshape(3, 4)
         for c in ("00", "01", "02", "03")}
    R_rect = np.eye(4)
    R_rect[:3, :3] = np.asarray(kitti_cams["00"]["R_rect"], dtype=np.float64).reshape(3, 3)
    Tr = (R_rect @ Pr.kitti_T_cam00_from_velo())[:3]
    return P, Tr


def write(opts, setup, root: Path, progress) -> dict:
    """Render ``opts.sequences`` × ``opts.frames`` frames of each camera and write the layout under ``root``.
    ``setup``: ``writer.make_setup(opts, "kitti")`` (its rectified rigs). Returns the summary."""
    from ..layouts.kitti_odometry import T_cam_from_cam0, Writer, calib_text, split_line
    from .parallel import ahead
    from .render import CameraRenderer
    from .writer import SyntheticSequence, split_sequences

    rigs = {"2": setup.rect}
    if setup.right is not None:
        rigs["3"] = setup.right[1]
    P, Tr = camera_matrices(setup.kitti_cams)
    text = calib_text(P, Tr)
    T_vehicle_from_cam0 = setup.rect.T_vehicle_from_cam @ T_cam_from_cam0(P["P2"])
    renderers = {c: CameraRenderer(r.camera, r.T_vehicle_from_cam, opts.antialias, device=opts.device)
                 for c, r in rigs.items()}
    out_writer = Writer(root)
    N = opts.frames
    total, done = opts.sequences * N * len(rigs), 0
    split_of = split_sequences(opts.sequences)
    lines: dict[str, list[str]] = {k: [] for k in split_of}
    tests: dict[int, list[str]] = {}
    lengths = []
    for s in range(opts.sequences):
        seq = SyntheticSequence(opts, s, 0, N - 1)
        out_writer.sequence(s, text, seq.times - seq.times[0], tuple(rigs))
        for c, r in renderers.items():
            frames = ahead(lambda i, r=r, q=seq: r.render(q.world, float(q.times[i]), q.pose(i), threads=1), range(N))
            for i, frame in enumerate(frames):
                out_writer.frame(s, c, i, frame.rgb, frame.depth)
                done += 1
                if progress:
                    progress(done, total)
        W = np.stack([seq.pose(i) @ T_vehicle_from_cam0 for i in range(N)])
        poses = np.linalg.inv(W[0])[None] @ W
        poses[0] = np.eye(4)  # exactly, as the benchmark writes frame 0
        out_writer.poses(s, poses)
        lengths.append(float(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).sum()))
        for kind, seqs in split_of.items():
            if s not in seqs:
                continue
            if kind == "test":
                tests[s] = [split_line(s, f, "l") for f in range(N - 1)]
                lines[kind] += tests[s]
            else:
                sides = ("l", "r") if "3" in rigs else ("l",)
                lines[kind] += [split_line(s, f, side) for f in range(1, N - 1) for side in sides]
    out_writer.splits(lines, tests)
    return {"sequences": opts.sequences, "frames": N, "camera": setup.rect.camera.to_dict(), "split": "odom",
            "splits": {k: len(v) for k, v in lines.items()}, "rendered": done,
            "test_sequences": [f"{s:02d}" for s in tests], "path_m": [round(v, 3) for v in lengths]}
