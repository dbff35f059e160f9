"""The KITTI odometry layout: every path it holds, how it is read and how it is written.

It is the odometry benchmark's download, with Monodepth2's ``odom`` split. Split lines are
Monodepth2's ``<sequence> <frame> <side>``, e.g. ``9 0 l``. The sequence is a plain integer. Side
``l`` or ``2`` is ``image_2``; ``r`` or ``3`` is ``image_3``. This is the one module that knows where
the odometry benchmark keeps its files. ``data_odometry_color``, ``_calib`` and ``_poses`` are
unpacked into one root, as their zips do::

    sequences/NN/image_2/%06d.png, image_3/%06d.png      rectified colour frames (or .jpg copies)
    sequences/NN/calib.txt                               P0..P3 (3×4 rectified projections), Tr (velo→cam0)
    sequences/NN/times.txt                               one timestamp a frame, seconds from the start
    sequences/NN/dense_depth/image_X/%06d.npy            (urdn synth's extra: z-depth, metres)
    poses/NN.txt                                         ground truth, sequences 00-10: the 3×4
                                                         camera-0-to-world pose of each frame (row-major)

The frames are rectified. The camera of ``image_2`` is the pinhole of ``P2``: ``rectilinear``, at the
images' size. ``raw`` is unused: the benchmark ships no distorted frames. Camera 2 sits at
``X_2 = X_0 + K⁻¹·P2[:, 3]`` of camera 0, whose motion the poses are: ``T_cam_from_cam0``. Where a
sequence has its poses, a sample's displacements are the camera-0 path lengths between its frames.
The poses come from KITTI's GPS/INS, as the raw drives' OXTS do. Without them there is no odometry: NaN.

Reading: ``detect``, ``frame_paths``, ``samples``, ``calibration_key``, ``read_calib``, ``camera``,
``read_times``, ``read_poses`` and ``sequence_frames``. Writing: ``Writer``, used by
``urdn synth --layout odometry``. It writes a sequence's calibration, times and frames, the poses,
and Monodepth2's ``splits/odom`` files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...cameras import Camera
from ...errors import UserError
from ..dataset import Sample, _missing, _raise_missing, image_file
from ..paths import FramePaths, _opt
from ..split_files import SplitLine
from . import Synthesis, _io, _lines

NAME = "odometry"
WRITER = "odometry"
#: why urdn eval scores no depth here (Layout.no_depth_eval): Monodepth2 scores only poses on it
NO_DEPTH_EVAL = ("a KITTI odometry dataset: urdn eval scores depth on KITTI raw, WoodScape and frames layouts; "
                 "score its trajectories with --task pose --sequence NN")

SEQUENCES = "sequences"
POSES = "poses"
CALIB = "calib.txt"
TIMES = "times.txt"
SPLIT = "odom"
#: side letter -> camera ("2" image_2 left, "3" image_3 right)
SIDES = {"l": "2", "r": "3", "2": "2", "3": "3"}


# ---------------------------------------------------------------- paths
def sequence_dir(root: Path, seq: int) -> Path:
    """``sequences/NN``."""
    return Path(root) / SEQUENCES / f"{int(seq):02d}"


def image_path(root: Path, seq: int, cam: str, frame: int) -> Path:
    """``sequences/NN/image_X/%06d.png``, for ``cam`` "2" or "3"."""
    return sequence_dir(root, seq) / f"image_{cam}" / f"{int(frame):06d}.png"


def dense_path(root: Path, seq: int, cam: str, frame: int) -> Path:
    """``sequences/NN/dense_depth/image_X/%06d.npy``: urdn synth's dense z-depth."""
    return sequence_dir(root, seq) / "dense_depth" / f"image_{cam}" / f"{int(frame):06d}.npy"


def calib_path(root: Path, seq: int) -> Path:
    return sequence_dir(root, seq) / CALIB


def times_path(root: Path, seq: int) -> Path:
    return sequence_dir(root, seq) / TIMES


def poses_path(root: Path, seq: int) -> Path:
    """``poses/NN.txt``, beside ``sequences/``."""
    return Path(root) / POSES / f"{int(seq):02d}.txt"


def split_line(seq: int, frame: int, side: str = "l") -> str:
    """Monodepth2's odom split line: ``9 0 l``."""
    return f"{int(seq)} {int(frame)} {side}"


LINE_SYNTAX = "'<sequence> <frame> <l|r|2|3>'"


