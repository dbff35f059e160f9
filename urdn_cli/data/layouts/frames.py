"""The frames layout: your own camera's recording, a folder of images or one video file, with its calibration.

It holds every path of the layout, how it is read, and how ``urdn synth --layout frames`` writes it::

    images/<name>.png|.jpg|...    the frames, in name order (numeric names: in numeric order); or the
                                  images directly in the folder; or one video file (<name>.mp4, .mov,
                                  .avi, .mkv, .webm, .m4v), decoded with OpenCV's FFmpeg
    <calibration>                 exactly one calibration file in any format urdn reads (.yaml, .yml,
                                  .json, .txt, .xml; ``urdn calib show`` reads it), at the frames' size
    times.txt                     optional: one time in seconds per frame (KITTI odometry's times.txt)
    speed.csv                     optional ego speed: rows ``timestamp,speed`` (s, m/s; a header line
                                  is allowed); or instead a KITTI ``oxts/`` folder (timestamps.txt,
                                  data/%010d.txt: the forward speed vf) or a WoodScape ``vehicle_data/``
                                  folder (JSONs ``{"timestamp": µs, "ego_speed": km/h}``)
    ground_truth/{dense_depth,dense_distance}/%06d.npy    urdn synth's float32 metres per frame index
    splits/<split>/{train,val,test}_files.txt             optional; lines ``frames <index> l``

Frame times come from ``times.txt``. Else they come from the file names, when every stem is a number
of at least 1e8. ``1617181920.25`` or an integer of 10 digits is seconds; 13 digits are ms, 16 µs and
19 ns. Else they come from the video's frame rate. Speed needs times, on the same clock as its own.
Without speed the run is scale-ambiguous: ``has_odometry`` is False. Its depths are then up to an
unknown scale, and ``urdn eval`` offers ``--median-scaling``. Without split files every split is the
recording's frames with both neighbours, by ``default_lines``. The first 80 % are train, the next
10 % val and the last 10 % test. With fewer than 30, each split holds all of them.

A video is decoded once into JPEG frames in the cache, by ``decoded_frames``. The cache is
``<root>/.urdn_cache``, else ``~/.cache/urdn``. A 1080p frame takes about 0.5 MB. After that the video
is read as a folder of images. Everything is checked when the recording is opened, by ``recording``:

- every image's size, from its header;
- that the video decodes;
- the calibration's size against the frames';
- times and speed. No speed may be negative or non-finite, and times must rise. No gap may be longer
  than ``max(GAP_SECONDS, 3 × the median spacing)``. Every used frame's time must lie within the speed's.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...cameras import Camera
from ...errors import UserError
from ...inputs import read_text, regular_file
from ..dataset import Sample
from ..paths import FramePaths, _opt
from ..split_files import SplitLine
from . import Synthesis, _lines

NAME = "frames"
WRITER = "frames"
FISHEYE = True  # your own lens, scored as WoodScape's: distance along the ray, 40 m (Layout.fisheye)

IMAGES = "images"
TIMES = "times.txt"
SPEED = "speed.csv"
OXTS = "oxts"
VEHICLE = "vehicle_data"
GROUND_TRUTH = "ground_truth"
SOURCE = "frames"  # the split lines' folder: the recording's one source
VIDEO_NAME = "frames.mp4"  # what urdn synth --video writes
CALIBRATION_NAME = "calibration.yaml"  # what urdn synth writes
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v")
CALIB_SUFFIXES = (".yaml", ".yml", ".json", ".txt", ".xml")
GAP_SECONDS = 1.0
#: fewer usable frames than this: every split is all of them (too short to hold any out)
MIN_HELD_OUT = 30
_NUMBER = re.compile(r"^\d+(\.\d+)?$")


# ---------------------------------------------------------------- paths
def dense_path(root: Path, what: str, i: int) -> Path:
    """``ground_truth/<dense_depth|dense_distance>/%06d.npy`` of frame ``i``."""
    return Path(root) / GROUND_TRUTH / what / f"{i:06d}.npy"


def split_line(i: int) -> str:
    """The split line of frame ``i``: ``frames %010d l``."""
    return format_line(SplitLine(SOURCE, int(i), "l"))


LINE_SYNTAX = f"'{SOURCE} <frame> l'"


def parse_line(text: str) -> SplitLine | None:
    """Monodepth2's ``<folder> <frame> <side>`` -> SplitLine, or None when not in that syntax.

    ValueError for a bad side or frame. The folder is ``frames``, the recording's one source.
    """
    return _lines.parse(text)


def format_line(line: SplitLine) -> str:
    """``frames %010d l``: the line as split files, reports and caches name it."""
    return _lines.text(line)


def _files(root: Path) -> list[Path]:
    try:
        return sorted(p for p in Path(root).iterdir() if p.is_file())
    except OSError as e:
        raise UserError(f"cannot list the folder: {e.__class__.__name__}", root) from None


def _image_files(folder: Path) -> list[Path]:
    return [p for p in _files(folder) if p.suffix.lower() in IMAGE_SUFFIXES]


def _videos(root: Path) -> list[Path]:
    return [p for p in _files(root) if p.suffix.lower() in VIDEO_SUFFIXES]


def detect(root: Path) -> bool:
    """An ``images/`` folder, a video file, or image files directly in the folder."""
    root = Path(root)
    return (root / IMAGES).is_dir() or bool(_videos(root)) or bool(_image_files(root))


# ---------------------------------------------------------------- decoding
@contextlib.contextmanager
def _quiet_stderr():
    """FFmpeg's own log lines, e.g. ``moov atom not found``, off the terminal while OpenCV opens a video."""
    try:
        fd = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


