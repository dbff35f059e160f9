"""Visual odometry metrics. Pure functions, no paths.

Poses are camera-to-world ``(N, 4, 4)`` float64, in metres. ``P_i`` takes points of camera i into the
frame of the sequence's camera 0. The relative motion from frame ``i−1`` to frame ``i`` is
``T_{i←i−1} = inv(inv(P_{i−1}) · P_i)``. It takes points of frame i−1 into frame i, as the pose
network's ``T_{later←earlier}`` does.

- ``snippet_ates`` is Monodepth2's ``evaluate_pose.py``, from SfMLearner. For every frame i it takes the
  snippet of the next ``track_length − 1`` motions, each composed as ``dump_xyz`` does. The first
  positions are matched. With ``align=True`` the prediction is scaled by the least-squares factor
  ``s = Σ gt·pred / Σ pred²``. ``align=False`` keeps ``s = 1``: urdn's translations are meant to be
  metric. The error is ``sqrt(Σ ‖s·pred − gt‖²) / n``, sic. That is the root of the *sum* over the n
  positions, divided by n, as Monodepth2 computes it. It is not an RMSE.
- ``kitti_errors`` is the KITTI odometry devkit's ``calcSequenceErrors``. It starts from every 10th
  frame. For each segment length L of 100, 200, …, 800 m of ground-truth path, it takes the first
  frame whose distance exceeds the start's by more than L. The error pose is ``inv(ΔP_pred) · ΔP_gt``.
  The rotation error is ``acos(clip((tr R − 1)/2)) / L``. The translation error is ``‖t‖ / L``.
  ``kitti_summary`` averages both over all segments. It gives t_err in % and r_err in °/100 m, as the
  devkit reports.

``data/trajectory_files.py`` reads and writes the trajectory files: KITTI ``poses/NN.txt`` and TUM.
"""

from __future__ import annotations

import math

import numpy as np

from ..data.trajectory_files import homogeneous

#: the KITTI devkit's segment lengths (metres) and frame step
KITTI_LENGTHS = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
KITTI_STEP = 10
TRACK_LENGTH = 5


def relative_motions(poses: np.ndarray) -> np.ndarray:
    """Camera-to-world ``(N, 4, 4)`` -> ``T_{i←i−1}`` ``(N−1, 4, 4)``, Monodepth2's ``gt_local_poses``."""
    P = homogeneous(poses)
    return np.stack([np.linalg.inv(np.linalg.inv(P[i - 1]) @ P[i]) for i in range(1, len(P))]) if len(P) > 1 \
        else np.zeros((0, 4, 4))


def accumulate(motions: np.ndarray) -> np.ndarray:
    """``T_{i←i−1}`` ``(N−1, 4, 4)`` -> camera-to-world ``(N, 4, 4)`` with ``P_0 = I``.

    ``P_i = P_{i−1} · inv(T_{i←i−1})``. It is the inverse of ``relative_motions``.
    """
    out = [np.eye(4)]
    for T in np.asarray(motions, dtype=np.float64):
        out.append(out[-1] @ np.linalg.inv(T))
    return np.stack(out)


def change_frame(motions: np.ndarray, T_b_from_a: np.ndarray) -> np.ndarray:
    """The motions ``T^a_{i←i−1}`` ``(M, 4, 4)`` of a camera a, as those of a camera b rigid with it.

    Camera b is mounted so that ``X_b = T_b_from_a · X_a``. Then ``T^b = T_b_from_a · T^a · inv(T_b_from_a)``.
    """
    T = np.asarray(T_b_from_a, dtype=np.float64)
    return np.einsum("ij,njk,kl->nil", T, np.asarray(motions, dtype=np.float64), np.linalg.inv(T))


