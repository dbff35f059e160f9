"""The KITTI raw layout, Monodepth2's tree: every path it holds, how it is read and how it is written.

Split lines are ``<date>/<drive>_sync <frame> <l|r>``. ``l`` and ``r`` are cameras 02 and 03. Each is
calibrated by its date's ``calib_cam_to_cam.txt``. This is the one module that knows where KITTI
keeps its files::

    <date>/calib_cam_to_cam.txt, calib_velo_to_cam.txt, calib_cam_XX.yaml (urdn's native lens, optional)
    <date>/<date>_drive_NNNN_{sync,extract}/
        image_XX/data/%010d.png (or .jpg), image_XX/timestamps.txt
        velodyne_points/data/%010d.bin, velodyne_points/timestamps.txt
        oxts/data/%010d.txt, oxts/timestamps.txt, oxts/dataformat.txt
        dense_depth/image_XX/%010d.npy, dense_distance/image_XX/%010d.npy   (urdn synth's extra)
        proj_depth/groundtruth/image_XX/%010d.png                            (uint16, depth·256)
    {train,val}/<date>_drive_NNNN_sync/proj_depth/groundtruth/...   (data_depth_annotated.zip as unpacked)

Reading: ``detect``, ``frame_paths``, ``samples``, ``calibration_key``, ``kitti_camera``,
``extract_frame``, ``read_drive_oxts`` and ``displacements``. The formats themselves are
``urdn_cli.data.kitti`` and ``kitti_files``: timestamps, OXTS records, LiDAR scans. The calibration
text is ``urdn_cli.calib.kitti``. Writing: ``Writer``, used by ``urdn synth --layout kitti``. It writes
a date's calibration, a drive's streams and the splits.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np

from ...cameras import Camera
from ...errors import UserError
from .. import kitti as K
from .. import kitti_files as KF
from ..dataset import Sample, _missing, _raise_missing, image_file
from ..paths import FramePaths, _opt, check_inside, inside
from ..split_files import SplitLine
from . import Synthesis, _io, _lines

NAME = "kitti"
WRITER = "kitti"
RECTIFIED = True  # the _sync frames and their P_rect pinhole (Layout.rectified)
FISHEYE = False  # a raw camera is fisheye only when its lens is wide (Layout.fisheye)
RECTIFIED_ROUNDING = "kitti"  # Monodepth2's round(u) - 1 on rectified LiDAR maps (evaluate.kitti_protocol)
_DATE = re.compile(r"^\d{4}_\d{2}_\d{2}$")

CAM_TO_CAM = "calib_cam_to_cam.txt"
VELO_TO_CAM = "calib_velo_to_cam.txt"
VELODYNE = "velodyne_points"
OXTS = "oxts"
TIMESTAMPS = "timestamps.txt"


# ---------------------------------------------------------------- paths
def _name(frame: int) -> str:
    return f"{frame:010d}"


def native_calibration(date_dir: Path, cam: str) -> Path:
    """``<date>/calib_cam_XX.yaml``: a lens KITTI's text cannot hold, in urdn's native format."""
    return Path(date_dir) / f"calib_cam_{cam}.yaml"


def calibration_files(date_dir: Path, cam: str) -> dict[str, Path]:
    """A date's calibration files: ``cam_to_cam``, ``velo_to_cam`` and ``native``, which may not exist."""
    d = Path(date_dir)
    return {"cam_to_cam": d / CAM_TO_CAM, "velo_to_cam": d / VELO_TO_CAM, "native": native_calibration(d, cam)}


def calibration_file(fp: FramePaths) -> Path:
    """The file ``calib.read_camera(path, camera=fp.camera_id)`` reads for a frame."""
    return Path(fp.calib_dir) / CAM_TO_CAM


def drive_dirs(root: Path, folder: str) -> tuple[Path, Path, Path]:
    """The date folder, ``_sync`` folder and ``_extract`` folder of a split line's folder.

    UserError when one of them resolves outside ``root``, by ``paths.inside``. A line ``../../outside/…``
    does, and so may a symlinked drive.
    """
    sync = inside(root, Path(root) / folder, f"split line folder {folder!r}")
    name = sync.name
    base = name[: -len("_sync")] if name.endswith("_sync") else name
    extract = sync.parent / f"{base}_extract"
    inside(root, sync.parent, f"date folder of {folder!r}")
    inside(root, extract, f"extract folder of {folder!r}")
    return sync.parent, sync, extract