def parse_line(text: str) -> SplitLine | None:
    """Monodepth2's ``<sequence> <frame> <side>`` -> SplitLine, or None when not in that syntax.

    ValueError for a bad side or frame. ``sequence_of`` checks the sequence where it is used.
    """
    return _lines.parse(text)


def format_line(line: SplitLine) -> str:
    """``<sequence> %010d <side>``: the line as reports and caches name it. The split files hold ``9 0 l``."""
    return _lines.text(line)


def test_split_path(root: Path, seq: int) -> Path:
    """``splits/odom/test_files_NN.txt``: Monodepth2's name for a sequence's pose test lines."""
    return Path(root) / "splits" / SPLIT / f"test_files_{int(seq):02d}.txt"


def sequence_of(line: SplitLine) -> int:
    """The sequence number of a split line, its first field. UserError when it is not an integer."""
    if not line.folder.isdigit():
        raise UserError(f"KITTI odometry split lines start with a sequence number, got {line.folder!r}")
    return int(line.folder)


def camera_of(side: str) -> str:
    """"2" or "3" for a side letter: l or 2, r or 3."""
    if side not in SIDES:
        raise UserError(f"side must be l, r, 2 or 3, got {side!r}")
    return SIDES[side]


# ---------------------------------------------------------------- reading
def detect(root: Path) -> bool:
    """``sequences/NN/calib.txt`` is there."""
    seqs = Path(root) / SEQUENCES
    return seqs.is_dir() and any((d / CALIB).is_file() for d in seqs.iterdir() if d.is_dir())


def read_calib(path: Path) -> dict[str, np.ndarray]:
    """``calib.txt`` -> ``{"P0".."P3": (3, 4), "Tr": (3, 4)}``; Tr when present. UserError naming the file."""
    from ...calib.kitti import parse
    from ...inputs import read_text_or_fail

    path = Path(path)
    text = read_text_or_fail(path, "calibration file", "calibration")
    raw = parse(text, path)
    out = {}
    for key in ("P0", "P1", "P2", "P3", "Tr"):
        if key not in raw:
            if key == "Tr":
                continue
            raise UserError(f"no {key} (KITTI odometry calib.txt holds P0..P3)", path)
        try:
            vals = np.array([float(v) for v in raw[key].split()], dtype=np.float64)
        except ValueError:
            raise UserError(f"{key}: not numbers", path) from None
        if vals.size != 12 or not np.isfinite(vals).all():
            raise UserError(f"{key}: expected 12 finite numbers, got {vals.size}", path)
        out[key] = vals.reshape(3, 4)
    return out


def T_cam_from_cam0(P: np.ndarray) -> np.ndarray:
    """The rectified camera of projection ``P`` ``(3, 4)`` from camera 0, ``(4, 4)``: ``X = X_0 + K⁻¹·P[:, 3]``."""
    T = np.eye(4)
    T[:3, 3] = np.linalg.solve(np.asarray(P, dtype=np.float64)[:, :3], np.asarray(P, dtype=np.float64)[:, 3])
    return T


def image_size(path: Path) -> tuple[int, int]:
    """``(W, H)`` from the image's header, by ``images.image_size``: bounded, no pixel decoded.

    UserError when unreadable.
    """
    from ...images import image_size as header_size

    path = Path(path)
    if not path.exists():
        raise UserError("image not found", path)
    return header_size(path)


def camera(root: Path, seq: int, cam: str = "2") -> Camera:
    """The rectified pinhole of ``image_<cam>``, from ``P<cam>``, at the size of the sequence's first frame."""
    P = read_calib(calib_path(root, seq))[f"P{cam}"]
    W, H = image_size(image_file(image_path(root, seq, cam, 0)))
    return Camera("rectilinear", dict(fx=float(P[0, 0]), fy=float(P[1, 1]), cx=float(P[0, 2]), cy=float(P[1, 2])),
                  int(W), int(H), name=f"kitti_odometry_{int(seq):02d}_{cam}")


def read_times(path: Path) -> np.ndarray:
    """``times.txt`` -> seconds ``(N,)``. UserError naming the file and line."""
    from ...inputs import read_text_or_fail

    path = Path(path)
    lines = read_text_or_fail(path, "timestamps file", "timestamps").splitlines()
    out = []
    for n, s in enumerate(lines, 1):
        if not s.strip():
            continue
        try:
            out.append(float(s))
        except ValueError:
            raise UserError(f"line {n}: not a number of seconds", path) from None
    return np.array(out, dtype=np.float64)


