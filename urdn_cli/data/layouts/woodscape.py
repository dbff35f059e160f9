"""The WoodScape release layout: every path it holds, how it is read and how it is written.

Reading covers pairs and crops. This is the one module that knows where WoodScape keeps its files.
``<iid>`` is ``%05d_<cam>``::

    rgb_images/<iid>.png                          frame t
    previous_images/<iid>_prev.png                frame t−1
    calibration_data/calibration/<iid>.json       one per image (<iid>.yaml: urdn's native format, for
                                                  lenses WoodScape's JSON cannot hold)
    vehicle_data/{rgb_images,previous_images}/<iid>.json   {"timestamp": µs, "ego_speed": km/h}
        (or one level down, vehicle_data/vehicle_info/..., or vehicle_info/... in its place: copies of
        the CAN archive unpacked as users report it; ``vehicle_dir`` finds the first that holds them)
    masks/<cam>.png                               car-body mask (non-zero = usable), optional
    synthetic_gt/{dense_depth,dense_distance}/<iid>.npy, synthetic_gt/lidar/<iid>.bin
        (urdn synth's ground truth, which WoodScape has not released: float32 x, y, z, reflectance
        in the ISO 8855 vehicle frame)

Reading: ``detect``, ``frame_paths``, ``frame_files``, ``samples`` and ``calibration_key``. The
formats are elsewhere. ``urdn_cli.data.woodscape`` holds vehicle data and pairs. ``urdn_cli.data.crops``
holds car-body crops. ``urdn_cli.calib.woodscape`` holds the calibration JSON. Writing: ``Writer``.
``urdn synth --layout woodscape`` uses it with consecutive ids. ``--layout woodscape_release`` uses it
in the release's shape.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ...cameras import Camera
from ...errors import UserError
from .. import crops as C
from .. import woodscape as WS
from ..dataset import Sample, _missing, _raise_missing
from ..paths import FramePaths, _opt, check_inside, inside
from ..split_files import SplitLine
from . import Synthesis, _io

NAME = "woodscape"
WRITER = "woodscape_release"
FISHEYE = True  # scored as fisheye lenses: distance along the ray, 40 m (Layout.fisheye)
CAR_BODY_CROPS = True  # data.crop / --crop boxes cut the car body away (urdn_cli.data.crops)
ALWAYS_RAW = True  # no rectified frames: the raw camera whatever data.raw says

IMAGES = "rgb_images"
PREVIOUS = "previous_images"
CALIBRATION = "calibration_data/calibration"
VEHICLE = "vehicle_data"
#: where the vehicle data may be, in order (``vehicle_dir``)
VEHICLE_VARIANTS = (VEHICLE, f"{VEHICLE}/vehicle_info", "vehicle_info")
GROUND_TRUTH = "synthetic_gt"
#: every folder of the layout, as ``Writer`` makes them
FOLDERS = (IMAGES, PREVIOUS, CALIBRATION, f"{VEHICLE}/{IMAGES}", f"{VEHICLE}/{PREVIOUS}",
           f"{GROUND_TRUTH}/dense_depth", f"{GROUND_TRUTH}/dense_distance", f"{GROUND_TRUTH}/lidar")


# ---------------------------------------------------------------- paths
def image_id(frame: int, side: str) -> str:
    """``%05d_<cam>``: the name every file of one image shares."""
    return f"{frame:05d}_{side}"


def split_line(frame: int, side: str, release: bool = True) -> str:
    """A split line: OmniDet's ``00012_FV.png`` with ``release``, or the bare id ``00012_FV``."""
    return image_id(frame, side) + (".png" if release else "")


LINE_SYNTAX = "'<id>_<camera>'"
_LINE = re.compile(r"^(\d+)_([A-Za-z]{2,3})(?:\.png)?$")