def stream_timestamps(drive: Path, stream: str) -> Path:
    """``<drive>/<stream>/timestamps.txt``, for a stream such as ``image_02``, ``velodyne_points`` or ``oxts``."""
    return Path(drive) / stream / TIMESTAMPS


def image_path(drive: Path, cam: str, frame: int) -> Path:
    """``<drive>/image_XX/data/%010d.png``."""
    return Path(drive) / f"image_{cam}" / "data" / f"{_name(frame)}.png"


def dense_path(drive: Path, what: str, cam: str, frame: int) -> Path:
    """``<drive>/<dense_depth|dense_distance>/image_XX/%010d.npy``."""
    return Path(drive) / what / f"image_{cam}" / f"{_name(frame)}.npy"


def groundtruth_path(sync: Path, cam: str, frame: int) -> Path:
    """``<sync>/proj_depth/groundtruth/image_XX/%010d.png``: KITTI's improved ground truth."""
    return Path(sync) / "proj_depth" / "groundtruth" / f"image_{cam}" / f"{_name(frame)}.png"


ANNOTATED_PARTS = ("train", "val")
"""``data_depth_annotated.zip`` unpacks to ``train/<drive>_sync/`` and ``val/<drive>_sync/``."""


def improved_groundtruth(root: Path, folder: str, cam: str, frame: int) -> Path | None:
    """The improved ground truth of a sync frame, or None.

    It is in the frame's ``_sync`` folder, where Monodepth2 expects the annotated drives moved. Else it is
    where ``data_depth_annotated.zip`` unpacked at the root puts it:
    ``<root>/{train,val}/<drive>_sync/proj_depth/...``.
    """
    _, sync, _ = drive_dirs(root, folder)
    for d in (sync, *(Path(root) / part / sync.name for part in ANNOTATED_PARTS)):
        p = groundtruth_path(d, cam, frame)
        if p.is_file():
            return p
    return None


def velodyne_path(drive: Path, frame: int) -> Path:
    return Path(drive) / VELODYNE / "data" / f"{_name(frame)}.bin"


def oxts_path(drive: Path, frame: int) -> Path:
    return Path(drive) / OXTS / "data" / f"{_name(frame)}.txt"


def split_line(date: str, drive: str, frame: int, side: str) -> str:
    """Monodepth2's split line of a sync frame: ``<date>/<drive>_sync %010d <l|r>``."""
    return f"{date}/{drive}_sync {_name(frame)} {side}"


# ---------------------------------------------------------------- split lines
LINE_SYNTAX = "'<date>/<drive>_sync <frame> <l|r|2|3>'"


def parse_line(text: str) -> SplitLine | None:
    """Monodepth2's ``<date>/<drive>_sync <frame> <side>`` -> SplitLine, or None when not in that syntax.

    ValueError for a bad side or frame. ValueError too for an ``image <n>`` line of Monodepth2's
    ``benchmark/test_files.txt``. Such a line names an image of KITTI's depth-prediction test set, whose
    ground truth is not public.
    """
    parts = text.split()
    if len(parts) == 2 and parts[1].isdigit():
        raise ValueError(f"{text.strip()[:60]!r} names an image of KITTI's depth-prediction test set "
                         "(Monodepth2's benchmark/test_files.txt): it has no public ground truth and no "
                         "neighbour frames, so it can be neither trained nor evaluated on; predict it with "
                         "urdn predict")
    return _lines.parse(text)


def format_line(line: SplitLine) -> str:
    """``<date>/<drive>_sync %010d <side>``: the line as reports, caches and prediction files name it."""
    return _lines.text(line)


# ---------------------------------------------------------------- reading
def detect(root: Path) -> bool:
    """A ``<date>/calib_cam_to_cam.txt`` is there."""
    return any(d.is_dir() and _DATE.match(d.name) and (d / CAM_TO_CAM).is_file() for d in Path(root).iterdir())


