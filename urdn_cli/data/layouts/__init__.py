"""One module per dataset layout. Each owns where its dataset keeps its files, how they are read and
how they are written. No module outside this package names a dataset's folders or files.

A layout module has:

- ``NAME``, and ``WRITER``, the ``urdn synth --layout`` that writes it;
- ``detect(root) -> bool``;
- ``LINE_SYNTAX``, ``parse_line(text) -> SplitLine | None`` and ``format_line(line) -> str``: its
  split-line syntax. ``parse_line`` gives None for text not in it, ValueError for text nearly in it;
- ``frame_paths(root, line, raw) -> FramePaths``: the image, LiDAR, ground truth and calibration of a line;
- ``calibration_file(fp) -> Path``: what ``calib.read_camera`` reads for it;
- ``samples(root, lines, raw, train, min_speed, crops)``: the training samples of a split, every file
  checked up front. It gives samples, cameras by calibration key, whether odometry exists, and
  optionally the skipped lines with why;
- ``calibration_key(line, fp) -> str``: how ``urdn eval`` groups lines;
- ``Writer(root)``: its calibrations, images, odometry, ground truth and split files.
  ``urdn synth`` writes through it.

``_io`` holds the writers' path-free helpers. ``_lines`` holds Monodepth2's line syntax, which three
layouts share. A new dataset is one new module here, added to ``LAYOUTS``. A layout may also have
``default_lines(root, kind)``, the split of a folder without split files. The frames layout has one:
your own recording. ``split_lines`` reads a split through it.

What evaluation asks of a layout goes through ``Layout``, from ``get_layout``. It gives every answer a
default, so a module sets only what differs: ``RECTIFIED``, ``FISHEYE``, ``CAR_BODY_CROPS``,
``NO_DEPTH_EVAL``, ``RECTIFIED_ROUNDING``, ``default_gt(split)``, ``sequence_keys(lines)`` and
``lidar_calibrations(fps, camera_mode)``. What ``urdn synth`` writes is a layout's ``SYNTHESIS``: one
``Synthesis`` per ``--layout`` value, listed by ``synthesizers``. No module outside this package compares
a layout's name. ``tests/data/test_layout_plugin.py`` checks it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType

import numpy as np

from ...errors import UserError
from ..split_files import SplitLine, read_lines, split_path

#: layout name -> module name, in detection order
LAYOUTS = {"woodscape": "woodscape", "kitti": "kitti_raw", "odometry": "kitti_odometry", "frames": "frames"}


class Layout:
    """A layout module with a default for every question evaluation asks, as the module docstring lists.

    Any other attribute is the module's own: ``samples``, ``frame_paths``, ``Writer`` and so on.
    """

    def __init__(self, module: ModuleType) -> None:
        self.module = module

    def __getattr__(self, attr: str):
        return getattr(self.module, attr)

    def __repr__(self) -> str:
        return f"Layout({self.module.__name__})"

    def _get(self, attr: str, default):
        return getattr(self.module, attr, default)

    @property
    def name(self) -> str:
        """The layout's name, its ``LAYOUTS`` key, as reports and caches spell it."""
        return self.module.NAME

    @property
    def rectified(self) -> bool:
        """Rectified frames and their pinhole camera exist. They give ``--camera rectified`` and Garg's crop."""
        return bool(self._get("RECTIFIED", False))

    @property
    def fisheye(self) -> bool:
        """Scored as a wide-angle dataset whatever its lens: distance, 40 m, no crop. Default True.

        When False, a raw camera is fisheye only when its lens is wide, ``CameraSpec.wide``.
        """
        return bool(self._get("FISHEYE", True))

    @property
    def car_body_crops(self) -> bool:
        """Its images carry a car body that ``data.crop`` boxes cut away, as ``--crop`` sets."""
        return bool(self._get("CAR_BODY_CROPS", False))

    @property
    def always_raw(self) -> bool:
        """Its frames are always the raw camera's, whatever ``data.raw`` says."""
        return bool(self._get("ALWAYS_RAW", False))

    @property
    def no_depth_eval(self) -> str | None:
        """Why ``urdn eval`` cannot score depth on it, and what to do instead; None when it can."""
        return self._get("NO_DEPTH_EVAL", None)

    def default_camera(self, rectilinear: bool = True) -> str:
        """The camera an evaluation uses when none is asked for.

        It is rectified where the layout has it and the model is a pinhole, ``rectilinear``. Else it is raw.
        """
        return "rectified" if self.rectified and rectilinear else "raw"

    def default_rounding(self, camera_mode: str) -> str:
        """``groundtruth.ROUNDING`` of projected LiDAR pixels.

        Rectified frames take ``RECTIFIED_ROUNDING``, by default ``kitti``: Monodepth2's. A raw camera takes
        ``centre``: urdn's.
        """
        return self._get("RECTIFIED_ROUNDING", "kitti") if camera_mode == "rectified" else "centre"

    def default_gt(self, split: str) -> str:
        """The ground truth of split ``split`` when none is asked for. Default ``velodyne``."""
        fn = self._get("default_gt", None)
        return fn(split) if fn is not None else "velodyne"

    def sequence_keys(self, lines) -> list[str]:
        """Each split line's sequence: the block of the per-frame statistics. Default: its folder."""
        fn = self._get("sequence_keys", None)
        return fn(lines) if fn is not None else [ln.folder for ln in lines]

    @property
    def line_syntax(self) -> str:
        """Its split lines' syntax as an error message spells it, e.g. ``'<id>_<camera>'``."""
        return self.module.LINE_SYNTAX

    def parse_line(self, text: str) -> SplitLine | None:
        """One split line's text -> SplitLine, or None when the text is not in this layout's syntax.

        ValueError when it nearly is, naming the problem. The line keeps the layout's ``format_line``, so
        ``str(line)`` writes it back in this syntax.
        """
        line = self.module.parse_line(text)
        return None if line is None else replace(line, written=self.module.format_line)

    def format_line(self, line: SplitLine) -> str:
        """A SplitLine as this layout's split line: how reports, caches and prediction files name it."""
        return self.module.format_line(line)

    def lidar_calibrations(self, fps: list, camera_mode: str) -> list[dict]:
        """Per frame, the calibration its LiDAR scan is projected with.

        An entry holds ``raw_camera`` at native size, ``raw_extrinsic`` ``(4, 4)`` camera from LiDAR frame,
        and ``files``: what the ground-truth cache keys on. Default: each frame's calibration file. Its
        extrinsic ``T_ref_from_cam`` puts the camera in the LiDAR's frame; without one it is the identity.
        """
        fn = self._get("lidar_calibrations", None)
        if fn is not None:
            return fn(fps, camera_mode)
        return [vehicle_calibration(self.module.calibration_file(fp)) for fp in fps]