def parse_line(text: str) -> SplitLine | None:
    """An image id, ``00012_FV`` or OmniDet's ``00012_FV.png`` -> SplitLine, or None when not one.

    ``folder`` is "", ``frame`` the id and ``side`` the camera.
    """
    parts = text.split()
    m = _LINE.match(parts[0]) if len(parts) == 1 else None
    return SplitLine("", int(m.group(1)), m.group(2)) if m else None


def format_line(line: SplitLine) -> str:
    """``%05d_<camera>``, the image id: the line as reports, caches and prediction files name it."""
    return image_id(line.frame, line.side)


def calibration_path(root: Path, iid: str) -> Path:
    """The image's calibration: its native ``.yaml`` when there is one, else its ``.json``."""
    d = Path(root) / CALIBRATION
    native = d / f"{iid}.yaml"
    return native if native.exists() else d / f"{iid}.json"


def vehicle_dir(root: Path) -> Path | None:
    """The folder holding the vehicle JSONs of ``rgb_images/`` or ``previous_images/``; None when none does.

    It is ``vehicle_data/``, or one of the variants ``vehicle_data/vehicle_info/`` and ``vehicle_info/``.
    Else it is ``vehicle_data/`` or ``vehicle_info/`` itself, when it exists. Its missing JSONs are then named.
    """
    for v in VEHICLE_VARIANTS:
        d = Path(root) / v
        if (d / IMAGES).is_dir() or (d / PREVIOUS).is_dir():
            return d
    return next((Path(root) / v for v in (VEHICLE, "vehicle_info") if (Path(root) / v).is_dir()), None)


def parse_image_name(stem: str) -> tuple[int, str] | None:
    """``(id, camera)`` of a release file name's stem, e.g. ``00012_FV`` or ``00012_FV_prev``; or None."""
    m = re.match(r"^(\d+)_(FV|MVL|MVR|RV)(?:_prev)?$", stem)
    return (int(m.group(1)), m.group(2)) if m else None


def mask_path(root: Path, side: str) -> Path | None:
    """``masks/<cam>.png``, or None when absent."""
    return _opt(Path(root) / "masks" / f"{side}.png")


def frame_paths(root: Path, line: SplitLine, raw: bool = True) -> FramePaths:
    """The files of one id: always the raw fisheye image. ``raw`` is unused."""
    root = Path(root)
    iid = image_id(line.frame, line.side)
    gt = root / GROUND_TRUTH
    return check_inside(root, FramePaths(  # a symlink out of the dataset is never followed
        image=root / IMAGES / f"{iid}.png", velodyne=_opt(gt / "lidar" / f"{iid}.bin"),
        dense_depth=_opt(gt / "dense_depth" / f"{iid}.npy"),
        dense_distance=_opt(gt / "dense_distance" / f"{iid}.npy"), improved_gt=None,
        calib_dir=calibration_path(root, iid), camera_id=line.side,
    ))


def calibration_file(fp: FramePaths) -> Path:
    """The file ``calib.read_camera`` reads for a frame: its own calibration."""
    return Path(fp.calib_dir)


def frame_files(root: Path, line: SplitLine) -> dict[str, Path]:
    """The files a training sample of ``line`` may use, keyed as ``urdn_cli.data.woodscape`` reads them.

    They are the t−1, t and t+1 images and their vehicle data. The t+1 ones exist only for consecutive ids.
    """
    root = Path(root)
    iid, nid = image_id(line.frame, line.side), image_id(line.frame + 1, line.side)
    v = vehicle_dir(root) or root / VEHICLE
    return {
        "prev": root / PREVIOUS / f"{iid}_prev.png",
        "cur": root / IMAGES / f"{iid}.png",
        "next": root / IMAGES / f"{nid}.png",
        "v_prev": v / PREVIOUS / f"{iid}.json",
        "v_cur": v / IMAGES / f"{iid}.json",
        "v_next": v / IMAGES / f"{nid}.json",
        "v_next_prev": v / PREVIOUS / f"{nid}.json",
        "calib": calibration_path(root, iid),
    }