def extract_frame(root: Path, folder: str, cam: str, frame: int) -> int:
    """The ``_extract`` frame index that is the same exposure as sync ``frame``: the nearest timestamp."""
    _, sync, extract = drive_dirs(root, folder)
    sync_ts = stream_timestamps(sync, f"image_{cam}")
    ts = K.timestamps(sync_ts)
    if not 0 <= frame < len(ts):
        raise UserError(f"frame {frame} is not in the drive ({len(ts)} timestamps)", sync_ts)
    if not np.isfinite(ts[frame]):
        raise UserError(f"sync frame {frame} has no timestamp (line {frame + 1} is blank: its data was lost)",
                        sync_ts)
    ext_ts = stream_timestamps(extract, f"image_{cam}")
    j = int(K.match_timestamps(ts[frame:frame + 1], K.timestamps(ext_ts))[0])
    if j < 0:
        raise UserError(f"no extract frame within half a frame of sync frame {frame}", ext_ts)
    return j


def frame_paths(root: Path, line: SplitLine, raw: bool = True) -> FramePaths:
    """The files of one line: the ``_extract`` exposure for raw, or the ``_sync`` frame for rectified.

    The image is its ``.jpg`` copy where only that exists, by ``dataset.image_file``. The improved ground
    truth is the sync frame's rectified map either way, by ``improved_groundtruth``.
    """
    root = Path(root)
    cam = K.camera_id(line.side)
    date_dir, sync, extract = drive_dirs(root, line.folder)
    if raw:
        j = extract_frame(root, line.folder, cam, line.frame)
        drive = extract
    else:
        j, drive = line.frame, sync
    # a rectified map, also for a raw camera (urdn eval lifts it through the rectified camera)
    improved = improved_groundtruth(root, line.folder, cam, line.frame)
    return check_inside(root, FramePaths(
        image=image_file(image_path(drive, cam, j)), velodyne=_opt(velodyne_path(sync, line.frame)),
        dense_depth=_opt(dense_path(drive, "dense_depth", cam, j)),
        dense_distance=_opt(dense_path(drive, "dense_distance", cam, j)), improved_gt=improved,
        calib_dir=date_dir, camera_id=cam))


def kitti_camera(date_dir: Path, cam: str = "02", raw: bool = True) -> Camera:
    """Camera ``cam`` of a KITTI date folder, raw or rectified. Raw is brown_conrady, or ``calib_cam_XX.yaml``."""
    from ...calib import read_camera

    native = native_calibration(date_dir, cam)
    if raw and native.exists():
        return read_camera(native)
    return read_camera(Path(date_dir) / CAM_TO_CAM, camera=cam, rectified=not raw)


# ---------------------------------------------------------------- evaluation
def default_gt(split: str) -> str:
    """``improved``, the annotated depth, for Monodepth2's ``eigen_benchmark``; else ``velodyne``."""
    return "improved" if split == "eigen_benchmark" else "velodyne"


def camera_id(fp: FramePaths) -> str:
    """The two-digit KITTI camera id of a frame; "02" when it names none."""
    cid = str(getattr(fp, "camera_id", "02"))
    return cid if len(cid) == 2 else cid.zfill(2)


