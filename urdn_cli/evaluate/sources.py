"""Where an evaluation's inputs come from: the split, the frames' files, ground-truth maps, predictions.

Dataset layout and split parsing go through ``urdn_cli.data`` (``read_split``, ``split_path``,
``detect_layout``, ``frame_paths``); calibrations through ``urdn_cli.calib``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..data.cache_folder import default_dir
from ..errors import UserError
from . import cache as gt_cache
from . import groundtruth as G

GT_KINDS = ("velodyne", "improved", "dense")
CAMERA_MODES = ("raw", "rectified")
ROUNDING_OFFSET = {**G.ROUNDING, "png": 0}
"""Pixel conventions by name: ``groundtruth.ROUNDING`` and ``png`` (KITTI's improved ground truth read on
the rectified camera's own pixels: nothing projected, nothing rounded)."""


@dataclass
class GroundTruth:
    """Ground-truth maps of a split, in split order, and how they were made."""

    maps: list[G.SparseDepth]
    source: str  # velodyne | improved | dense
    camera: str  # raw | rectified
    value: str  # depth | distance
    fisheye: bool
    pixel_rounding: str
    cache_file: str | None = None
    from_cache: bool = False
    info: dict = field(default_factory=dict)
    cameras: list = field(default_factory=list)  # per line: its raw Camera at native size (None when rectified)
    calibs: list = field(default_factory=list)  # per line: its ``Layout.lidar_calibrations`` entry

    def garg_windows(self) -> list:
        """Per line, the (H, W) bool Garg crop of its raw camera (``kitti_protocol.garg_ray_window``: the
        pixels whose rays fall in the rectified camera's crop), computed once per calibration. UserError
        naming the calibration file when it has no rectified camera."""
        from . import kitti_protocol as KP

        offset = ROUNDING_OFFSET[self.pixel_rounding]
        memo: dict[int, np.ndarray] = {}
        out = []
        for c in self.calibs:
            if id(c) not in memo:
                _need_rect(c, "Garg's crop of a raw camera")
                rot = KP.rect_from_raw(c["raw_extrinsic"], c["cam_from_velo"], c["r_rect"])
                memo[id(c)] = KP.garg_ray_window(c["raw_camera"], rot, c["p_rect"], c["rect_shape"], offset)
            out.append(memo[id(c)])
        return out


def _need_rect(entry: dict, what: str) -> None:
    if "p_rect" not in entry:
        raise UserError(f"no rectified camera (P_rect_XX, R_rect_00, S_rect_XX) to define {what} in",
                        entry["files"][0])


def line_text(line) -> str:
    """A split line as written in the split file (``SplitLine.__str__``)."""
    return str(line)


def resolve_split(root: Path, split: str, split_file: Path | None):
    """(split file path, list of SplitLine). UserError when the file is absent or empty."""
    from .. import data

    path = Path(split_file) if split_file is not None else Path(data.split_path(root, split, "test"))
    if split_file is None and not path.is_file():  # a frames folder without split files: its default split
        from ..data.layouts import split_lines

        return split_lines(root, split, "test")
    if not path.exists() and not path.is_symlink():
        raise UserError("split file not found", path)
    from ..data.layouts import detect

    try:  # the dataset's own layout reads its split lines (another layout's syntax is refused by name)
        layout = detect(root)
    except UserError:  # not a dataset: the split file's problem (or the data's) is said further on
        layout = None
    lines = data.read_split(path, layout)  # a FIFO, device or folder: refused there (inputs.regular_file), never opened
    if not lines:
        raise UserError("split file lists no frames", path)
    return path, lines


def frame_paths(root: Path, lines, raw: bool, layout: str | None = None) -> list:
    """FramePaths of every line: ``urdn_cli.data.frame_paths``, or when ``layout`` is known, the
    layout's own function that it dispatches to (it would detect the layout again for every line).
    UserError when a file of a line resolves outside ``root`` (``data.paths.check_inside``, every layout)."""
    from ..data.layouts import detect, get_layout
    from ..data.paths import check_inside

    lay = get_layout(layout or detect(root))
    return [check_inside(root, lay.frame_paths(root, ln, raw=raw)) for ln in lines]


def check_missing(split_path: Path, paths: list[tuple[str, Path | None]], what: str) -> None:
    """UserError listing every missing file: ``paths`` (split line text, path or None), ``what`` the
    kind of file ("velodyne scan", "image", ...)."""
    missing = [(ln, p) for ln, p in paths if p is None or not Path(p).exists()]
    if not missing:
        return
    shown = "; ".join(f"{ln!r}: {p if p is not None else 'not in the dataset'}" for ln, p in missing[:3])
    more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
    raise UserError(f"{len(missing)} split line(s) have no {what}: {shown}{more}", split_path)


def build_groundtruth(root: Path, split_path: Path, lines, fps: list, source: str, camera_mode: str,
                      layout: str, cache_dir: Path | None, use_cache: bool,
                      track: Callable[[list, str], Iterator] | None = None,
                      rounding: str | None = None, workers: int | None = None) -> GroundTruth:
    """The ground-truth map of every line, from the cache when it holds them.

    ``fps``: FramePaths of every line (``raw`` per ``camera_mode``); ``rounding`` of projected pixel
    coordinates: ``kitti`` (Monodepth2's round − 1, the default for rectified KITTI) or ``centre``
    (round, the default for raw cameras and WoodScape; ``kitti_protocol`` says why); KITTI's improved
    ground truth is read as it is for a rectified camera (``pixel_rounding`` "png") and lifted and
    projected (``kitti_protocol.improved_raw_gt``) for a raw one; ``workers`` threads project scans in
    parallel (default: up to 8, one per core).
    Raises UserError for missing files or bad calibrations before anything is projected.
    """
    if source not in GT_KINDS:
        raise UserError(f"--gt must be one of {', '.join(GT_KINDS)}, got {source!r}")
    track = track or (lambda items, _desc: iter(items))
    texts = [line_text(ln) for ln in lines]
    from ..data.layouts import get_layout

    lay = get_layout(layout)
    if not lay.rectified and camera_mode == "rectified":
        raise UserError(f"--camera rectified needs a KITTI layout; {root} is a {layout} dataset")
    calibs = lay.lidar_calibrations(fps, camera_mode)
    cameras = [c.get("raw_camera") for c in calibs]
    fisheye = lay.fisheye or (camera_mode == "raw" and any(c["raw_camera"].spec.wide for c in calibs))
    value = "distance" if fisheye and camera_mode == "raw" else "depth"
    # one convention per protocol (kitti_protocol): Monodepth2's round(u) − 1 for rectified LiDAR maps,
    # urdn's round(u) for raw cameras
    rounding = rounding or lay.default_rounding(camera_mode)
    if rounding not in G.ROUNDING:
        raise UserError(f"--rounding must be one of {', '.join(G.ROUNDING)}, got {rounding!r}")
    offset = G.ROUNDING[rounding]
    # the improved ground truth is a map of the rectified camera: lifted for a raw one, read as it is
    lift = lay.rectified and source == "improved" and camera_mode == "raw"
    if lay.rectified and source == "improved" and camera_mode == "rectified":
        rounding = "png"
    if lift:
        for c in calibs:
            _need_rect(c, "the improved ground truth")
    if source == "velodyne":
        files = [fp.velodyne for fp in fps]
    elif source == "improved":
        files = [fp.improved_gt for fp in fps]
    else:
        files = [(fp.dense_distance if value == "distance" else fp.dense_depth) for fp in fps]
    what = {"velodyne": "velodyne scan", "improved": "improved ground truth (proj_depth PNG)",
            "dense": f"dense ground truth ({value} .npy)"}[source]
    check_missing(split_path, list(zip(texts, files, strict=True)), what)

    key = gt_cache.KeyBuilder(source, camera_mode, layout, offset, value)
    for t, f, c in zip(texts, files, calibs, strict=True):
        key.add(t)
        key.add_file_stat(Path(f))
        for cf in c["files"]:
            key.add_file_content(cf)
    digest = key.hexdigest()
    cfile = None
    if use_cache:
        folder = Path(cache_dir) if cache_dir is not None else default_dir(root)
        cfile = gt_cache.cache_path(folder, f"{split_path.parent.name}_{source}_{camera_mode}", digest)
        maps = gt_cache.load(cfile, digest)
        if maps is not None and len(maps) == len(lines):
            return GroundTruth(maps, source, camera_mode, value, fisheye, rounding, str(cfile), True,
                               cameras=cameras, calibs=calibs)

    def one(i: int) -> G.SparseDepth:
        f, c = Path(files[i]), calibs[i]
        if source == "velodyne":
            velo = G.load_velodyne(f)
            if camera_mode == "rectified":
                return G.rectified_gt(velo, c["p_velo2im"], c["rect_shape"], offset)
            return G.raw_gt(velo, c["raw_extrinsic"], c["raw_camera"], value, offset)
        if source == "improved":
            png = G.read_depth_png(f)
            if not lift:
                return png
            from .kitti_protocol import improved_raw_gt

            if png.shape != tuple(c["rect_shape"]):
                raise UserError(f"the improved ground truth is {png.shape[1]}x{png.shape[0]} but its rectified "
                                f"camera (S_rect) is {c['rect_shape'][1]}x{c['rect_shape'][0]}", f)
            return improved_raw_gt(png, c["p_rect"], c["r_rect"], c["cam_from_velo"], c["raw_extrinsic"],
                                   c["raw_camera"], value, offset)
        return G.read_depth_npy(f)

    desc = f"ground truth ({source}, {camera_mode})"
    workers = default_workers() if workers is None else max(1, int(workers))
    if workers == 1 or len(lines) < 4:
        maps = [one(i) for i in track(list(range(len(lines))), desc)]
    else:
        from concurrent.futures import ThreadPoolExecutor

        ex = ThreadPoolExecutor(workers)  # numpy and torch release the GIL in the heavy parts
        try:
            futures = [ex.submit(one, i) for i in range(len(lines))]
            maps = [fut.result() for fut in track(futures, desc)]
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
    if cfile is not None:
        try:
            gt_cache.save(cfile, digest, maps)
        except OSError:
            cfile = None
    return GroundTruth(maps, source, camera_mode, value, fisheye, rounding, str(cfile) if cfile else None, False,
                       cameras=cameras, calibs=calibs)


def default_workers() -> int:
    """Threads for projecting scans: one per core, at most 8."""
    import os

    return max(1, min(8, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))


# ----- predictions -----


@dataclass
class Predictions:
    """``arrays`` (N, h, w) (possibly memory-mapped) and what they hold."""

    arrays: np.ndarray
    kind: str  # depth | disparity
    path: Path


def same_line(a: str, b: str) -> bool:
    """Two split-line texts name the same frame: equal as parsed (Monodepth2's ``… 69 l`` is urdn's
    ``… 0000000069 l``), or, where one does not parse, equal up to whitespace."""
    from ..data.splits import parse_line

    try:
        return parse_line(a) == parse_line(b)
    except ValueError:
        return " ".join(a.split()) == " ".join(b.split())


def load_predictions(path: Path, n_expected: int, kind: str | None, split_texts: list[str]) -> Predictions:
    """Read ``.npy`` (N, H, W) or ``.npz`` (``depth``/``disparity``, optional ``files``); validate.

    UserError when the file is unreadable, not N×H×W, holds non-finite values, or its count (or
    ``files``) differs from the split.
    """
    from ..inputs import MAX_ARRAY_BYTES, check_npy, check_npz

    path = Path(path)
    if not path.exists():
        raise UserError("predictions file not found", path)
    files = None
    try:
        if path.suffix == ".npz":
            check_npz(path, "predictions file", MAX_ARRAY_BYTES)  # declared sizes, before numpy inflates
            z = np.load(path, allow_pickle=False)
            keys = set(z.files)
            if kind is None:
                kind = "depth" if "depth" in keys else "disparity" if "disparity" in keys else None
            if kind is None or kind not in keys:
                want = kind or "depth or disparity"
                raise UserError(f"no {want!r} array in the .npz (it has {', '.join(sorted(keys)) or 'nothing'})", path)
            arr = z[kind]
            if "files" in keys:
                files = [str(s) for s in z["files"].reshape(-1)]
        else:
            check_npy(path, "predictions file", MAX_ARRAY_BYTES)
            arr = np.load(path, mmap_mode="r", allow_pickle=False)
            kind = kind or "depth"
    except UserError:
        raise
    except Exception as e:  # noqa: BLE001 - truncated zip (BadZipFile), bad header, EOF: one line
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise UserError(f"cannot read predictions (truncated or not a .npy/.npz file): {msg}", path) from None
    if arr.ndim == 4 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.ndim != 3:
        raise UserError(f"predictions must be N×H×W, got shape {tuple(arr.shape)}", path)
    if not np.issubdtype(arr.dtype, np.floating) and not np.issubdtype(arr.dtype, np.integer):
        raise UserError(f"predictions must be numbers, got dtype {arr.dtype}", path)
    if arr.shape[0] != n_expected:
        raise UserError(f"holds {arr.shape[0]} predictions but the split has {n_expected} frames", path)
    if min(arr.shape[1:]) < 2:
        raise UserError(f"predictions of {arr.shape[2]}x{arr.shape[1]} pixels are too small", path)
    if files is not None:
        if len(files) != n_expected:
            raise UserError(f"'files' names {len(files)} frames but the split has {n_expected}", path)
        for i, (a, b) in enumerate(zip(files, split_texts, strict=True)):
            if not same_line(a, b):
                raise UserError(f"'files'[{i}] is {a!r} but split line {i + 1} is {b!r} (not in split order)", path)
    return Predictions(arr, kind, path)