def vehicle_calibration(path: Path) -> dict:
    """``Layout.lidar_calibrations``' entry of a calibration file whose extrinsic refers to the LiDAR's frame.

    WoodScape's LiDAR points are in the ISO 8855 vehicle frame, as its extrinsics are.
    """
    from ...calib import read_camera

    cam = read_camera(path)
    ex = cam.extrinsics or {}
    if "T_ref_from_cam" in ex:
        t = np.linalg.inv(np.asarray(ex["T_ref_from_cam"], np.float64).reshape(4, 4))
    else:
        t = np.eye(4)
    return {"raw_camera": cam, "raw_extrinsic": t, "files": (Path(path),)}


@dataclass(frozen=True)
class Synthesis:
    """One ``urdn synth --layout NAME``: how it renders and what it refuses.

    - ``fps``: the default frame rate in Hz;
    - ``write``: where its rendering loop ``fn(opts, setup, root, progress) -> summary`` lives, as
      ``"package.module:function"``. It is an entry point that ``urdn synth`` loads by name, by ``load``;
    - ``rectified``: it also renders KITTI's rectified cameras. See ``writer.make_setup``'s KITTI rigs
      and ``budget.work_per_sequence``;
    - ``presets``: the only ``--camera`` presets it renders; None allows any. ``presets_why`` says why;
    - ``dates``: ``--dates N > 1`` is allowed;
    - ``min_frames``: the fewest ``--frames``;
    - ``video``: ``--video`` is allowed.
    """

    name: str
    fps: float
    write: str
    rectified: bool = False
    presets: tuple[str, ...] | None = None
    presets_why: str = ""
    dates: bool = False
    min_frames: int = 3
    video: bool = False

    def load(self) -> Callable[..., dict]:
        """The rendering loop ``write`` names."""
        import importlib

        module, _, fn = self.write.partition(":")
        return getattr(importlib.import_module(module), fn)


def synthesizers() -> dict[str, Synthesis]:
    """Every layout's ``SYNTHESIS``, by ``--layout`` name, in ``LAYOUTS`` order."""
    out: dict[str, Synthesis] = {}
    for name in LAYOUTS:
        for s in get_layout(name)._get("SYNTHESIS", ()):
            out[s.name] = s
    return out


def synthesis(name: str) -> Synthesis:
    """The ``Synthesis`` of ``urdn synth --layout name``; UserError naming every one when unknown."""
    known = synthesizers()
    if name not in known:
        raise UserError(f"--layout must be one of {', '.join(known)}, got {name!r}")
    return known[name]