class KittiCalib:
    """Per-drive-date KITTI LiDAR calibration, parsed once per date folder and camera.

    It reads the date's ``calibration_files`` and raw camera, by ``kitti_camera``. That camera is
    ``calib_cam_to_cam.txt``'s, or the native ``calib_cam_XX.yaml`` that overrides it. An entry holds
    ``files``. A rectified one holds ``p_velo2im`` ``(3, 4)`` and ``rect_shape`` ``(H, W)``. A raw one
    holds ``raw_camera``, ``raw_extrinsic`` ``(4, 4)`` camera xx from LiDAR, and ``cam_from_velo``
    ``(4, 4)``. Where the date has them, it also holds the rectified ``p_rect``, ``r_rect`` and
    ``rect_shape``.
    """

    def __init__(self) -> None:
        self._cache: dict[tuple[str, str], dict] = {}

    def get(self, calib_dir: Path, cid: str, camera_mode: str) -> dict:
        key = (str(calib_dir), cid)
        if key not in self._cache:
            from ...calib import kitti as CK

            named = calibration_files(Path(calib_dir), cid)
            c2c, v2c = named["cam_to_cam"], named["velo_to_cam"]
            cam2cam = CK.read_kitti_calib(c2c)
            cam_from_velo = CK.velo_to_cam(v2c)
            files = [c2c, v2c]
            entry: dict = {"files": files}
            if camera_mode == "rectified":
                need = [f"P_rect_{cid}", "R_rect_00", f"S_rect_{cid}"]
                absent = [k for k in need if k not in cam2cam]
                if absent:
                    raise UserError(f"missing key {absent[0]} for rectified camera {cid}", c2c)
                entry["p_velo2im"] = CK.kitti_rect_projection(cam2cam, cam_from_velo, cid)
                entry["rect_shape"] = CK.rect_image_shape(cam2cam, cid)
            else:
                cam = kitti_camera(Path(calib_dir), cid, raw=True)
                if named["native"].exists():
                    files.append(named["native"])
                if all(k in cam2cam for k in (f"P_rect_{cid}", "R_rect_00", f"S_rect_{cid}")):
                    # the rectified camera the improved ground truth and Garg's crop are defined in
                    entry["p_rect"] = np.asarray(cam2cam[f"P_rect_{cid}"], np.float64).reshape(3, 4)
                    entry["r_rect"] = np.asarray(cam2cam["R_rect_00"], np.float64).reshape(3, 3)
                    entry["rect_shape"] = CK.rect_image_shape(cam2cam, cid)
                entry["cam_from_velo"] = cam_from_velo
                ex = cam.extrinsics or {}
                if ex.get("reference") == "camera_00" and "T_ref_from_cam" in ex:
                    t_cam_from_00 = np.linalg.inv(np.asarray(ex["T_ref_from_cam"], np.float64).reshape(4, 4))
                    entry["raw_extrinsic"] = t_cam_from_00 @ cam_from_velo
                elif f"R_{cid}" in cam2cam and f"T_{cid}" in cam2cam:
                    entry["raw_extrinsic"] = CK.kitti_raw_extrinsic(cam2cam, cam_from_velo, cid)
                else:
                    raise UserError(f"no R_{cid}/T_{cid} (camera {cid} from camera 00)", c2c)
                entry["raw_camera"] = cam
            self._cache[key] = entry
        return self._cache[key]


def lidar_calibrations(fps: list[FramePaths], camera_mode: str) -> list[dict]:
    """Per frame, its ``KittiCalib`` entry; one parse per date. ``camera_mode`` is raw or rectified."""
    calib = KittiCalib()
    return [calib.get(Path(fp.calib_dir), camera_id(fp), camera_mode) for fp in fps]


@functools.lru_cache(maxsize=64)
def _oxts_cached(folder: str, mtime: float) -> tuple[np.ndarray, np.ndarray]:
    drive = Path(folder)
    ts = KF.read_timestamps(stream_timestamps(drive, OXTS))

    def record(i: int) -> np.ndarray:  # a lost record (blank timestamp, no file) is NaN
        p = oxts_path(drive, i)
        return KF.read_oxts(p) if np.isfinite(ts[i]) or p.is_file() else np.full(30, np.nan)

    recs = np.stack([record(i) for i in range(len(ts))]) if len(ts) else np.zeros((0, 30))
    return ts, recs