def read_poses(path: Path) -> np.ndarray:
    """``poses/NN.txt`` -> camera-0-to-world ``(N, 4, 4)``, by ``data.trajectory_files.read_trajectory`` in KITTI form.
    """
    from ..trajectory_files import read_trajectory

    if not Path(path).is_file():
        raise UserError("ground-truth poses not found (KITTI ships them for sequences 00-10)", path)
    P, stamps = read_trajectory(path)
    if stamps is not None:
        raise UserError("expected KITTI's 12 numbers a line, got a TUM trajectory", path)
    return P


def sequence_folder(path: Path) -> tuple[Path, int, str | None] | None:
    """``(root, sequence, camera or None)`` when ``path`` is a sequence folder; None for any other folder.

    A sequence folder is ``<root>/sequences/NN`` with its ``calib.txt``, or its ``image_2`` or ``image_3``.
    """
    path, cam = Path(path), None
    if path.name in ("image_2", "image_3"):
        path, cam = path.parent, path.name[-1]
    if (path / CALIB).is_file() and path.parent.name == SEQUENCES and path.name.isdigit():
        return path.parent.parent, int(path.name), cam
    return None


def sequence_frames(root: Path, seq: int, cam: str = "2") -> int:
    """How many frames ``image_<cam>`` of the sequence holds: ``%06d`` names from 0 without a gap."""
    n = 0
    while image_file(image_path(root, seq, cam, n)).is_file():
        n += 1
    return n


def frame_paths(root: Path, line: SplitLine, raw: bool = True) -> FramePaths:
    """The files of one line. ``raw`` is unused: the frames are rectified."""
    seq, cam = sequence_of(line), camera_of(line.side)
    return FramePaths(image=image_file(image_path(root, seq, cam, line.frame)), velodyne=None,
                      dense_depth=_opt(dense_path(root, seq, cam, line.frame)), dense_distance=None,
                      improved_gt=None, calib_dir=calib_path(root, seq), camera_id=f"0{cam}")


def calibration_file(fp: FramePaths) -> Path:
    """The sequence's ``calib.txt``, with its ``P2`` and ``P3``. ``camera`` builds the Camera."""
    return Path(fp.calib_dir)


def calibration_key(line: SplitLine, fp: FramePaths) -> str:
    """``<NN>/image_<X>``: each sequence and camera is its own calibration."""
    return f"{sequence_of(line):02d}/image_{camera_of(line.side)}"


def samples(root: Path, lines: list[SplitLine], raw: bool, train: bool, min_speed: float, crops=None):
    """Samples of odom split lines: frames t−1, t and t+1 of ``image_2`` or ``image_3``.

    Every file is checked up front: calibration, timestamps and the three images. Displacements come
    from ``poses/NN.txt`` where the sequence has it; else they are NaN. ``raw`` and ``crops`` are unused.
    Returns ``(samples, cameras by key, all have odometry)``. The key is ``<NN>/<cam>/rect``.
    """
    root = Path(root)
    missing: list[tuple[str, str, str]] = []
    prelim = []
    for ln in lines:
        seq, cam = sequence_of(ln), camera_of(ln.side)
        need = [(calib_path(root, seq), "calibration"), (times_path(root, seq), "timestamps")]
        need += [(image_file(image_path(root, seq, cam, f)), "image") for f in (ln.frame - 1, ln.frame, ln.frame + 1)]
        bad = [(str(p), what, str_line(ln)) for p, what in need if _missing([p])]
        missing += bad
        if not bad:
            prelim.append((ln, seq, cam))
    _raise_missing(missing)
    poses: dict[int, np.ndarray | None] = {}
    times: dict[int, np.ndarray] = {}
    cams: dict[str, Camera] = {}
    out, all_odometry = [], True
    for ln, seq, cam in prelim:
        if seq not in poses:
            p = poses_path(root, seq)
            poses[seq] = read_poses(p) if p.is_file() else None
            times[seq] = read_times(times_path(root, seq))
        P, ts = poses[seq], times[seq]
        if P is not None and ln.frame + 1 < len(P) and ln.frame + 1 < len(ts):
            t = P[ln.frame - 1:ln.frame + 2, :3, 3]
            disp = np.linalg.norm(np.diff(t, axis=0), axis=1).astype(np.float32)
            dt = float(ts[ln.frame + 1] - ts[ln.frame - 1])
            speed = float(disp.sum() / dt) if dt > 0 else 0.0
            if train and speed < min_speed:
                continue
        else:
            disp, all_odometry = np.full(2, np.nan, dtype=np.float32), False
        key = f"{seq:02d}/{cam}/rect"
        if key not in cams:
            cams[key] = camera(root, seq, cam)
        out.append(Sample(ln, tuple(image_file(image_path(root, seq, cam, f))
                                    for f in (ln.frame - 1, ln.frame, ln.frame + 1)), disp, None, key))
    return out, cams, all_odometry