def decoded_frames(video: Path, cache: Path | None = None) -> list[Path]:
    """The frames of ``video`` as JPEG files of quality 95, in ``<cache>/frames-<key>/%06d.jpg``.

    They are decoded once per video version and reused after. The key is the video's resolved path, size
    and mtime. ``cache`` defaults to the evaluation's cache folder: ``<data root>/.urdn_cache``, else
    ``~/.cache/urdn``. They are written beside and renamed into place. So an interrupted decode leaves
    nothing that is reused. UserError when the video does not decode; nothing is written then. UserError
    when it declares a frame size over ``images.MAX_PIXELS``, checked before the first frame is decoded.
    UserError when it decodes to fewer than 95 % of the frames its container lists.
    """
    import hashlib
    import shutil

    import cv2

    video = Path(video)
    if cache is None:
        from ..cache_folder import default_dir

        cache = default_dir(video.parent)
    st = regular_file(video, "video file")  # a FIFO would block FFmpeg: refused, never opened
    key = hashlib.sha256(f"{video.resolve()}|{st.st_size}|{st.st_mtime_ns}".encode()).hexdigest()[:16]
    folder = Path(cache) / f"frames-{key}"
    done = folder / "count.txt"
    if done.is_file():
        n = int(done.read_text().split()[0])
        return [folder / f"{i:06d}.jpg" for i in range(n)]
    bad = "cannot decode video (corrupt, truncated, or a codec OpenCV's FFmpeg lacks)"
    with _quiet_stderr():
        cap = cv2.VideoCapture(str(video))
    try:
        if cap.isOpened():  # the container's frame size, bounded before a frame is decoded
            from ...images import check_size

            check_size(int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), video, "video")
        with _quiet_stderr():
            ok, img = cap.read() if cap.isOpened() else (False, None)
        if not ok:
            raise UserError(bad, video)
        listed = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        tmp = Path(cache) / f".frames-{key}.partial-{os.getpid()}"
        made = not Path(cache).exists()  # removed again if the decode fails: nothing is left
        tmp.mkdir(parents=True, exist_ok=True)
        try:
            n = 0
            while ok:
                if not cv2.imwrite(str(tmp / f"{n:06d}.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 95]):
                    raise UserError(f"cannot write decoded frames under {cache}", video)
                n += 1
                with _quiet_stderr():
                    ok, img = cap.read()
            if listed > 0 and n < 0.95 * listed - 1:
                raise UserError(f"decodes to {n} of the {listed} frames it lists (truncated?)", video)
            (tmp / "count.txt").write_text(f"{n}\n")
            try:
                os.replace(tmp, folder)
            except OSError:  # another process decoded it first
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            if made:
                with contextlib.suppress(OSError):
                    Path(cache).rmdir()
            raise
    finally:
        cap.release()
    return [folder / f"{i:06d}.jpg" for i in range(n)]


def video_fps(video: Path) -> float | None:
    """The frame rate a video's container states, or None."""
    import cv2

    regular_file(video, "video file")
    with _quiet_stderr():
        cap = cv2.VideoCapture(str(video))
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0) if cap.isOpened() else 0.0
    finally:
        cap.release()
    return fps if np.isfinite(fps) and fps > 0 else None


def _image_size(path: Path) -> tuple[int, int]:
    """``(W, H)`` from the image's header, by ``images.image_size``: bounded, no pixel decoded.

    Pillow is not a dependency. UserError when it is not an image.
    """
    from ...images import image_size

    return image_size(path)


# ---------------------------------------------------------------- times and speed
def name_times(paths: list[Path]) -> np.ndarray | None:
    """Seconds from the file names, as the module docstring says; None when they are not all times."""
    stems = [p.stem for p in paths]
    if not stems or not all(_NUMBER.match(s) for s in stems):
        return None
    out = []
    for s in stems:
        if "." in s:
            v = float(s)
        else:
            n = int(s)
            v = n / 1e9 if n >= 10**17 else n / 1e6 if n >= 10**14 else n / 1e3 if n >= 10**11 else float(n)
        out.append(v)
    t = np.array(out, dtype=np.float64)
    return t if t.min() >= 1e8 else None


def read_times(path: Path, n: int) -> np.ndarray:
    """``times.txt``: one rising time in seconds per frame. UserError naming the line."""
    try:
        lines = [ln for ln in read_text(path, "frame times file").splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read frame times: {e.__class__.__name__}", path) from None
    t = np.empty(len(lines))
    for k, ln in enumerate(lines):
        try:
            t[k] = float(ln.split()[0])
        except ValueError:
            raise UserError(f"line {k + 1}: not a time in seconds: {ln[:40]!r}", path) from None
        if not np.isfinite(t[k]):
            raise UserError(f"line {k + 1}: not a finite time: {ln[:40]!r}", path)
        if k and t[k] <= t[k - 1]:
            raise UserError(f"line {k + 1}: time {t[k]:g} s is not after the line before's {t[k - 1]:g} s", path)
    if len(t) != n:
        raise UserError(f"holds {len(t)} times but the recording has {n} frames", path)
    return t


def read_speed_csv(path: Path) -> np.ndarray:
    """``speed.csv`` -> ``(N, 2)`` float64 of time in s and speed in m/s, as written. UserError naming the line."""
    try:
        text = read_text(path, "speed file")
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read speed file: {e.__class__.__name__}", path) from None
    rows, lines = [], []
    for k, ln in enumerate(text.splitlines(), 1):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        parts = [x for x in re.split(r"[,;\s]+", ln.strip()) if x]
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            if not rows and not lines:  # a header line
                lines.append(k)
                continue
            raise UserError(f"line {k}: expected 'timestamp,speed' numbers, got {ln[:40]!r}", path) from None
        if len(vals) != 2:
            raise UserError(f"line {k}: expected 2 values (timestamp, speed), got {len(vals)}", path)
        rows.append((k, *vals))
    if len(rows) < 2:
        raise UserError(f"holds {len(rows)} speed row(s); need at least 2", path)
    arr = np.array(rows, dtype=np.float64)
    check_speed(arr[:, 1], arr[:, 2], path, arr[:, 0].astype(int))
    return arr[:, 1:]


def check_speed(t: np.ndarray, v: np.ndarray, where: Path, rows: np.ndarray | None = None) -> None:
    """UserError for a non-finite or negative speed, for times that do not rise, or for a long gap.

    A gap is long past ``max(GAP_SECONDS, 3 × the median spacing)``. ``rows`` names the file's lines;
    without it, sample indices are named.
    """
    name = (lambda i: f"line {rows[i]}") if rows is not None else (lambda i: f"sample {i + 1}")
    for i in range(len(t)):
        if not (np.isfinite(t[i]) and np.isfinite(v[i])):
            raise UserError(f"{name(i)}: not finite (time {t[i]}, speed {v[i]})", where)
        if v[i] < 0:
            raise UserError(f"{name(i)}: negative speed {v[i]:g} m/s (speed is the magnitude, m/s)", where)
        if i and t[i] <= t[i - 1]:
            raise UserError(f"{name(i)}: time {t[i]:g} s is not after the one before ({t[i - 1]:g} s)", where)
    dt = np.diff(t)
    limit = max(GAP_SECONDS, 3.0 * float(np.median(dt)))
    gaps = np.flatnonzero(dt > limit)
    if gaps.size:
        i = int(gaps[0])
        raise UserError(f"{name(i + 1)}: a gap of {dt[i]:.3g} s after time {t[i]:g} s (at most {limit:.3g} s "
                        "between speed samples)", where)


def read_speed(root: Path) -> tuple[np.ndarray, np.ndarray, str] | None:
    """``(times s, speeds m/s, source)`` of the recording's ego speed, or None when it has none."""
    root = Path(root)
    found = [n for n in (SPEED, OXTS, VEHICLE) if (root / n).exists()]
    if len(found) > 1:
        raise UserError(f"two speed sources ({found[0]} and {found[1]}): keep one", root)
    if not found:
        return None
    src = root / found[0]
    if found[0] == SPEED:
        a = read_speed_csv(src)
        return a[:, 0], a[:, 1], SPEED
    if found[0] == OXTS:
        from .kitti_raw import read_drive_oxts

        t, rec = read_drive_oxts(root)
        if len(t) < 2:
            raise UserError(f"holds {len(t)} OXTS record(s); need at least 2", src)
        t, v = np.asarray(t, np.float64), rec[:, 8].astype(np.float64)  # vf: forward speed
    else:
        from ..woodscape import read_vehicle

        recs = sorted({read_vehicle(p) for p in sorted(src.rglob("*.json"))})
        if len(recs) < 2:
            raise UserError(f"holds {len(recs)} vehicle record(s); need at least 2", src)
        t = np.array([r[0] for r in recs], np.float64) * 1e-6
        v = np.array([r[1] for r in recs], np.float64)
        keep = np.concatenate([[True], np.diff(t) > 0])  # rgb_images/ and previous_images/ repeat instants
        t, v = t[keep], v[keep]
    check_speed(t, v, src)
    return t, v, found[0]


# ---------------------------------------------------------------- the recording
@dataclass(frozen=True)
class Recording:
    """A frames folder, checked.

    ``frames`` holds one image file per frame; a video's come from ``decoded_frames``. ``size`` is
    ``(W, H)``. ``video`` is the video, or None. ``times`` is ``(N,)`` s or None, with where it came from.
    The calibration file and its ``camera`` follow. The ego speed is ``(M,)`` s and ``(M,)`` m/s, or None,
    with its source.
    """

    root: Path
    frames: tuple[Path, ...]
    size: tuple[int, int]
    video: Path | None
    fps: float | None
    times: np.ndarray | None
    times_from: str | None
    calibration: Path
    camera: Camera
    speed: tuple[np.ndarray, np.ndarray] | None
    speed_from: str | None

    def speed_at(self, t: np.ndarray) -> np.ndarray:
        """Speed in m/s interpolated at times ``t`` in s. UserError for times outside the speed's."""
        ts, vs = self.speed
        out = (t < ts[0] - 1e-6) | (t > ts[-1] + 1e-6)
        if out.any():
            bad = float(t[np.flatnonzero(out)[0]])
            raise UserError(f"frame time {bad:g} s is outside the speed's times {ts[0]:g}..{ts[-1]:g} s "
                            "(the same clock as the frames'?)", self.root / self.speed_from)
        return np.interp(t, ts, vs)

    def displacements(self, i: int) -> tuple[np.ndarray, float]:
        """Metres travelled i−1→i and i→i+1, float32 ``(2,)``, and the mean speed over the three frames in m/s.

        Each displacement is the mean of its two ends' speeds × Δt.
        """
        t = self.times[i - 1:i + 2]
        v = self.speed_at(t)
        d = 0.5 * (v[:-1] + v[1:]) * np.diff(t)
        return d.astype(np.float32), float(np.mean(v))


def calibration_candidates(root: Path) -> list[Path]:
    """Files directly in ``root`` that may be the calibration: ``CALIB_SUFFIXES``, but not ``times.txt``."""
    return [p for p in _files(root) if p.suffix.lower() in CALIB_SUFFIXES and p.name != TIMES
            and not p.name.lower().startswith(("readme", "license", "notes"))]


def _stamp(root: Path) -> tuple:
    """What the cached recording depends on: the folders' and every top-level file's mtime and size.

    A times.txt, speed.csv or calibration edited in place changes no folder's mtime.
    """
    out = []
    for p in (root, root / IMAGES, root / OXTS, root / VEHICLE):
        try:
            st = p.stat()
            out.append((p.name, st.st_mtime_ns, st.st_size))
        except OSError:
            out.append(None)
    try:
        for p in sorted(root.iterdir()):
            if p.is_file():
                st = p.stat()
                out.append((p.name, st.st_mtime_ns, st.st_size))
    except OSError:
        pass
    return tuple(out)


def recording(root: str | Path) -> Recording:
    """The checked recording of a frames folder, as the module docstring says, cached per folder version."""
    root = Path(root)
    if not root.is_dir():
        raise UserError("dataset folder not found", root)
    return _recording(str(root), _stamp(root))


def _frame_order(paths: list[Path]) -> list[Path]:
    if paths and all(_NUMBER.match(p.stem) for p in paths):
        return sorted(paths, key=lambda p: (float(p.stem), p.name))
    return sorted(paths, key=lambda p: p.name)


@functools.lru_cache(maxsize=16)
def _recording(root_text: str, _stamp: tuple) -> Recording:
    root = Path(root_text)
    videos = _videos(root)
    folder = root / IMAGES if (root / IMAGES).is_dir() else root
    images = _image_files(folder)
    if len(videos) > 1:
        raise UserError(f"{len(videos)} videos ({videos[0].name}, {videos[1].name}, ...): a frames folder holds "
                        "one recording", root)
    if videos and (root / IMAGES).is_dir():
        raise UserError(f"both a video ({videos[0].name}) and an {IMAGES}/ folder: keep one", root)
    video = videos[0] if videos else None
    fps = None
    if video is not None:
        frames = tuple(decoded_frames(video))
        size = _image_size(frames[0])
        fps = video_fps(video)
    else:
        if not images:
            raise UserError(f"no frames: no {', '.join(IMAGE_SUFFIXES)} images and no video", folder)
        images = _frame_order(images)
        size = _image_size(images[0])
        for p in images[1:]:
            s = _image_size(p)
            if s != size:
                raise UserError(f"frames differ in size: this one is {s[0]}x{s[1]}, {images[0].name} is "
                                f"{size[0]}x{size[1]} (one camera, one size)", p)
        frames = tuple(images)
    if len(frames) < 3:
        raise UserError(f"{len(frames)} frame(s): training needs at least 3 (t-1, t, t+1)", video or folder)
    cands = calibration_candidates(root)
    if not cands:
        raise UserError(f"no calibration file (one file of {', '.join(CALIB_SUFFIXES)} in any format urdn reads "
                        "beside the frames)", root)
    if len(cands) > 1:
        raise UserError(f"{len(cands)} calibration candidates ({', '.join(p.name for p in cands[:3])}): keep one",
                        root)
    from ...calib import read_camera

    camera = read_camera(cands[0])
    if (camera.width, camera.height) != tuple(size):
        raise UserError(f"calibration is {camera.width}x{camera.height} but the frames are {size[0]}x{size[1]} "
                        "(calibrate at the recording's size, or convert it: urdn calib convert --size)", cands[0])
    times, times_from = None, None
    if (root / TIMES).exists():
        times, times_from = read_times(root / TIMES, len(frames)), TIMES
    elif video is None and (t := name_times(list(frames))) is not None:
        if np.any(np.diff(t) <= 0):
            raise UserError("the file names' times repeat", folder)
        times, times_from = t, "file names"
    elif video is not None and fps:
        times, times_from = np.arange(len(frames)) / fps, "frame rate"
    speed = read_speed(root)
    if speed is not None and times is None:
        raise UserError(f"the speed ({speed[2]}) needs the frames' times: add {TIMES} (one time in seconds per "
                        "frame, the speed's clock)", root)
    return Recording(root, frames, (int(size[0]), int(size[1])), video, fps, times, times_from, cands[0], camera,
                     None if speed is None else (speed[0], speed[1]), None if speed is None else speed[2])


# ---------------------------------------------------------------- reading (the Layout API)
def default_lines(root: Path, kind: str) -> list[SplitLine]:
    """The split ``kind`` of a recording without split files: train, val or test, as the module docstring says."""
    return [SplitLine(SOURCE, i, "l", format_line) for i in split_indices(len(recording(root).frames), kind)]


def _index(rec: Recording, line: SplitLine, need_neighbours: bool) -> int:
    if line.folder != SOURCE:
        raise UserError(f"split line {line}: a frames folder's lines are '{SOURCE} <frame index> l'", rec.root)
    lo, hi = (1, len(rec.frames) - 2) if need_neighbours else (0, len(rec.frames) - 1)
    if not lo <= line.frame <= hi:
        raise UserError(f"split line {line}: frame {line.frame} is not in {lo}..{hi} (the recording has "
                        f"{len(rec.frames)} frames)", rec.root)
    return line.frame


def frame_paths(root: Path, line: SplitLine, raw: bool = True) -> FramePaths:
    """The files of one frame. ``raw`` is unused: the frames are the camera's own."""
    rec = recording(root)
    i = _index(rec, line, False)
    return FramePaths(image=rec.frames[i], velodyne=None, dense_depth=_opt(dense_path(root, "dense_depth", i)),
                      dense_distance=_opt(dense_path(root, "dense_distance", i)), improved_gt=None,
                      calib_dir=rec.calibration, camera_id=SOURCE)


def calibration_file(fp: FramePaths) -> Path:
    """The recording's one calibration file."""
    return Path(fp.calib_dir)


def calibration_key(line: SplitLine, fp: FramePaths) -> str:
    """``frames/<calibration file name>``: the recording is one calibration."""
    return f"{SOURCE}/{Path(fp.calib_dir).name}"


def samples(root: Path, lines: list[SplitLine], raw: bool, train: bool, min_speed: float, crops=None):
    """Samples ``(i−1, i, i+1)`` of the split's frames. Returns ``(samples, {key: camera}, has odometry)``.

    With speed, each has its displacements, and training splits leave out frames slower than
    ``min_speed`` m/s. Without speed they are NaN. ``raw`` and ``crops`` are unused.
    """
    rec = recording(root)
    key = f"{SOURCE}/{rec.calibration.name}"
    out = []
    for ln in lines:
        i = _index(rec, ln, True)
        if rec.speed is not None:
            disp, speed = rec.displacements(i)
            if train and speed < min_speed:
                continue
        else:
            disp = np.full(2, np.nan, dtype=np.float32)
        out.append(Sample(ln, (rec.frames[i - 1], rec.frames[i], rec.frames[i + 1]), disp, None, key))
    return out, {key: rec.camera}, rec.speed is not None


def describe(root: Path) -> dict:
    """What the recording is, for a training header: source, frames, size, and the sources of times and speed."""
    rec = recording(root)
    return {"source": str(rec.video) if rec.video else str(Path(rec.frames[0]).parent), "frames": len(rec.frames),
            "size": list(rec.size), "times": rec.times_from, "speed": rec.speed_from,
            "calibration": str(rec.calibration)}


# ---------------------------------------------------------------- writing
class Writer:
    """Writes a frames folder under ``root``.

    It writes the frames as ``images/%06d.png``, or as one video, ``VIDEO_NAME``, in mp4v. It writes the
    calibration, ``CALIBRATION_NAME``, then ``times.txt``, ``speed.csv`` and the dense ground truth.
    """

    def __init__(self, root: Path, video: bool = False, fps: float = 10.0) -> None:
        self.root, self.video, self.fps = Path(root), video, float(fps)
        self.root.mkdir(parents=True, exist_ok=True)
        for what in ("dense_depth", "dense_distance"):
            (self.root / GROUND_TRUTH / what).mkdir(parents=True)
        if not video:
            (self.root / IMAGES).mkdir()
        self._vw = None
        self.count = 0

    def frame(self, rgb: np.ndarray, depth: np.ndarray, distance: np.ndarray) -> None:
        """The next frame: RGB float ``(H, W, 3)`` in ``[0, 1]``, with its z-depth and distance, float32 ``(H, W)`` m.
        """
        from . import _io

        i = self.count
        if self.video:
            import cv2

            img = np.clip(np.rint(rgb[..., ::-1] * 255.0), 0, 255).astype(np.uint8)
            if self._vw is None:
                path = self.root / VIDEO_NAME
                self._vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps,
                                           (img.shape[1], img.shape[0]))
                if not self._vw.isOpened():
                    raise OSError(f"cannot write {path}")
            self._vw.write(img)
        else:
            _io.write_png(self.root / IMAGES / f"{i:06d}.png", rgb)
        np.save(dense_path(self.root, "dense_depth", i), np.asarray(depth, np.float32))
        np.save(dense_path(self.root, "dense_distance", i), np.asarray(distance, np.float32))
        self.count += 1

    def close(self) -> None:
        if self._vw is not None:
            self._vw.release()
            self._vw = None

    def calibration(self, camera: Camera) -> Path:
        from ...calib import write_camera

        return write_camera(camera, self.root / CALIBRATION_NAME)

    def times(self, t: np.ndarray) -> None:
        """``times.txt``: one time in seconds per frame."""
        (self.root / TIMES).write_text("".join(f"{x:.6f}\n" for x in t))

    def speed(self, t: np.ndarray, v: np.ndarray) -> None:
        """``speed.csv``: a header, then ``timestamp,speed`` rows, in s and m/s."""
        (self.root / SPEED).write_text("timestamp,speed\n" + "".join(f"{a:.6f},{b:.6f}\n" for a, b in zip(t, v,
                                                                                                         strict=True)))


#: speed samples per second in urdn synth's speed.csv (a logger's own rate, not the frames')
SPEED_HZ = 20.0


def write_synthetic(opts, setup, root: Path, progress) -> dict:
    """``urdn synth --layout frames``: one recording of ``sequences × frames`` frames, through ``Writer``.

    A video is one drive. With ``opts.extra["video"]`` the frames go to ``frames.mp4`` instead of
    ``images/``. Its ``speed.csv`` samples the true speed at ``SPEED_HZ`` over the recording. Those times
    are on the frames' clock, 0 at the first frame. No split files are written: the layout's
    ``default_lines`` split it.
    """
    from ..synthetic.parallel import ahead
    from ..synthetic.render import CameraRenderer
    from ..synthetic.writer import SyntheticSequence

    n = opts.frames * opts.sequences
    cam = setup.raw.camera
    w = Writer(root, bool(opts.extra.get("video")), opts.fps)
    seq = SyntheticSequence(opts, 0, 0, n - 1)
    renderer = CameraRenderer(cam, setup.raw.T_vehicle_from_cam, opts.antialias, device=opts.device)
    try:
        frames = ahead(lambda i: renderer.render(seq.world, float(seq.times[i]), seq.pose(i), threads=1), range(n))
        for i, frame in enumerate(frames):
            w.frame(frame.rgb, frame.depth, frame.distance)
            if progress:
                progress(i + 1, n)
    finally:
        w.close()
    w.calibration(cam)
    t0 = float(seq.times[0])
    w.times(seq.times - t0)
    ts = np.arange(-0.1, float(seq.times[-1] - t0) + 0.1 + 1e-9, 1.0 / SPEED_HZ)
    w.speed(ts, seq.traj.state(ts + t0)["speed"])
    return {"sequences": 1, "frames": n, "camera": cam.to_dict(), "video": bool(opts.extra.get("video")),
            "splits": {k: len(split_indices(n, k)) for k in ("train", "val", "test")}, "rendered": n}


def split_indices(n: int, kind: str) -> list[int]:
    """The frame indices of split ``kind`` of a recording of ``n`` frames, as ``default_lines`` gives them."""
    centres = list(range(1, n - 1))
    m = len(centres)
    if m < MIN_HELD_OUT:
        return centres
    k = max(1, round(0.1 * m))
    return {"train": centres[:m - 2 * k], "val": centres[m - 2 * k:m - k], "test": centres[m - k:]}.get(kind, [])


#: ``urdn synth --layout frames``: 10 Hz; ``--video`` writes the recording as one video
SYNTHESIS = (Synthesis("frames", 10.0, "urdn_cli.data.layouts.frames:write_synthetic", video=True),)