# ---------------------------------------------------------------- reading
def detect(root: Path) -> bool:
    """``rgb_images/`` is there."""
    return (Path(root) / IMAGES).is_dir()


def calibration_key(line: SplitLine, fp: FramePaths) -> str:
    """``<car>/<camera>``: Car1 below id 6054, each car's four cameras."""
    return f"{C.car_of(line.frame)}/{fp.camera_id}"


def sequence_keys(lines: list[SplitLine]) -> list[str]:
    """Each line's sequence: the run of consecutive ids it belongs to, ``ids <first>-<last>``.

    ``urdn synth`` numbers a sequence's frames consecutively. The cameras of one id share its label.
    """
    ids = sorted({int(ln.frame) for ln in lines})
    label, start = {}, 0
    for k, f in enumerate(ids):
        if k and f != ids[k - 1] + 1:
            start = k
        label[f] = start
    ends = {}
    for f in ids:
        ends[label[f]] = f
    return [f"ids {ids[label[int(ln.frame)]]}-{ends[label[int(ln.frame)]]}" for ln in lines]


def samples(root: Path, lines: list[SplitLine], raw: bool, train: bool, min_speed: float, crops=None):
    """Samples of WoodScape ids: ``(previous, current)`` pairs. Returns ``(samples, cameras by key, odometry)``.

    Frame t+1 is added where the next id continues this one, as ``urdn synth``'s consecutive ids do.
    Without a ``vehicle_data/`` folder there is no odometry: NaN. With one, every image needs its vehicle
    data. Every image needs its calibration. ``raw`` is unused: the images are always raw. The key is
    ``<cam>/<sha256>``.
    """

    odometry = vehicle_dir(root) is not None
    missing: list[tuple[str, str, str]] = []
    prelim = []
    for ln in lines:
        files = frame_files(root, ln)
        for p in files.values():
            inside(root, p, "file of split line " + repr(str(ln)))
        need = {"calib": "calibration", "prev": "previous image", "cur": "image"}
        if odometry:
            need.update(v_prev="vehicle data", v_cur="vehicle data")
        bad = [(str(files[k]), what, str(ln)) for k, what in need.items() if _missing([files[k]])]
        missing += bad
        if not bad:
            prelim.append((ln, files))
    _raise_missing(missing)
    samples, cams = [], {}
    for ln, files in prelim:
        nxt = WS.next_frame(files, odometry)
        if odometry:
            disp, speed = WS.displacements(files, nxt)
            if train and speed < min_speed:
                continue
        else:
            disp = np.full(2, np.nan, dtype=np.float32)
        cam = WS.woodscape_camera(files["calib"])  # one JSON per image; equal lenses share a key below
        full = (cam.width, cam.height)
        try:
            box = C.box_for(crops, ln.frame, ln.side, full)
        except ValueError as e:
            raise UserError(str(e), files["calib"]) from None
        cam = C.crop_camera(cam, box)
        key = f"{ln.side}/{cam.geometry_sha256()}"
        cams.setdefault(key, cam)
        third = files["next"] if nxt else files["cur"]
        samples.append(Sample(ln, (files["prev"], files["cur"], third), disp, mask_path(root, ln.side), key,
                              box, not nxt, full if box else None))
    return samples, cams, odometry