def read_drive_oxts(sync_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """A drive's ``oxts`` folder: timestamps ``(N,)`` s and records ``(N, 30)``. Cached per file version."""
    stamps = stream_timestamps(sync_dir, OXTS)
    try:
        mtime = stamps.stat().st_mtime
    except OSError:
        raise UserError("OXTS timestamps not found", stamps) from None
    return _oxts_cached(str(Path(sync_dir)), mtime)


def displacements(sync_dir: Path, frame: int, times: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Metres travelled t−1→t and t→t+1, float32 ``(2,)``, and the mean speed, from the drive's OXTS records.

    ``kitti.oxts_displacements`` computes them. Δt comes from ``times`` ``(3,)`` s when given: the
    images' own timestamps of frames t−1, t and t+1. Else it comes from the OXTS timestamps.
    """
    ts, rec = read_drive_oxts(sync_dir)
    if not 1 <= frame < len(ts) - 1:
        raise UserError(f"frame {frame} has no OXTS neighbours (drive has {len(ts)} records)",
                        Path(sync_dir) / OXTS)
    return K.oxts_displacements(ts, rec, frame, times)


def neighbour_problem(ts: np.ndarray, frame: int) -> str | None:
    """Why sync ``frame`` has no frames t−1 and t+1 in a stream of timestamps ``ts`` ``(N,)`` s; None when it has both.

    A blank line's timestamp is NaN. A frame outside the drive, or one without a timestamp, is nobody's
    neighbour.
    """
    if not 1 <= frame < len(ts) - 1:
        return f"no frame {'before' if frame < 1 else 'after'} it in the drive ({len(ts)} frames)"
    lost = [f for f in (frame - 1, frame, frame + 1) if not np.isfinite(ts[f])]
    if lost:
        return f"frame {lost[0]} has no timestamp (a blank line: its data was lost)"
    return None


def calibration_key(line: SplitLine, fp: FramePaths) -> str:
    """``<date>/image_<cam>``: each date and camera is its own calibration."""
    return f"{Path(fp.calib_dir).name}/image_{fp.camera_id}"


def samples(root: Path, lines: list[SplitLine], raw: bool, train: bool, min_speed: float, crops=None):
    """Samples of KITTI split lines. A drive without an ``oxts/`` folder has no odometry: NaN.

    Every line is checked before any is used: its date's calibration, timestamps, images and OXTS
    records. An image is a PNG, or the JPEG copy. A line may have a frame t−1 or t+1 that is not in the
    drive, or has no timestamp, as ``neighbour_problem`` finds. Such a line is skipped and counted, not
    refused; the drive ends of Monodepth2's ``eigen_full`` are. The displacements' Δt come from the
    camera's own timestamps, ``_sync/image_XX/timestamps.txt``: the exposures the line names, raw or
    rectified. They do not come from the OXTS stream's, which KITTI stamps by another clock. Only
    rectified frames without that file are timed by the OXTS stream. ``crops`` is unused: KITTI has no
    car body in view. Returns ``(samples, cameras by calibration key, all have odometry, skipped)``. The
    key is ``<date>/<cam>/<raw|rect>``. ``skipped`` lists ``(split line, reason)``.
    """
    missing: list[tuple[str, str, str]] = []
    samples, cams, skipped = [], {}, []
    prelim = []

    def miss(paths, what, ln) -> bool:
        bad = _missing(paths)
        missing.extend((b, what, str(ln)) for b in bad)
        return bool(bad)

    for ln in lines:
        cam = K.camera_id(ln.side)
        date_dir, sync, extract = drive_dirs(root, ln.folder)
        if miss([date_dir / CAM_TO_CAM], f"calibration of date {date_dir.name}", ln):
            continue
        odometry = (sync / OXTS).is_dir()
        cam_ts = stream_timestamps(sync, f"image_{cam}")
        # rectified frames need no matching: without the camera's timestamps, the OXTS stream's time them
        own = raw or not odometry or cam_ts.is_file()
        need = [cam_ts] if own else []
        if odometry:
            need.append(stream_timestamps(sync, OXTS))
        if raw:
            need.append(stream_timestamps(extract, f"image_{cam}"))
        if miss(need, "timestamps", ln):
            continue
        sync_ts = K.timestamps(need[0])
        why = neighbour_problem(sync_ts, ln.frame)
        if why is not None:
            skipped.append((str(ln), why))
            continue
        frames = [ln.frame - 1, ln.frame, ln.frame + 1]
        oxts = [oxts_path(sync, f) for f in frames] if odometry else []
        times = sync_ts[frames] if own else None
        if raw:
            imgs = []
            for f in frames:
                try:
                    imgs.append(image_file(image_path(extract, cam, extract_frame(root, ln.folder, cam, f))))
                except UserError:
                    imgs.append(image_path(extract, cam, 0).parent / f"(timestamp of sync frame {_name(f)})")
        else:
            imgs = [image_file(image_path(sync, cam, f)) for f in frames]
        for p in (*imgs, *oxts, date_dir / CAM_TO_CAM):
            inside(root, p, "file of split line " + repr(str(ln)))
        bad = miss(imgs, "image", ln)
        bad = miss(oxts, "OXTS record", ln) or bad
        if not bad:
            prelim.append((ln, tuple(imgs), date_dir, cam, sync, odometry, times))
    _raise_missing(missing)
    all_odometry = True
    for ln, imgs, date_dir, cam, sync, odometry, times in prelim:
        if odometry:
            disp, speed = displacements(sync, ln.frame, times)
            if not np.isfinite(disp).all():
                skipped.append((str(ln), "an OXTS record of frames t−1..t+1 was lost (blank timestamp, no file)"))
                continue
            if train and speed < min_speed:
                continue
        else:
            disp, all_odometry = np.full(2, np.nan, dtype=np.float32), False
        key = f"{date_dir.name}/{cam}/{'raw' if raw else 'rect'}"
        if key not in cams:
            cams[key] = kitti_camera(date_dir, cam, raw=raw)
        samples.append(Sample(ln, imgs, disp, None, key))
    return samples, cams, all_odometry, skipped


# ---------------------------------------------------------------- writing
class Writer:
    """Writes a KITTI raw tree under ``root``.

    ``date`` writes a date's calibration files. ``drive`` gives a ``DriveWriter`` for one ``_sync`` or
    ``_extract`` folder. ``splits`` writes the split files.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def date(self, date: str, cam_to_cam: str, velo_to_cam: str, native: dict[str, Camera] | None = None) -> Path:
        """Make ``<date>/`` with its ``calib_cam_to_cam.txt`` and ``calib_velo_to_cam.txt`` texts.

        The texts come from ``calib.kitti``'s writers. A ``calib_cam_XX.yaml`` is written per camera of ``native``.
        """
        d = self.root / date
        d.mkdir(parents=True)
        (d / CAM_TO_CAM).write_text(cam_to_cam)
        (d / VELO_TO_CAM).write_text(velo_to_cam)
        if native:
            from ...calib import write_camera

            for cam, c in native.items():
                write_camera(c, native_calibration(d, cam))
        return d

    def drive(self, date: str, drive: str, kind: str, cams, stamps_ns: list[int]) -> DriveWriter:
        """The ``<date>/<drive>_<kind>`` folder for cameras ``cams``. ``kind`` is ``sync`` or ``extract``.

        Every stream is stamped with ``stamps_ns``: one per frame, in ns since the epoch.
        """
        return DriveWriter(self.root / date / f"{drive}_{kind}", tuple(cams), stamps_ns, kind == "sync")

    def splits(self, lines: dict[str, list[str]], name: str = "eigen") -> None:
        """``splits/<name>/<kind>_files.txt`` of every kind in ``lines``, which hold ``split_line`` texts."""
        _io.write_splits(self.root, lines, name)


class DriveWriter:
    """One drive folder, created with its streams' folders, ``oxts/dataformat.txt`` and every stream's
    ``timestamps.txt``.

    Then ``frame``, ``lidar`` and ``oxts`` write frame ``f``'s files. With ``groundtruth``, each frame also
    gets its ``proj_depth/groundtruth`` PNG: the sync folders do.
    """

    def __init__(self, folder: Path, cams: tuple[str, ...], stamps_ns: list[int], groundtruth: bool) -> None:
        self.folder, self.cams, self.groundtruth = Path(folder), cams, groundtruth
        d = self.folder
        for stream in (VELODYNE, OXTS):
            (d / stream / "data").mkdir(parents=True)
        (d / OXTS / "dataformat.txt").write_text(KF.OXTS_DATAFORMAT)
        for stream in (VELODYNE, OXTS, *(f"image_{c}" for c in cams)):
            (d / stream).mkdir(parents=True, exist_ok=True)
            KF.write_timestamps(stream_timestamps(d, stream), stamps_ns)
        for c in cams:
            for p in (image_path(d, c, 0), dense_path(d, "dense_depth", c, 0), dense_path(d, "dense_distance", c, 0)):
                p.parent.mkdir(parents=True)
            if groundtruth:
                groundtruth_path(d, c, 0).parent.mkdir(parents=True)

    def frame(self, cam: str, f: int, rgb: np.ndarray, depth: np.ndarray, distance: np.ndarray) -> None:
        """Frame ``f`` of camera ``cam``: the image, its dense z-depth and distance, and in a sync folder the ground
        truth.

        The image is RGB float ``(H, W, 3)`` in ``[0, 1]``. Depth and distance are float32 ``(H, W)`` metres.
        The ground truth is the uint16 PNG.
        """
        d = self.folder
        _io.write_png(image_path(d, cam, f), rgb)
        np.save(dense_path(d, "dense_depth", cam, f), depth)
        np.save(dense_path(d, "dense_distance", cam, f), distance)
        if self.groundtruth:
            _io.write_depth_png(groundtruth_path(d, cam, f), depth)

    def lidar(self, f: int, points: np.ndarray) -> Path:
        """Frame ``f``'s LiDAR sweep ``(N, 4)``: x, y, z and reflectance in the LiDAR frame, as float32."""
        path = velodyne_path(self.folder, f)
        np.asarray(points).astype(np.float32).tofile(path)
        return path

    def link_lidar(self, f: int, source: Path) -> None:
        """Frame ``f``'s sweep is ``source``, the same instant's in another folder: hard-linked."""
        _io.link_or_copy(source, velodyne_path(self.folder, f))

    def oxts(self, f: int, values: dict[str, float]) -> None:
        """Frame ``f``'s OXTS record: the 30 named fields of ``kitti_files.OXTS_FIELDS``."""
        oxts_path(self.folder, f).write_text(KF.format_oxts(values) + "\n")


# ---------------------------------------------------------------- synthesis
def write_synthetic(opts, setup, root: Path, progress) -> dict:
    """``urdn synth --layout kitti``: every date's drives and the splits. There is one date unless ``opts.dates`` > 1.
    """
    from ..synthetic.writer import KITTI_DATES, date_setup, perturbed_cameras

    out_writer = Writer(root)
    multi = opts.dates > 1
    n_rigs = 2 if setup.right is not None else 1
    counter = {"done": 0, "total": opts.dates * opts.sequences * (2 * opts.frames + 2) * n_rigs}
    lines: dict[str, list[str]] = {}
    drives, cameras = [], {}
    for d in range(opts.dates):
        date = KITTI_DATES[d]
        su = setup
        if d > 0:
            rng = np.random.default_rng(np.random.SeedSequence([opts.seed, d, 2011]))
            su = date_setup(setup, perturbed_cameras(setup.kitti_cams, rng, focal=opts.focal_spread))
        res = _write_date(opts, su, out_writer, date, d, progress, counter, multi)
        drives += res["drives"]
        cameras[date] = {cid: r.camera.to_dict() for cid, r in (("02", su.raw), *((("03", su.right[0]),)
                                                                                 if su.right else ()))}
        for kind, ls in res["lines"].items():
            lines.setdefault(kind, []).extend(ls)
    out_writer.splits(lines)
    if multi:
        out_writer.splits({k: lines[k] for k in ("train", "val")}, "eigen_zhou")
    out = {"sequences": opts.sequences, "frames": opts.frames, "drives": drives,
           "camera": setup.raw.camera.to_dict(), "rectified_camera": setup.rect.camera.to_dict(),
           "splits": {k: len(v) for k, v in lines.items()}, "rendered": counter["done"]}
    if multi:
        out.update(dates=list(KITTI_DATES[:opts.dates]), cameras=cameras)
    return out


def _write_date(opts, setup, out_writer, date: str, di: int, progress, counter: dict,
                      multi: bool) -> dict:
    """One recording date: its calibration and ``opts.sequences`` drives, through the KITTI layout's
    ``Writer`` ``out_writer``. Returns the drives' names and split lines."""
    import datetime as _dt

    from ..synthetic import lidar
    from ..synthetic.parallel import ahead
    from ..synthetic.render import CameraRenderer
    from ..synthetic.writer import (
        BASE_TIME,
        LAT0,
        LON0,
        SyntheticSequence,
        kitti_cam_to_cam_text,
        kitti_velo_to_cam_text,
        oxts_values,
        split_sequences,
    )

    rigs = {"02": (setup.raw, setup.rect)}
    if setup.right is not None:
        rigs["03"] = setup.right
    native = {cid: raw.camera for cid, (raw, _) in rigs.items()} if setup.raw.camera.model != "brown_conrady" else None
    out_writer.date(date, kitti_cam_to_cam_text(setup.kitti_cams), kitti_velo_to_cam_text(), native)
    renderers = {cid: (CameraRenderer(raw.camera, raw.T_vehicle_from_cam, opts.antialias, device=opts.device),
                       CameraRenderer(rect.camera, rect.T_vehicle_from_cam, opts.antialias, device=opts.device))
                 for cid, (raw, rect) in rigs.items()}
    T_vehicle_from_velo = setup.raw.T_vehicle_from_lidar
    N = opts.frames
    total = counter["total"]
    done = counter["done"]
    split_of = split_sequences(opts.sequences, opts.test_sequences)
    lines: dict[str, list[str]] = {k: [] for k in split_of}
    scale = np.cos(LAT0 * np.pi / 180)
    mx0, my0 = KF.latlon_to_mercator(LAT0, LON0, scale)
    drives = []
    for s in range(opts.sequences):
        seq = SyntheticSequence(opts, s + di * opts.sequences, -1, N)  # every date its own streets
        if di:
            day = _dt.datetime.strptime(date, "%Y_%m_%d") - BASE_TIME.replace(hour=0, minute=0, second=0)
            seq.t0_ns += int(day.total_seconds()) * 10**9 - di * opts.sequences * 600 * 10**9
        scans: dict[int, Path] = {}
        drive = f"{date}_drive_{s + 1:04d}"
        drives.append(drive)
        for kind, part in (("sync", range(1, N + 1)), ("extract", range(0, N + 2))):
            delays = seq.extract_delay if kind == "extract" else np.zeros(len(seq.k))
            dw = out_writer.drive(date, drive, kind, rigs, [seq.ns(i, float(delays[i])) for i in part])
            state = seq.traj.state(seq.times + delays)
            for cid, (raw_r, rect_r) in renderers.items():
                renderer = rect_r if kind == "sync" else raw_r
                frames = ahead(lambda i, r=renderer, q=seq: r.render(q.world, float(q.times[i]), q.pose(i), threads=1),
                               part)  # frames side by side, one thread each (parallel.ahead)
                for f, frame in enumerate(frames):
                    dw.frame(cid, f, frame.rgb, frame.depth, frame.distance)
                    done += 1
                    if progress:
                        progress(done, total)
            sweeps = ahead(lambda i, q=seq: lidar.scan(q.world, float(q.times[i]), q.pose(i) @ T_vehicle_from_velo,
                                                        opts.lidar_azimuth_step, device=opts.device, threads=1),
                           [i for i in part if i not in scans])
            for f, i in enumerate(part):
                if i in scans:  # the same sweep as the sync frame's (the same instant)
                    dw.link_lidar(f, scans[i])
                else:
                    scans[i] = dw.lidar(f, next(sweeps))
                dw.oxts(f, oxts_values(state, i, scale, mx0, my0, seq.speed_error(i)))
        for kind, seqs in split_of.items():
            if s in seqs:
                sides = ("l", "r") if (kind == "train" or multi) and "03" in rigs else ("l",)
                lines[kind] += [split_line(date, drive, f, side) for f in range(1, N - 1) for side in sides]
    counter["done"] = done
    return {"drives": drives, "lines": lines}


#: ``urdn synth --layout kitti``: 10 Hz, KITTI raw's rate; the rectified rigs too; up to 5 dates
SYNTHESIS = (Synthesis("kitti", 10.0, "urdn_cli.data.layouts.kitti_raw:write_synthetic", rectified=True, dates=True),)