def step_displacements(times: np.ndarray, speed_t: np.ndarray, speed_v: np.ndarray) -> np.ndarray:
    """Metres travelled between consecutive frames, ``(N−1,)``, from an ego speed.

    ``times`` are the frame times, ``(N,)`` s. ``speed_v`` ``(M,)`` m/s is sampled at ``speed_t`` ``(M,)`` s
    and interpolated linearly. Each step is ``½·(v(t_i) + v(t_{i+1}))·(t_{i+1} − t_i)``. Training scales
    its translations by the same rule, in ``data/kitti.py``. ValueError when a frame time lies outside the
    speed's span.
    """
    t = np.asarray(times, dtype=np.float64)
    st, sv = np.asarray(speed_t, dtype=np.float64), np.asarray(speed_v, dtype=np.float64)
    if len(t) and (t.min() < st.min() - 1e-9 or t.max() > st.max() + 1e-9):
        raise ValueError(f"the frames span {t.min():.3f}–{t.max():.3f} s, the speed {st.min():.3f}–{st.max():.3f} s")
    v = np.interp(t, st, sv)
    return 0.5 * (v[:-1] + v[1:]) * np.diff(t)


def scale_translations(motions: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Motions ``(M, 4, 4)`` with each translation's length set to ``lengths`` ``(M,)`` m.

    The direction and the rotation are kept. A scale-aware run trains this: the network gives the
    direction, the odometry the length. A zero translation stays zero.
    """
    out = np.array(motions, dtype=np.float64, copy=True)
    t = out[:, :3, 3]
    norm = np.linalg.norm(t, axis=1)
    scale = np.divide(np.asarray(lengths, dtype=np.float64), norm, out=np.zeros_like(norm), where=norm > 1e-12)
    out[:, :3, 3] = t * scale[:, None]
    return out


# ---------------------------------------------------------------- Monodepth2's snippet ATE
def _snippet_xyz(motions: np.ndarray) -> np.ndarray:
    """``dump_xyz``: positions ``(len + 1, 3)`` of ``cam_to_world = cam_to_world · T`` from identity."""
    c = np.eye(4)
    xyz = [c[:3, 3].copy()]
    for T in motions:
        c = c @ T
        xyz.append(c[:3, 3].copy())
    return np.array(xyz)


def snippet_ate(gt_xyz: np.ndarray, pred_xyz: np.ndarray, align: bool = True) -> float:
    """One snippet's error, Monodepth2's ``compute_ate``: ``sqrt(Σ‖s·p − g‖²) / n``.

    Positions are ``(n, 3)``, in metres. The first positions are matched. With ``align`` the prediction
    is scaled by the least-squares factor.
    """
    g = np.asarray(gt_xyz, dtype=np.float64)
    p = np.asarray(pred_xyz, dtype=np.float64) + (g[0] - pred_xyz[0])[None, :]
    if align:
        den = float(np.sum(p ** 2))
        scale = float(np.sum(g * p)) / den if den > 0 else 1.0
    else:
        scale = 1.0
    return float(np.sqrt(np.sum((p * scale - g) ** 2)) / g.shape[0])


def snippet_ates(gt_motions: np.ndarray, pred_motions: np.ndarray, track_length: int = TRACK_LENGTH,
                 align: bool = True) -> np.ndarray:
    """The error of every snippet, ``(M,)``.

    For i in ``0..M−1`` the snippet is the motions ``[i, i + track_length − 1)``. Snippets are shorter at
    the end, as Monodepth2's loop over ``num_frames − 1`` starts them. Each motion is a ``T_{i←i−1}``
    ``(M, 4, 4)``. ValueError when the counts differ.
    """
    g = np.asarray(gt_motions, dtype=np.float64)
    p = np.asarray(pred_motions, dtype=np.float64)
    if g.shape != p.shape:
        raise ValueError(f"{len(p)} predicted motions for {len(g)} ground-truth ones")
    k = track_length - 1
    return np.array([snippet_ate(_snippet_xyz(g[i:i + k]), _snippet_xyz(p[i:i + k]), align) for i in range(len(g))])


# ---------------------------------------------------------------- the KITTI devkit's errors
def trajectory_distances(poses: np.ndarray) -> np.ndarray:
    """Path length in metres from frame 0 to each frame, ``(N,)``."""
    t = homogeneous(poses)[:, :3, 3]
    steps = np.linalg.norm(np.diff(t, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def _last_frame(dist: np.ndarray, first: int, length: float) -> int:
    idx = np.nonzero(dist[first:] > dist[first] + length)[0]
    return int(first + idx[0]) if len(idx) else -1


def kitti_errors(gt_poses: np.ndarray, pred_poses: np.ndarray, lengths=KITTI_LENGTHS, step: int = KITTI_STEP,
                 fps: float = 10.0) -> list[dict]:
    """The devkit's segment errors: one dict per first frame and length.

    Each holds ``first``, ``length`` in m, ``r_err`` in rad/m, ``t_err`` in m/m and ``speed`` in m/s. The
    speed is the devkit's ``len / (0.1 · frames)`` at ``fps`` = 10. Poses are camera-to-world, N each.
    ValueError when the counts differ.
    """
    G, P = homogeneous(gt_poses), homogeneous(pred_poses)
    if len(G) != len(P):
        raise ValueError(f"{len(P)} predicted poses for {len(G)} ground-truth ones")
    dist = trajectory_distances(G)
    out = []
    for first in range(0, len(G), step):
        for length in lengths:
            last = _last_frame(dist, first, float(length))
            if last < 0:
                continue
            dg = np.linalg.inv(G[first]) @ G[last]
            dp = np.linalg.inv(P[first]) @ P[last]
            E = np.linalg.inv(dp) @ dg
            d = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
            r = math.acos(max(min(d, 1.0), -1.0))
            t = float(np.linalg.norm(E[:3, 3]))
            out.append({"first": first, "length": float(length), "r_err": r / length, "t_err": t / length,
                        "speed": length / ((last - first + 1) / fps)})
    return out


def kitti_summary(errors: list[dict]) -> dict:
    """The mean over every segment: ``t_err`` in %, ``r_err`` in °/100 m, and ``segments``.

    Values are None without segments: a sequence shorter than the shortest length has none.
    """
    if not errors:
        return {"t_err": None, "r_err": None, "segments": 0}
    t = float(np.mean([e["t_err"] for e in errors]))
    r = float(np.mean([e["r_err"] for e in errors]))
    return {"t_err": 100.0 * t, "r_err": r * 180.0 / math.pi * 100.0, "segments": len(errors)}


def evaluate_trajectory(gt_poses: np.ndarray, pred_poses: np.ndarray, track_length: int = TRACK_LENGTH,
                        lengths=KITTI_LENGTHS, fps: float = 10.0) -> dict:
    """Every number ``urdn eval --task pose`` reports for one sequence. Poses are camera-to-world, N each.

    - ``ate``: Monodepth2's error, scale-aligned, as mean and std in metres over ``snippets``;
    - ``ate_metric``: the same without alignment;
    - ``kitti``: ``kitti_summary``;
    - ``length_m``: the ground-truth path length;
    - ``scale``: the median over snippets of the least-squares factor. It is 1 for a metric prediction.
    """
    G, P = homogeneous(gt_poses), homogeneous(pred_poses)
    if len(G) != len(P):
        raise ValueError(f"{len(P)} predicted poses for {len(G)} ground-truth ones")
    if len(G) < 2:
        raise ValueError("a trajectory needs at least two poses")
    gm, pm = relative_motions(G), relative_motions(P)
    aligned = snippet_ates(gm, pm, track_length, True)
    metric = snippet_ates(gm, pm, track_length, False)
    k = track_length - 1
    scales = []
    for i in range(len(gm)):
        g, p = _snippet_xyz(gm[i:i + k]), _snippet_xyz(pm[i:i + k])
        den = float(np.sum(p ** 2))
        if den > 0:
            scales.append(float(np.sum(g * p)) / den)
    return {"frames": len(G), "snippets": len(gm), "track_length": track_length,
            "ate": {"mean": float(aligned.mean()), "std": float(aligned.std())},
            "ate_metric": {"mean": float(metric.mean()), "std": float(metric.std())},
            "scale": float(np.median(scales)) if scales else None,
            "kitti": kitti_summary(kitti_errors(G, P, lengths, fps=fps)),
            "length_m": float(trajectory_distances(G)[-1])}