# ---------------------------------------------------------------- writing
def calibration_json(camera: Camera, T_vehicle_from_cam: np.ndarray, name: str,
                     quaternion: list[float] | None = None) -> str:
    """The calibration JSON text of a ``polynomial`` camera as WoodScape writes it, mounted at ``T_vehicle_from_cam``.

    It is ``calib.render_camera``'s woodscape writer: keys sorted, two-space indent. ``T_vehicle_from_cam``
    is ``(4, 4)``. ``quaternion`` ``(x, y, z, w)`` is the extrinsic's published quaternion, kept as it is
    written.
    """
    from ...calib import render_camera

    cam = Camera(camera.model, camera.params, camera.width, camera.height, name=name,
                 extrinsics={"T_ref_from_cam": np.asarray(T_vehicle_from_cam).tolist(), "reference": "vehicle"})
    data = json.loads(render_camera(cam, "woodscape"))
    if quaternion is not None:
        data["extrinsic"]["quaternion"] = list(quaternion)
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def vehicle_json(timestamp_us: int, speed_kmh: float) -> str:
    """A ``vehicle_data`` JSON: ``{"timestamp": µs, "ego_speed": km/h}``."""
    return json.dumps({"timestamp": int(timestamp_us), "ego_speed": float(speed_kmh)}, indent=2) + "\n"