def str_line(line: SplitLine) -> str:
    """The line as Monodepth2 writes it, e.g. ``9 12 l``."""
    return f"{line.folder} {line.frame} {line.side}"


# ---------------------------------------------------------------- writing
def calib_text(P: dict[str, np.ndarray], Tr: np.ndarray | None = None) -> str:
    """``calib.txt`` as the benchmark writes it: ``P0:`` .. ``P3:`` and ``Tr:``, 12 numbers each, ``%.12e``."""
    keys = ["P0", "P1", "P2", "P3"] + (["Tr"] if Tr is not None else [])
    mats = {**P, **({"Tr": Tr} if Tr is not None else {})}
    return "".join(f"{k}: " + " ".join(f"{v:.12e}" for v in np.asarray(mats[k], dtype=np.float64).reshape(-1)[:12])
                   + "\n" for k in keys)


def times_text(seconds) -> str:
    """``times.txt``: one ``%e`` number of seconds a line."""
    return "".join(f"{float(t):e}\n" for t in seconds)


class Writer:
    """Writes a KITTI odometry tree under ``root``.

    ``sequence`` writes its calibration, times and image folders. ``frame``, ``poses`` and ``splits``
    write the rest.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def sequence(self, seq: int, calib: str, seconds, cams=("2",)) -> Path:
        """Make ``sequences/NN`` with ``calib.txt``, ``times.txt`` and, per camera of ``cams``, ``image_X/``.

        ``calib.txt`` is ``calib_text``. Each camera also gets ``dense_depth/image_X/``.
        """
        d = sequence_dir(self.root, seq)
        for c in cams:
            image_path(self.root, seq, c, 0).parent.mkdir(parents=True)
            dense_path(self.root, seq, c, 0).parent.mkdir(parents=True)
        (d / CALIB).write_text(calib)
        (d / TIMES).write_text(times_text(seconds))
        return d

    def frame(self, seq: int, cam: str, frame: int, rgb: np.ndarray, depth: np.ndarray | None = None) -> None:
        """Frame ``frame`` of ``image_<cam>``: RGB float ``(H, W, 3)`` in ``[0, 1]``, and its dense z-depth ``(H, W)``
        m.
        """
        _io.write_png(image_path(self.root, seq, cam, frame), rgb)
        if depth is not None:
            np.save(dense_path(self.root, seq, cam, frame), np.asarray(depth, dtype=np.float32))

    def poses(self, seq: int, poses: np.ndarray) -> None:
        """``poses/NN.txt``: camera-0-to-world ``(N, 4, 4)``, by ``data.trajectory_files.kitti_poses_text``."""
        from ..trajectory_files import kitti_poses_text

        p = poses_path(self.root, seq)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(kitti_poses_text(poses))

    def splits(self, lines: dict[str, list[str]], tests: dict[int, list[str]] | None = None) -> None:
        """``splits/odom/<kind>_files.txt`` of every kind in ``lines``, and Monodepth2's ``test_files_NN.txt``.

        One test file is written per sequence in ``tests``. All hold ``split_line`` texts.
        """
        _io.write_splits(self.root, lines, SPLIT)
        for seq, ls in (tests or {}).items():
            p = test_split_path(self.root, seq)
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text("".join(x + "\n" for x in ls))


# ---------------------------------------------------------------- synthesis
def write_synthetic(opts, setup, root: Path, progress) -> dict:
    """``urdn synth --layout odometry``: ``opts.sequences`` × ``opts.frames`` frames of each camera.

    They are written under ``root`` through ``Writer``. ``data.synthetic.odometry`` says what is written.
    ``setup`` is ``writer.make_setup(opts, "odometry")``: the rectified rigs. Returns the summary.
    """
    from ..synthetic.odometry import camera_matrices
    from ..synthetic.parallel import ahead
    from ..synthetic.render import CameraRenderer
    from ..synthetic.writer import SyntheticSequence, split_sequences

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


#: ``urdn synth --layout odometry``: 10 Hz as KITTI; KITTI's rectified cameras only
SYNTHESIS = (Synthesis("odometry", 10.0, "urdn_cli.data.layouts.kitti_odometry:write_synthetic", rectified=True,
                       presets=("kitti", "kitti_rect"), presets_why="renders KITTI's rectified cameras"),)
