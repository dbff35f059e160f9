"""The trained pose network run along a sequence (``urdn predict --poses``) and scored against ground-truth
poses (``urdn eval --task pose``); the metrics themselves are ``evaluate.odometry``'s.

The pose network sees each pair of consecutive frames (earlier first, at the checkpoint's training size,
resized as training does) and gives ``T_{i+1←i}`` of the camera that took them; the trajectory is their
accumulation ``P_{i+1} = P_i · inv(T_{i+1←i})`` from ``P_0 = I``. For a KITTI odometry sequence
(``sequences/NN``, or its ``image_2``/``image_3`` folder) the motions are carried to camera 0 through
``calib.txt`` (``X_2 = X_0 + K⁻¹·P2[:, 3]``), whose motion the benchmark's ``poses/NN.txt`` are, and the
TUM timestamps are ``times.txt``'s; a plain folder of frames gives camera poses with frame indices as
timestamps. A scale-aware run trains only the translation's direction (training replaces its length by
the odometry displacement, ``train/objective.py``), so with an ego speed (``speed``: a ``speed.csv`` of
``timestamp,speed`` rows on the frames' clock) each step's length is set as training sets it
(``odometry.scale_translations`` of ``odometry.step_displacements``) and the trajectory is metric; without
one the translation is the network's own, whose length was never trained.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data import trajectory_files as TF
from ..errors import UserError
from . import odometry as O

FORMATS = ("kitti", "tum", "both")


@dataclass
class SequenceInput:
    """What a trajectory is predicted from: ``images`` in order, ``times`` (s, one each), the KITTI
    odometry ``root``/``sequence``/``cam`` when the folder is one (else None), ``T_cam0_from_cam``
    (4, 4) to carry the motions to camera 0 (None: keep the camera's own) and the output ``name``."""

    images: list[Path]
    times: np.ndarray
    name: str
    root: Path | None = None
    sequence: int | None = None
    cam: str | None = None
    T_cam0_from_cam: np.ndarray | None = None


def sequence_input(path: Path, side: str = "l") -> SequenceInput:
    """A KITTI odometry sequence folder (``sequences/NN``: ``image_2`` for ``side`` l/2, ``image_3`` for
    r/3), one of its image folders, or any folder of frames (sorted by name). UserError when it holds
    fewer than two frames."""
    from ..data.layouts import kitti_odometry as KO
    from .predict import collect_images

    path = Path(path)
    if not path.is_dir():
        raise UserError("--poses takes a sequence folder (sequences/NN, or a folder of frames)", path)
    found = KO.sequence_folder(path)
    if found is not None:
        root, seq, cam = found
        cam = cam or KO.camera_of(side)
        n = KO.sequence_frames(root, seq, cam)
        if n < 2:
            raise UserError(f"{n} frame(s) named %06d from 000000; a trajectory needs two",
                            KO.image_path(root, seq, cam, 0).parent)
        images = [KO.image_file(KO.image_path(root, seq, cam, i)) for i in range(n)]
        times = KO.read_times(KO.times_path(root, seq))
        if len(times) < n:
            raise UserError(f"{len(times)} timestamps for {n} frames", KO.times_path(root, seq))
        P = KO.read_calib(KO.calib_path(root, seq))[f"P{cam}"]
        return SequenceInput(images, times[:n], f"{seq:02d}", root, seq, cam,
                             np.linalg.inv(KO.T_cam_from_cam0(P)))
    images = collect_images([path])
    if len(images) < 2:
        raise UserError("a trajectory needs at least two frames", path)
    return SequenceInput(images, np.arange(len(images), dtype=np.float64), path.name)


def protected_files(source: SequenceInput) -> list[tuple[str, Path]]:
    """The dataset's files a trajectory must never be written over: the frames, and for a KITTI odometry
    sequence its ``calib.txt``, ``times.txt`` and ground truth ``poses/NN.txt`` (``--out <root>/poses``
    would otherwise replace it)."""
    out = [("IMAGE", p) for p in source.images]
    if source.root is not None:
        from ..data.layouts import kitti_odometry as KO

        out += [("calibration", KO.calib_path(source.root, source.sequence)),
                ("timestamps", KO.times_path(source.root, source.sequence)),
                ("ground-truth poses", KO.poses_path(source.root, source.sequence))]
    return out


def pose_inputs(root: Path, sequence: str) -> dict[str, Path]:
    """What ``urdn eval --task pose`` reads of the dataset (its ``--report`` must not replace it)."""
    from ..data.layouts import kitti_odometry as KO

    text = str(sequence).strip()
    return {"ground-truth poses": KO.poses_path(root, int(text))} if text.isdigit() else {}


def load_pose_network(checkpoint: Path, device="cpu"):
    """(PoseNet in eval mode on ``device``, Checkpoint) of a training checkpoint. UserError when it holds
    no pose network (``model.pt`` keeps the depth network only)."""

    from ..devices import check_device
    from ..nets import PoseNet
    from ..nets.checkpoint import load_checkpoint, load_weights

    check_device(str(device))
    ck = load_checkpoint(checkpoint, "cpu")
    if "pose" not in ck.models:
        raise UserError("the checkpoint has no pose network (model.pt keeps only the depth network; use last.pt "
                        "or an epoch_NNN.pt of the run)", checkpoint)
    camera_input = ck.arch.get("camera_input", "none")
    layers = int(ck.arch.get("pose_layers", 18))
    net = PoseNet(layers, camera_input=camera_input, width=float(ck.arch["width"]))
    load_weights(net, ck.models["pose"], "pose", ck.path)
    net = net.to(device).eval()
    if camera_input != "none":  # a camera-conditioned run: its camera's maps bound, as Checkpoint.depth_net does
        from ..nets.camera_maps import camera_table_maps

        net.bind_camera(camera_table_maps(ck.camera_obj(), ck.size, 1))
    return net, ck


def predict_motions(pose_net, images: list[Path], size: tuple[int, int], batch: int = 8, device="cpu",
                    advance: Callable[[int], None] | None = None) -> np.ndarray:
    """``T_{i+1←i}`` ``(N−1, 4, 4)`` float64 of consecutive frames of ``images`` (files), each pair at
    ``size`` (W, H) as training loads it (``data.dataset.load_image``)."""
    import torch

    from ..data.dataset import load_image
    from ..nets.pose import pose_matrix

    out = []
    prev = None
    with torch.no_grad():
        for s in range(0, len(images), batch):
            frames = [torch.from_numpy(load_image(p, size)) for p in images[s:s + batch]]
            seq = ([prev] if prev is not None else []) + frames
            pairs = [torch.cat([seq[k], seq[k + 1]], 0) for k in range(len(seq) - 1)]
            if pairs:
                aa, tr = pose_net(torch.stack(pairs).to(device))
                out.append(pose_matrix(aa.double().cpu(), tr.double().cpu()).numpy())
            prev = frames[-1]
            if advance is not None:
                advance(len(frames))
    return np.concatenate(out) if out else np.zeros((0, 4, 4))


def read_speed(path: Path, source: SequenceInput) -> np.ndarray:
    """Metres between consecutive frames of ``source`` ``(N−1,)`` from the speed file ``path`` (the frames
    layout's ``speed.csv``: ``timestamp,speed`` rows, s and m/s, on the frames' clock). UserError when the
    source has no timestamps (a plain folder of frames) or the speed does not span them."""
    from ..data.layouts.frames import read_speed_csv

    if source.root is None:
        raise UserError("--speed needs the frames' timestamps: give a KITTI odometry sequence (times.txt)", path)
    rows = read_speed_csv(Path(path))
    try:
        return O.step_displacements(source.times, rows[:, 0], rows[:, 1])
    except ValueError as e:
        raise UserError(f"does not cover the frames: {e}", path) from None


def predict_trajectory(checkpoint: Path, source: SequenceInput, batch: int = 8, device="cpu",
                       advance: Callable[[int], None] | None = None,
                       displacements: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """Camera-to-world poses ``(N, 4, 4)`` of ``source`` (camera 0's for a KITTI odometry sequence) and a
    summary: checkpoint, size, frame, scale_ambiguous, metric, warnings (the sequence's camera against
    training's). ``displacements`` ``(N−1,)`` m: each step's translation length (``read_speed``)."""
    from .predict import calibration_warning

    net, ck = load_pose_network(checkpoint, device)
    warnings = []
    if source.root is not None:
        from ..data.layouts import kitti_odometry as KO

        given = KO.camera(source.root, source.sequence, source.cam)
        _, w = calibration_warning(ck.camera_obj(), given, KO.calib_path(source.root, source.sequence))
        warnings += [w] if w else []
    motions = predict_motions(net, source.images, ck.size, batch, device, advance)
    if displacements is not None:  # in the camera's own frame, as training scales them
        motions = O.scale_translations(motions, displacements)
    if source.T_cam0_from_cam is not None:
        motions = O.change_frame(motions, source.T_cam0_from_cam)
    frame = "camera 0 (KITTI odometry poses)" if source.T_cam0_from_cam is not None else "the images' camera"
    if not ck.scale_ambiguous and displacements is None:
        warnings.append("the translation is the pose network's own length: a scale-aware run trains only its "
                        "direction (training scales it to the odometry displacement); give --speed for a metric "
                        "trajectory, or compare the aligned ATE")
    return O.accumulate(motions), {"checkpoint": str(checkpoint), "size": list(ck.size), "frame": frame,
                                   "scale_ambiguous": bool(ck.scale_ambiguous), "frames": len(source.images),
                                   "metric": displacements is not None, "warnings": warnings}


def write_trajectory(out: Path, name: str, poses: np.ndarray, times: np.ndarray, fmt: str = "both") -> list[str]:
    """``out/<name>.txt`` (KITTI) and/or ``out/<name>.tum.txt`` (TUM), each written atomically; the paths."""
    from ..fsutil import atomic_path, new_folder

    if fmt not in FORMATS:
        raise UserError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    texts = {}
    if fmt in ("kitti", "both"):
        texts[Path(out) / f"{name}.txt"] = TF.kitti_poses_text(poses)
    if fmt in ("tum", "both"):
        texts[Path(out) / f"{name}.tum.txt"] = TF.tum_text(poses, times)
    import contextlib

    with new_folder(out), contextlib.ExitStack() as staged:
        for p, text in texts.items():
            staged.enter_context(atomic_path(p, suffix=".txt")).write_text(text)
    return [str(p) for p in texts]


def evaluate_pose(root: Path, sequence: str | int, predictions: Path | None = None, checkpoint: Path | None = None,
                  side: str = "l", batch: int = 8, device: str = "cpu", lengths=O.KITTI_LENGTHS) -> dict:
    """The ``urdn eval --task pose`` report of KITTI odometry sequence ``sequence`` under ``root``: a
    trajectory file (KITTI or TUM, camera 0's poses, one per frame) or a checkpoint run on the sequence,
    against ``poses/NN.txt`` (``odometry.evaluate_trajectory``)."""
    from ..data.layouts import kitti_odometry as KO

    if (predictions is None) == (checkpoint is None):
        raise UserError("--task pose: give --predictions TRAJECTORY or --checkpoint CKPT (one of them)")
    text = str(sequence).strip()
    if not text.isdigit():
        raise UserError(f"--sequence must be a KITTI odometry sequence number (09, 10, ...), got {text!r}")
    seq = int(text)
    root = Path(root)
    gt_path = KO.poses_path(root, seq)
    gt = KO.read_poses(gt_path)
    warnings: list[str] = []
    if checkpoint is not None:
        src = sequence_input(KO.sequence_dir(root, seq), side)
        pred, info = predict_trajectory(checkpoint, src, batch, device)
        warnings += info["warnings"]
        source = {"checkpoint": str(checkpoint), "frame": info["frame"]}
    else:
        pred, _ = TF.read_trajectory(predictions)
        source = {"predictions": str(predictions)}
    where = predictions if predictions is not None else checkpoint
    if len(pred) != len(gt):
        raise UserError(f"{len(pred)} poses for the {len(gt)} frames of {gt_path}", where)
    fps = 10.0
    tp = KO.times_path(root, seq)
    if tp.is_file():
        t = KO.read_times(tp)
        if len(t) > 1 and t[-1] > t[0]:
            fps = (len(t) - 1) / (t[-1] - t[0])
    rep = O.evaluate_trajectory(gt, pred, lengths=lengths, fps=fps)
    if rep["kitti"]["segments"] == 0:
        warnings.append(f"the sequence is {rep['length_m']:.1f} m long: no segment of {min(lengths):g} m or more "
                        "for KITTI's t_err / r_err")
    return {"task": "pose", "sequence": f"{seq:02d}", "ground_truth": str(gt_path), **source,
            "protocol": {"ate": "Monodepth2 evaluate_pose.py: 5-frame snippets, first positions matched, "
                                "least-squares scale (ate) or none (ate_metric), sqrt(sum of squares)/n",
                         "kitti": "KITTI odometry devkit: segments of 100..800 m from every 10th frame; t_err %, "
                                  "r_err deg/100 m"},
            **rep, "warnings": warnings}