class Writer:
    """Writes a WoodScape tree under ``root``, one image id ``iid`` at a time, as ``image_id`` names it.

    Every folder is made on construction.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        for f in FOLDERS:
            (self.root / f).mkdir(parents=True)

    def image(self, iid: str, rgb: np.ndarray) -> Path:
        """Frame t, RGB float ``(H, W, 3)`` in ``[0, 1]``, as ``rgb_images/<iid>.png``."""
        path = self.root / IMAGES / f"{iid}.png"
        _io.write_png(path, rgb)
        return path

    def previous(self, iid: str, rgb: np.ndarray | None = None, same_as: Path | None = None) -> None:
        """Frame t−1 as ``previous_images/<iid>_prev.png``: ``rgb``, or a hard link to ``same_as``.

        ``same_as`` is the same picture, already written as another id's frame t.
        """
        path = self.root / PREVIOUS / f"{iid}_prev.png"
        if same_as is not None:
            _io.link_or_copy(same_as, path)
        else:
            _io.write_png(path, rgb)

    def vehicle(self, iid: str, previous: bool, timestamp_us: int, speed_kmh: float) -> None:
        """Vehicle data of frame t, with ``previous`` False, or of frame t−1."""
        (self.root / VEHICLE / (PREVIOUS if previous else IMAGES) / f"{iid}.json").write_text(
            vehicle_json(timestamp_us, speed_kmh))

    def calibration(self, iid: str, text: str, native: bool = False) -> None:
        """The image's calibration: ``calibration_json`` text, or urdn's YAML with ``native``."""
        (self.root / CALIBRATION / f"{iid}.{'yaml' if native else 'json'}").write_text(text)

    def ground_truth(self, iid: str, depth: np.ndarray, distance: np.ndarray, lidar: np.ndarray) -> None:
        """Dense z-depth and distance, float32 ``(H, W)`` metres, and the LiDAR sweep ``(N, 4)``.

        The sweep is x, y, z and reflectance in the vehicle frame, written as float32.
        """
        gt = self.root / GROUND_TRUTH
        np.save(gt / "dense_depth" / f"{iid}.npy", depth)
        np.save(gt / "dense_distance" / f"{iid}.npy", distance)
        np.asarray(lidar).astype(np.float32).tofile(gt / "lidar" / f"{iid}.bin")

    def splits(self, lines: dict[str, list[str]], name: str = "eigen") -> None:
        """``splits/<name>/<kind>_files.txt`` of every kind in ``lines``, which hold ``split_line`` texts."""
        _io.write_splits(self.root, lines, name)


# ---------------------------------------------------------------- synthesis
def preset_calibration_json(camera: Camera, T_vehicle_from_cam: np.ndarray, preset: str | None,
                            name: str = "FV") -> str:
    """WoodScape calibration JSON text of a ``polynomial`` camera, as ``00000_FV.json`` holds it.

    It is the layout's ``calibration_json``. The preset's own mount keeps its published quaternion.
    """
    from ..synthetic import presets as P

    q = None
    if preset == "woodscape_fv" and np.allclose(T_vehicle_from_cam, P.woodscape_T_vehicle_from_cam()):
        q = P.WOODSCAPE_FV["quaternion"]
    return calibration_json(camera, T_vehicle_from_cam, name, q)


def write_synthetic(opts, setup, root: Path, progress) -> dict:
    from ..synthetic import lidar
    from ..synthetic.parallel import ahead
    from ..synthetic.render import CameraRenderer
    from ..synthetic.writer import WOODSCAPE_SIDE, SyntheticSequence, split_sequences

    side = WOODSCAPE_SIDE
    out_writer = Writer(root)
    cam = setup.raw.camera
    if cam.model == "polynomial":
        calib_text, native = preset_calibration_json(cam, setup.raw.T_vehicle_from_cam, setup.preset), False
    else:
        cam = Camera(cam.model, cam.params, cam.width, cam.height, name=side,
                     extrinsics={"T_ref_from_cam": setup.raw.T_vehicle_from_cam.tolist(), "reference": "vehicle"})
        calib_text, native = cam.to_yaml(), True
    renderer = CameraRenderer(cam, setup.raw.T_vehicle_from_cam, opts.antialias, device=opts.device)
    N = opts.frames
    total = opts.sequences * (N + 1)
    done = 0
    split_of = split_sequences(opts.sequences, opts.test_sequences)
    lines: dict[str, list[str]] = {k: [] for k in split_of}
    next_id = 0
    Tl = setup.raw.T_vehicle_from_lidar
    for s in range(opts.sequences):
        seq = SyntheticSequence(opts, s, -1, N - 1)  # index 0 is the frame before the first id
        prev_png: Path | None = None
        ids = []
        def shot(i: int, q: SyntheticSequence = seq) -> tuple:  # a frame and its sweep (none for the first)
            return (renderer.render(q.world, float(q.times[i]), q.pose(i), threads=1),
                    lidar.scan(q.world, float(q.times[i]), q.pose(i) @ Tl, opts.lidar_azimuth_step,
                               device=opts.device, threads=1) if i else None)

        for i, (frame, pts) in enumerate(ahead(shot, range(len(seq.k)))):  # side by side (parallel.ahead)
            vehicle = (seq.ns(i) // 1000, seq.measured_speed(i, float(seq.state["speed"][i])) * 3.6)
            if i == 0:
                prev_rgb, prev_vehicle = frame.rgb, vehicle
                done += 1
                if progress:
                    progress(done, total)
                continue
            ids.append(next_id)
            name = image_id(next_id, side)
            next_id += 1
            png = out_writer.image(name, frame.rgb)
            out_writer.previous(name, prev_rgb if prev_png is None else None, prev_png)
            prev_png = png
            out_writer.vehicle(name, False, *vehicle)
            out_writer.vehicle(name, True, *prev_vehicle)
            prev_vehicle = vehicle
            out_writer.calibration(name, calib_text, native)
            xyz = _rigid(pts[:, :3].astype(np.float64), Tl)
            out_writer.ground_truth(name, frame.depth, frame.distance, np.column_stack([xyz, pts[:, 3]]))
            done += 1
            if progress:
                progress(done, total)
        for kind, seqs in split_of.items():
            if s in seqs:
                lines[kind] += [split_line(fid, side, release=False) for fid in ids[1:-1]]
    out_writer.splits(lines)
    return {"sequences": opts.sequences, "frames": N, "ids": next_id, "camera": cam.to_dict(),
            "splits": {k: len(v) for k, v in lines.items()}, "rendered": done}


def _rigid(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``points`` ``(N, 3)`` moved by ``T`` ``(4, 4)``: ``R·p + t``, column by column.

    No BLAS call is made. OpenBLAS's threads spin against the renderer's on a busy machine. A third of a
    WoodScape frame's time went there.
    """
    R, t = T[:3, :3], T[:3, 3]
    return points[:, :1] * R[:, 0] + points[:, 1:2] * R[:, 1] + points[:, 2:3] * R[:, 2] + t