def get_layout(name: str) -> Layout:
    """The layout ``name``: "kitti", "woodscape", "odometry", "frames", or one a test registered in ``LAYOUTS``.

    A dotted ``LAYOUTS`` value is a module path of its own.
    """
    import importlib

    if name not in LAYOUTS:
        raise UserError(f"unknown dataset layout {name!r} (known: {', '.join(LAYOUTS)})")
    mod = LAYOUTS[name]
    return Layout(importlib.import_module(mod if "." in mod else f"{__name__}.{mod}"))


def detect(root: str | Path) -> str:
    """The name of the first layout that recognises ``root``; UserError when none does."""
    root = Path(root)
    if not root.is_dir():
        raise UserError("dataset folder not found", root)
    for name in LAYOUTS:
        if get_layout(name).detect(root):
            return name
    raise UserError("not a KITTI raw (<date>/calib_cam_to_cam.txt), WoodScape (rgb_images/), KITTI odometry "
                    "(sequences/NN/calib.txt) or frames (images/, or a video, with one calibration file) dataset", root)


def parse_line(text: str, where: str = "", layout: str | None = None) -> SplitLine:
    """One split line's text -> SplitLine, read by ``layout`` or, when None, by the first layout that reads it.

    Layouts are tried in ``LAYOUTS`` order. ValueError, prefixed by ``where``, when none reads it. The
    error is the first complaint of a layout that nearly read it, else a list of every layout's syntax.
    """
    return _parse(text, where, _readers(layout), layout)


def read_split(path: str | Path, layout: str | None = None) -> list[SplitLine]:
    """Every non-blank line of a split file, each read as ``parse_line`` reads it.

    UserError naming the file and the line when one is bad.
    """
    lays = _readers(layout)
    return read_lines(path, lambda text, where: _parse(text, where, lays, layout))


def _readers(layout: str | None) -> list[Layout]:
    """The layouts that may read a split line: ``layout``, or every registered one."""
    return [get_layout(layout)] if layout is not None else [get_layout(name) for name in LAYOUTS]


def _parse(text: str, where: str, lays: list[Layout], layout: str | None) -> SplitLine:
    complaint = None
    for lay in lays:
        try:
            line = lay.parse_line(text)
        except ValueError as e:
            complaint = complaint or str(e)
            continue
        if line is not None:
            return line
    if complaint is not None:
        raise ValueError(f"{where}{complaint}")
    if layout is not None:
        raise ValueError(f"{where}expected {lays[0].line_syntax} (a {layout} split line), got {text[:60]!r}")
    syntaxes = [f"{lay.line_syntax} ({lay.name})" for lay in lays]
    raise ValueError(f"{where}expected {', '.join(syntaxes[:-1])} or {syntaxes[-1]}, got {text[:60]!r}")


def split_lines(root: str | Path, split: str, kind: str, layout: str | None = None) -> tuple[Path, list]:
    """The split file path and its SplitLines, of ``<root>/splits/<split>/<kind>_files.txt``.

    The lines are read by ``layout``, else by the layout ``root`` is, else by any layout. Where that
    file does not exist and the layout has ``default_lines``, its default split is given. The path is
    then the absent file's. UserError when neither gives any line.
    """
    path = split_path(root, split, kind)
    if layout is None:
        try:
            layout = detect(root)
        except UserError:  # not a dataset at all: the missing split is the first thing to say
            layout = None
    lay = None if layout is None else get_layout(layout)
    if not path.is_file():
        if hasattr(lay, "default_lines"):
            lines = lay.default_lines(Path(root), kind)
            if not lines:
                raise UserError(f"the recording's default {kind} split is empty (write {path})", root)
            return path, lines
        raise split_not_found(root, split, kind, path)
    lines = read_split(path, layout)
    if not lines:
        raise UserError("split file lists no frames", path)
    return path, lines


def split_not_found(root: str | Path, split: str, kind: str, path: Path) -> UserError:
    """The error for a split the dataset does not have.

    It names the closest split the dataset has, ``did you mean``, and every split folder holding a
    ``kind`` file.
    """
    from ...errors import did_you_mean

    folder = Path(root) / "splits"
    have = sorted(d.name for d in folder.iterdir() if d.is_dir() and split_path(root, d.name, kind).is_file()) \
        if folder.is_dir() else []
    there = f"; this dataset's {kind} splits: {', '.join(have)}" if have else f"; the dataset has no {kind} split"
    return UserError(f"split file not found (split {split!r}){did_you_mean(split, have)}{there}", path)


def has_split(root: str | Path, split: str, kind: str, layout: str | None = None) -> bool:
    """The split file exists, or the layout makes a default one, as ``split_lines`` reads it."""
    if split_path(root, split, kind).is_file():
        return True
    lay = get_layout(layout or detect(root))
    return hasattr(lay, "default_lines") and bool(lay.default_lines(Path(root), kind))