def write_release(opts, setup, root: Path, progress) -> dict:
    """The WoodScape release layout of the module docstring: ``sequences`` × ``frames`` ids, four cameras each."""
    from ..synthetic import lidar
    from ..synthetic.render import CameraRenderer
    from ..synthetic.writer import RELEASE_ID_STRIDE, SyntheticSequence, release_rigs, split_sequences

    out_writer = Writer(root)
    rigs = release_rigs((setup.raw.camera.width, setup.raw.camera.height))
    renderers = {n: CameraRenderer(c, T, opts.antialias, device=opts.device) for n, (c, T) in rigs.items()}
    jsons = {n: preset_calibration_json(c, T, None, n) for n, (c, T) in rigs.items()}
    N, stride = opts.frames, RELEASE_ID_STRIDE
    total = opts.sequences * N * len(rigs) * 2
    done = 0
    split_of = split_sequences(opts.sequences, opts.test_sequences)
    lines: dict[str, list[str]] = {k: [] for k in split_of}
    next_id = 0
    for s in range(opts.sequences):
        # capture k·stride is id k's current frame; the frame 1/fps before it is its previous one
        seq = SyntheticSequence(opts, s, 0, N * stride)
        ids = []
        for n in range(N):
            i = n * stride + 1
            fid = next_id
            next_id += 1
            ids.append(fid)
            for cam, r in renderers.items():
                name = image_id(fid, cam)
                for previous, j in ((True, i - 1), (False, i)):
                    frame = r.render(seq.world, float(seq.times[j]), seq.pose(j))
                    if previous:
                        out_writer.previous(name, frame.rgb)
                    else:
                        out_writer.image(name, frame.rgb)
                    out_writer.vehicle(name, previous, seq.ns(j) // 1000,
                                       seq.measured_speed(j, float(seq.state["speed"][j])) * 3.6)
                    done += 1
                    if progress:
                        progress(done, total)
                out_writer.calibration(name, jsons[cam])
                T_vehicle_from_lidar = np.eye(4)  # level, 0.35 m above the camera
                T_vehicle_from_lidar[:3, 3] = r.T_vehicle_from_cam[:3, 3] + (0.0, 0.0, 0.35)
                pts = lidar.scan(seq.world, float(seq.times[i]), seq.pose(i) @ T_vehicle_from_lidar,
                                 opts.lidar_azimuth_step, device=opts.device)
                xyz = pts[:, :3].astype(np.float64) + T_vehicle_from_lidar[:3, 3]
                out_writer.ground_truth(name, frame.depth, frame.distance, np.column_stack([xyz, pts[:, 3]]))
        for kind, seqs in split_of.items():
            if s in seqs:
                lines[kind] += [split_line(fid, cam) for fid in ids for cam in rigs]
    out_writer.splits(lines)
    return {"sequences": opts.sequences, "frames": N, "ids": next_id, "cameras": {n: c.to_dict()
            for n, (c, _) in rigs.items()}, "camera": rigs["FV"][0].to_dict(),
            "splits": {k: len(v) for k, v in lines.items()}, "rendered": done}


#: 30 fps, WoodScape's cameras: a front fisheye 0.66 m above the road sees most of its pixels within
#: 2 m, where 10 Hz at 38 km/h would move the scene by half its distance between frames.
#: ``woodscape``: one camera (FV), consecutive ids; ``woodscape_release``: the public release's shape,
#: its own four lenses per id (one frame per sequence is enough). Both render in ``data.synthetic.writer``.
SYNTHESIS = (Synthesis("woodscape", 30.0, "urdn_cli.data.layouts.woodscape:write_synthetic"),
             Synthesis("woodscape_release", 30.0, "urdn_cli.data.layouts.woodscape:write_release",
                       presets=("woodscape_fv",), presets_why="renders the release's four lenses", min_frames=1))
