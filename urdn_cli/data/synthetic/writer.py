"""``urdn synth``: render sequences and hand the frames to a dataset layout's writer.

Where every file goes, and in which format, is the layout's. See ``data/layouts/kitti_raw.py`` and
``data/layouts/woodscape.py``: one module per dataset kind, for reading and writing. This module
renders, times and splits.

KITTI layout, ``layouts.kitti_raw.Writer``:

- one date folder per recording date, with KITTI's calibration text. Sizes are scaled to --size.
  ``calib_cam_XX.yaml`` is written too when the lens is not brown_conrady;
- drives ``<date>_drive_NNNN_sync``: rectified frames 0..N−1, with the improved ground-truth PNG;
- drives ``_extract``: raw distorted frames, one more before and after. So extract frame e is sync
  frame e − 1. Its timestamps are 1–6 ms later than the sync ones: the same exposures, stamped by
  another clock. So matching goes by nearest timestamp;
- each drive has images, dense depth and distance, LiDAR, OXTS and timestamps;
- ``splits/eigen/{train,val,test}_files.txt``, whole drives per split.

With ``dates`` > 1, from the ``kitti`` preset's ``--dates N``, there are N recording dates: 2011_09_26,
_28, _29, _30 and 10_03. Each has ``sequences`` drives. Every date and camera has its own
calibration. 2011_09_26 keeps KITTI's values. The others are perturbed per camera by a few per cent,
by ``perturbed_cameras``. The split is Monodepth2's: ``splits/eigen_zhou/{train,val}_files.txt`` and
``splits/eigen/test_files.txt``. ``splits/eigen/{train,val}_files.txt`` are written too. With
``stereo`` every split holds both cameras.

WoodScape layout, ``layouts.woodscape.Writer``, for ``--layout woodscape``:

- one camera, FV. Ids are consecutive frames of a sequence;
- each id's previous image is the frame before it. It is a hard link to the previous id's image,
  when there is one;
- a calibration JSON per image, or a ``.yaml`` when the model is not radial_poly;
- vehicle data, synthetic ground truth, and LiDAR with points in the ISO 8855 vehicle frame;
- split lines ``00012_FV``: ids with both neighbours in their sequence.

WoodScape release layout, ``--layout woodscape_release``, the shape the public release ships in:

- ``(previous, current)`` pairs only;
- four cameras per id, FV, MVL, MVR and RV, each with its own mount and lens;
- ids sampled ``RELEASE_ID_STRIDE`` frames apart, so id k+1 never continues id k;
- the previous frame 1/fps before the current one;
- the same lens's JSON on every id;
- each camera's LiDAR sweep from 0.35 m above that camera;
- split lines in OmniDet's form, ``00012_FV.png``.

Timing: frame k of a sequence is exposed at k/fps, plus a jitter of up to ±2 ms. The LiDAR sweep and
the OXTS record are taken at the same instant. The OXTS unit sits at the vehicle origin.

Odometry noise is off by default: the files then hold the exact analytic values. A real speed signal
is not exact, and neither are the clocks that stamp it:

- ``speed_noise``, m/s: the σ of white noise on every recorded speed. That is OXTS ``vf``, ``vn`` and
  ``ve``, and WoodScape's CAN ``ego_speed``;
- ``speed_bias``: the σ of one relative scale error per sequence, drawn once. It models a wheel-speed
  signal's tyre-radius error;
- ``stamp_noise``, s: the σ of white noise on every recorded timestamp. The images, LiDAR and OXTS of
  one capture share it, so sync and extract frames still match by nearest time.

The noise has its own random stream. So the rendered frames are the same with or without it.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ...cameras import Camera
from ...errors import UserError
from .. import kitti_files as KF
from . import presets as P

DATE = "2011_09_26"
BASE_TIME = _dt.datetime(2011, 9, 26, 13, 2, 25)
#: KITTI raw's five recording dates (the Eigen-Zhou split spans all of them)
KITTI_DATES = ("2011_09_26", "2011_09_28", "2011_09_29", "2011_09_30", "2011_10_03")
LAT0, LON0, ALT0 = 49.011212804408, 8.4228850417969, 112.83
WOODSCAPE_SIDE = "FV"


@dataclass
class SynthOptions:
    """Everything ``urdn synth`` needs. ``camera`` is a preset name or a calibration file path."""

    out: Path
    camera: str = "kitti"
    layout: str | None = None  # default: woodscape for woodscape_fv, kitti otherwise
    size: tuple[int, int] | None = None
    sequences: int = 3
    frames: int = 20
    seed: int = 0
    fps: float | None = None  # default: the layout's (its Synthesis.fps: 10 Hz as KITTI, 30 fps as WoodScape)
    dynamic: bool = False
    cars: int = 1  # moving cars with ``dynamic`` (world.generate: oncoming, then one ahead in the ego lane, ...)
    speed_noise: float = 0.0  # m/s σ on every recorded speed (module docstring: odometry noise)
    speed_bias: float = 0.0  # σ of one relative speed-scale error per sequence
    stamp_noise: float = 0.0  # s σ on every recorded timestamp
    test_sequences: int | None = None  # whole sequences in the test split (default: split_sequences's 20 %)
    stereo: bool = False  # kitti layout: also camera 03 (image_03) and "r" training lines
    dates: int = 1  # kitti layout: recording dates, each with its own calibration (1..5)
    focal_spread: float = 0.03  # dates after the first: focal length × 1 ± this (perturbed_cameras)
    lidar_azimuth_step: float = 0.09
    antialias: str = "quincunx"
    overwrite: bool = False
    device: str = "cpu"
    threads: int = 1
    extra: dict = field(default_factory=dict)


# ---------------------------------------------------------------- camera set-up
def _scale_K(K: list[float], sx: float, sy: float) -> list[float]:
    k = list(K)
    k[0], k[2] = K[0] * sx, (K[2] + 0.5) * sx - 0.5
    k[4], k[5] = K[4] * sy, (K[5] + 0.5) * sy - 0.5
    return k


def _scale_P(Pm: list[float], sx: float, sy: float) -> list[float]:
    M = np.asarray(Pm, dtype=np.float64).reshape(3, 4)
    S = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1]])
    return (S @ M).reshape(-1).tolist()


@dataclass
class Setup:
    """The cameras to render.

    ``raw`` is the distorted camera and its mount. ``rect`` is KITTI's rectified camera 02 and its mount,
    for the kitti layout only. ``kitti_cams`` holds the scaled KITTI calibration entries per camera id.
    ``scale`` is the ``(sx, sy)`` applied to KITTI's numbers.
    """

    raw: P.Rig
    rect: P.Rig | None
    kitti_cams: dict
    scale: tuple[float, float]
    preset: str | None
    right: tuple[P.Rig, P.Rig] | None = None  # camera 03 (raw, rect) with --stereo


def resolve_camera(camera: str) -> tuple[Camera, str | None]:
    """A preset name or calibration file -> the Camera at its native size, and the preset name or None."""
    if camera == "kitti":
        return P.kitti_raw_camera(), "kitti"
    if camera == "kitti_rect":
        return P.kitti_rect_camera(), "kitti_rect"
    if camera == "woodscape_fv":
        return P.woodscape_camera(), "woodscape_fv"
    path = Path(camera)
    if not path.exists():
        raise UserError(f"no such camera preset or calibration file (presets: {', '.join(P.PRESETS)})", camera)
    from ...calib import read_camera

    return read_camera(path), None


def make_setup(opts: SynthOptions, layout: str) -> Setup:
    """The cameras ``urdn synth --layout layout`` renders.

    They are KITTI's raw and rectified rigs where the layout's ``Synthesis.rectified`` says so: kitti and
    odometry. Else they are one raw rig.
    """
    from ..layouts import synthesis

    cam, preset = resolve_camera(opts.camera)
    W, H = opts.size or (cam.width, cam.height)
    raw_rig, rect_rig = P.kitti_rigs()
    if preset == "kitti_rect":
        sx, sy = W / 1242.0, H / 375.0
        raw_cam = P.kitti_raw_camera()
        raw_cam = raw_cam.scaled(round(1392 * sx), round(512 * sy))
    else:
        # KITTI's numbers scale as KITTI's 1392×512 raw image would to the raw size rendered
        sx, sy = W / 1392.0, H / 512.0
        raw_cam = cam.scaled(W, H)
    kitti_cams = {}
    for cid, c in P.KITTI_CAM.items():
        e = dict(c)
        e["S"] = [round(c["S"][0] * sx), round(c["S"][1] * sy)]
        e["K"] = _scale_K(c["K"], sx, sy)
        e["S_rect"] = [round(c["S_rect"][0] * sx), round(c["S_rect"][1] * sy)]
        e["P_rect"] = _scale_P(c["P_rect"], sx, sy)
        kitti_cams[cid] = e
    for e in kitti_cams.values():  # render exactly what the text (7 significant digits) will say
        for key in ("S", "K", "D", "R", "T", "S_rect", "R_rect", "P_rect"):
            e[key] = [float(f"{float(v):e}") for v in e[key]]
    if raw_cam.model == "brown_conrady":
        raw_cam = raw_cam.with_params(**{k: float(f"{v:e}") for k, v in raw_cam.params.items()})
        p = raw_cam.params
        kitti_cams["02"]["S"] = [raw_cam.width, raw_cam.height]
        kitti_cams["02"]["K"] = [p["fx"], 0.0, p["cx"], 0.0, p["fy"], p["cy"], 0.0, 0.0, 1.0]
        kitti_cams["02"]["D"] = [p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]]
    Pr = kitti_cams["02"]["P_rect"]
    rect_cam = Camera("rectilinear", dict(fx=Pr[0], fy=Pr[5], cx=Pr[2], cy=Pr[6]),
                      kitti_cams["02"]["S_rect"][0], kitti_cams["02"]["S_rect"][1], name="kitti_rect_02")
    raw_cam = Camera(raw_cam.model, raw_cam.params, raw_cam.width, raw_cam.height,
                     name=raw_cam.name, source=raw_cam.source)
    if synthesis(layout).rectified:
        right = None
        if opts.stereo:  # camera 03: KITTI's own raw camera for the KITTI presets, else the same lens
            c3 = kitti_cams["03"]
            if preset in ("kitti", "kitti_rect"):
                K3, D3 = c3["K"], c3["D"]
                raw3 = Camera("brown_conrady", dict(fx=K3[0], fy=K3[4], cx=K3[2], cy=K3[5], k1=D3[0], k2=D3[1],
                                                    p1=D3[2], p2=D3[3], k3=D3[4]),
                              c3["S"][0], c3["S"][1], name="kitti_03")
            else:
                raw3 = Camera(raw_cam.model, raw_cam.params, raw_cam.width, raw_cam.height, name="camera_03")
            P3 = c3["P_rect"]
            rect3 = Camera("rectilinear", dict(fx=P3[0], fy=P3[5], cx=P3[2], cy=P3[6]), c3["S_rect"][0],
                           c3["S_rect"][1], name="kitti_rect_03")
            raw_r3, rect_r3 = P.kitti_rigs("03")
            right = (P.Rig(raw3, raw_r3.T_vehicle_from_cam, raw_r3.T_vehicle_from_lidar),
                     P.Rig(rect3, rect_r3.T_vehicle_from_cam, rect_r3.T_vehicle_from_lidar))
        return Setup(P.Rig(raw_cam, raw_rig.T_vehicle_from_cam, raw_rig.T_vehicle_from_lidar),
                     P.Rig(rect_cam, rect_rig.T_vehicle_from_cam, rect_rig.T_vehicle_from_lidar),
                     kitti_cams, (sx, sy), preset, right)
    # woodscape: the FV mount for the WoodScape preset (and files without a vehicle extrinsic),
    # KITTI's camera-02 mount for the KITTI presets
    ws = P.woodscape_rig()
    if preset in ("kitti", "kitti_rect"):
        mount = raw_rig.T_vehicle_from_cam if preset == "kitti" else rect_rig.T_vehicle_from_cam
        render_cam = raw_cam if preset == "kitti" else rect_cam.scaled(W, H)
    else:
        mount, render_cam = ws.T_vehicle_from_cam, raw_cam
        ext = cam.extrinsics or {}
        if preset is None and str(ext.get("reference", "")).lower() == "vehicle" and "T_ref_from_cam" in ext:
            mount = np.asarray(ext["T_ref_from_cam"], dtype=np.float64)
    return Setup(P.Rig(render_cam, mount, ws.T_vehicle_from_lidar), None, kitti_cams, (sx, sy), preset)


# ---------------------------------------------------------------- file formats
def kitti_cam_to_cam_text(cams: dict) -> str:
    """``calib_cam_to_cam.txt`` exactly as KITTI writes it, by ``calib.kitti``'s calibration writer."""
    from ...calib.kitti import write_cam_to_cam

    return write_cam_to_cam(cams, P.KITTI_CALIB_TIME, P.KITTI_CORNER_DIST)


def kitti_velo_to_cam_text() -> str:
    """``calib_velo_to_cam.txt`` exactly as KITTI writes it, by ``calib.kitti``."""
    from ...calib.kitti import write_velo_to_cam

    return write_velo_to_cam(P.KITTI_VELO_R, P.KITTI_VELO_T, P.KITTI_VELO_CALIB_TIME)


#: the release layout's four cameras: the FV preset's lens and mount, and the other three with their
#: own lens (the FV polynomial with k1..k4 scaled and the principal point offset as listed) and mount
#: (position in the ISO 8855 vehicle frame, yaw left of forward and pitch below the horizon, degrees)
RELEASE_CAMERAS = {
    "FV": dict(scale=1.0, offset=(3.942, -3.093), position=(3.7484, 0.0, 0.66017), yaw=0.0, pitch=None),
    "MVL": dict(scale=0.985, offset=(-2.61, 4.17), position=(2.08, 0.93, 1.01), yaw=90.0, pitch=38.0),
    "MVR": dict(scale=1.012, offset=(1.87, -5.02), position=(2.08, -0.93, 1.01), yaw=-90.0, pitch=38.0),
    "RV": dict(scale=0.993, offset=(-4.40, 2.31), position=(-1.02, 0.02, 0.91), yaw=180.0, pitch=28.0),
}
RELEASE_ID_STRIDE = 6


def look(position, yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """``T_vehicle_from_cam`` ``(4, 4)`` of a level camera at ``position``, looking ``yaw_deg`` left of forward.

    It looks ``pitch_deg`` below the horizon. Its frame has x right, y down and z along the view.
    """
    y, p = np.radians(yaw_deg), np.radians(pitch_deg)
    f = np.array([np.cos(p) * np.cos(y), np.cos(p) * np.sin(y), -np.sin(p)])
    r = np.array([np.sin(y), -np.cos(y), 0.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([r, np.cross(f, r), f])
    T[:3, 3] = position
    return T


def release_rigs(size: tuple[int, int] | None) -> dict[str, tuple[Camera, np.ndarray]]:
    """The camera at ``size`` and its ``T_vehicle_from_cam``, for each of the release's four cameras.

    ``size`` is 1280×966 by default.
    """
    fv = P.woodscape_camera()
    out = {}
    for name, c in RELEASE_CAMERAS.items():
        p = dict(fv.params)
        for k in ("k1", "k2", "k3", "k4"):
            p[k] = float(f"{p[k] * c['scale']:.6g}")
        p["cx"] = fv.width / 2 - 0.5 + c["offset"][0]
        p["cy"] = fv.height / 2 - 0.5 + c["offset"][1]
        cam = Camera("polynomial", p, fv.width, fv.height, name=name)
        if size is not None:
            cam = cam.scaled(*size)
        T = P.woodscape_T_vehicle_from_cam() if c["pitch"] is None else look(c["position"], c["yaw"], c["pitch"])
        out[name] = (cam, T)
    return out


def oxts_values(state: dict, i: int, scale: float, mx0: float, my0: float,
                speed_error: tuple[float, float] = (1.0, 0.0)) -> dict[str, float]:
    """The OXTS fields of sample ``i`` of a trajectory state. World x is east, y north, origin at LAT0/LON0.

    ``speed_error`` is the ``(scale, offset m/s)`` of the recorded speed: ``v·scale + offset``.
    """
    x, y, _ = state["position"][i]
    lat, lon = KF.mercator_to_latlon(mx0 + x, my0 + y, scale)
    yaw, v, w = state["yaw"][i], state["speed"][i], state["yaw_rate"][i]
    if speed_error != (1.0, 0.0):
        v = v * speed_error[0] + speed_error[1]
    af, al = state["accel_forward"][i], state["accel_left"][i]
    return dict(
        lat=lat, lon=lon, alt=ALT0, roll=0.0, pitch=0.0, yaw=yaw, vn=v * np.sin(yaw), ve=v * np.cos(yaw),
        vf=v, vl=0.0, vu=0.0, ax=af, ay=al, az=9.80665, af=af, al=al, au=0.0, wx=0.0, wy=0.0, wz=w,
        wf=0.0, wl=0.0, wu=w, pos_accuracy=0.35, vel_accuracy=0.05, navstat=4, numsats=10, posmode=5,
        velmode=5, orimode=6,
    )


def split_sequences(n: int, n_test: int | None = None) -> dict[str, list[int]]:
    """Whole sequences per split: test is the last ``n_test``, val the one before, train the rest.

    ``n_test`` is 20 % by default, at least one. A small n shares.
    """
    if n_test is not None and not 1 <= n_test <= n - 2:
        raise UserError(f"--test-sequences must be 1..{max(n - 2, 1)} with {n} sequences (one for validation and "
                        f"one for training stay), got {n_test}")
    if n <= 1:
        return {"train": [0], "val": [0], "test": [0]}
    if n == 2:
        return {"train": [0], "val": [1], "test": [1]}
    n_test = max(1, round(n * 0.2)) if n_test is None else n_test
    return {"train": list(range(n - n_test - 1)), "val": [n - n_test - 1], "test": list(range(n - n_test, n))}


# ---------------------------------------------------------------- the generator
class SyntheticSequence:
    """One sequence: its world, trajectory and capture times, for k = first..last.

    ``pose(i)`` is the true ``(4, 4)`` world-from-vehicle pose at capture ``i``. It is public, so that
    experiments can use the true motion.
    """

    def __init__(self, opts: SynthOptions, s: int, first: int, last: int):
        from . import trajectory, world

        self.traj = trajectory.make(opts.seed * 1000 + s)
        rng = np.random.default_rng(np.random.SeedSequence([opts.seed, s, 99]))
        ks = np.arange(first, last + 1)
        self.k = ks
        self.jitter = rng.uniform(-0.002, 0.002, len(ks))
        self.times = ks / opts.fps + self.jitter
        self.extract_delay = rng.uniform(0.001, 0.006, len(ks))
        self.state = self.traj.state(self.times)
        x_end = float(self.traj.x(self.times[-1]))
        self.world = world.generate(opts.seed * 1000 + s, -90.0, x_end + 160.0, dynamic=opts.dynamic,
                                    ego_lane_y=self.traj.y_lane, cars=opts.cars, lead_speed=self.traj.v0)
        noise = np.random.default_rng(np.random.SeedSequence([opts.seed, s, 77]))  # odometry noise's own stream
        self.speed_scale = 1.0 + opts.speed_bias * float(noise.standard_normal())
        self.speed_offset = opts.speed_noise * noise.standard_normal(len(ks))
        self.stamp_error = opts.stamp_noise * noise.standard_normal(len(ks))
        self.t0_ns = int((BASE_TIME - _dt.datetime(1970, 1, 1)).total_seconds()) * 10**9 + s * 600 * 10**9

    def ns(self, i: int, delay: float = 0.0) -> int:
        """The recorded timestamp in ns of capture ``i``, with the clock's ``stamp_noise``.

        With ``delay`` s it is that much later: an extract frame.
        """
        return self.t0_ns + int(round((self.times[i] - self.times[0] + 0.05 + delay + self.stamp_error[i]) * 1e9))

    def speed_error(self, i: int) -> tuple[float, float]:
        """The ``(scale, offset m/s)`` of the speed recorded at capture ``i``."""
        return self.speed_scale, float(self.speed_offset[i])

    def measured_speed(self, i: int, speed: float) -> float:
        """``speed``, the true speed in m/s at capture ``i``, as the odometry records it."""
        return float(speed * self.speed_scale + self.speed_offset[i])

    def pose(self, i: int) -> np.ndarray:
        return self.traj.T_world_from_vehicle(float(self.times[i]))


NOISE_BOUNDS = {"speed_noise": ("--speed-noise", 5.0, "m/s"), "speed_bias": ("--speed-bias", 0.5, ""),
                "stamp_noise": ("--stamp-noise", 0.02, "s")}
"""Odometry noise options: (flag, largest σ, unit). 0.02 s is a fifth of KITTI's frame interval: more would
reorder frames."""
MAX_CARS = 20


def odometry_bounds(opts: SynthOptions) -> None:
    """UserError unless the moving cars and the odometry noise are within their bounds: finite and >= 0."""
    from ...limits import finite

    if not 0 <= finite(opts.focal_spread, "--focal-spread") <= 0.3:
        raise UserError(f"--focal-spread must be in [0, 0.3], got {opts.focal_spread:g}")
    if not 0 <= opts.cars <= MAX_CARS:
        raise UserError(f"--cars must be 0..{MAX_CARS}, got {opts.cars}")
    for name, (flag, top, unit) in NOISE_BOUNDS.items():
        v = finite(getattr(opts, name), flag)
        if not 0 <= v <= top:
            raise UserError(f"{flag} must be in [0, {top:g}]{' ' + unit if unit else ''}, got {v:g}")


def synthesize(opts: SynthOptions, progress: Callable[[int, int], None] | None = None) -> dict:
    """``_synthesize`` holding the dataset folder's lock, after removing killed runs' ``.OUT.partial-PID`` folders.

    There is one writer per folder: a second exits 2, naming the first. Numbers such as --fps and
    --lidar-step must be finite. Sizes must be within ``limits.MAX_SIDE``.
    """
    from ...fsutil import remove_stale
    from ...limits import check_side, check_synth_memory, finite, synth_threads
    from ...locking import exclusive

    for name in ("fps", "lidar_azimuth_step"):
        if getattr(opts, name) is not None:
            finite(getattr(opts, name), {"fps": "--fps", "lidar_azimuth_step": "--lidar-step"}[name])
    odometry_bounds(opts)
    if opts.size is not None:
        size = check_side(opts.size, "--size")
    else:
        cam, _ = resolve_camera(opts.camera)
        size = check_side((cam.width, cam.height), f"{opts.camera}: the calibration's size")
    step = opts.lidar_azimuth_step
    if not step > 0:
        raise UserError(f"--lidar-step must be positive, got {step}")
    threads = synth_threads(size, opts.threads, step)  # fewer frames at once where memory is short: the same output
    check_synth_memory(size, threads, int(opts.frames), step)  # size, LiDAR density and frame count
    opts = replace(opts, threads=threads)
    with exclusive(Path(opts.out), "dataset folder"):
        remove_stale(Path(opts.out))
        return _synthesize(opts, progress)


def _synthesize(opts: SynthOptions, progress: Callable[[int, int], None] | None = None) -> dict:
    """Write the dataset under ``opts.out`` atomically: it is built beside it and renamed at the end.

    ``progress(done, total)`` is called after each rendered frame. Returns a summary dict.
    """
    cam, preset = resolve_camera(opts.camera)
    layout = opts.layout or ("woodscape" if preset == "woodscape_fv" else "kitti")
    from ..layouts import synthesis

    syn = synthesis(layout)  # the layout module's SYNTHESIS entry: what it renders and refuses
    if syn.presets is not None and preset not in syn.presets:
        raise UserError(f"--layout {layout} {syn.presets_why}: use --camera {' or '.join(syn.presets)}")
    if not 1 <= opts.dates <= len(KITTI_DATES):
        raise UserError(f"--dates must be 1..{len(KITTI_DATES)}, got {opts.dates}")
    if opts.dates > 1 and (not syn.dates or preset != "kitti"):
        raise UserError("--dates N > 1 perturbs KITTI's own calibration: it needs --layout kitti --camera kitti")
    if opts.frames < syn.min_frames:  # each sample needs t-1 and t+1 (the WoodScape release: ids per sequence)
        raise UserError(f"--frames must be at least 3 (each sample needs t-1 and t+1), got {opts.frames}")
    if opts.sequences < 1:
        raise UserError(f"--sequences must be at least 1, got {opts.sequences}")
    if opts.fps is None:
        opts = replace(opts, fps=syn.fps)
    if opts.fps <= 0:
        raise UserError(f"--fps must be positive, got {opts.fps}")
    out = Path(opts.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not opts.overwrite:
        raise UserError("output exists and is not empty (choose another folder)", out)
    setup = make_setup(opts, layout)
    import torch

    from .parallel import set_render_threads

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the renderer runs its own threads (parallel.py); an OpenMP team would spin
    render_threads = set_render_threads(opts.threads)
    from ...fsutil import temporary_stem

    tmp = out.parent / f".{temporary_stem(out.name)}.partial-{os.getpid()}"  # within NAME_MAX for a long OUT
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        summary = syn.load()(opts, setup, tmp, progress)
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        os.replace(tmp, out)
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, OSError):  # a full disk, a file-size limit: OUT and the cause, never the temporary
            from ...fsutil import write_failure

            raise write_failure(e, out, tmp) from None
        raise
    finally:
        torch.set_num_threads(threads)
        set_render_threads(render_threads)
    summary.update(out=str(out), layout=layout, seed=opts.seed, fps=opts.fps, dynamic=opts.dynamic,
                   cars=opts.cars if opts.dynamic else 0, speed_noise=opts.speed_noise, speed_bias=opts.speed_bias,
                   stamp_noise=opts.stamp_noise, threads=opts.threads)
    return summary


def perturbed_cameras(kitti_cams: dict, rng: np.random.Generator, focal: float = 0.03,
                      centre: float = 0.015, distortion: float = 0.08) -> dict:
    """KITTI calibration entries with cameras 02 and 03 perturbed, as another recording date's would be.

    - each raw K's focal length is scaled by 1 ± ``focal``, and fy with it, ± 0.3 % more;
    - its principal point moves by ± ``centre`` of the image size;
    - each distortion coefficient is scaled by 1 ± ``distortion``;
    - the rectified P_rect_02 and P_rect_03 share one perturbed focal length and principal point. They
      are one rectified camera, 0.54 m apart: ``P_rect_03[3] = −fx·b`` scales with fx.

    Values are rounded to the 7 significant digits KITTI's text holds.
    """
    out = {cid: {k: list(v) for k, v in e.items()} for cid, e in kitti_cams.items()}
    for cid in ("02", "03"):
        e = out[cid]
        W, H = e["S"]
        f = 1 + rng.uniform(-focal, focal)
        K = e["K"]
        K[0] *= f
        K[4] *= f * (1 + rng.uniform(-0.003, 0.003))
        K[2] += rng.uniform(-centre, centre) * W
        K[5] += rng.uniform(-centre, centre) * H
        e["D"] = [d * (1 + rng.uniform(-distortion, distortion)) for d in e["D"]]
    f = 1 + rng.uniform(-focal, focal)
    du, dv = (rng.uniform(-centre, centre) * v for v in out["02"]["S_rect"])
    for cid in ("02", "03"):
        Pm = out[cid]["P_rect"]
        Pm[0] *= f
        Pm[5] *= f
        Pm[3] *= f
        Pm[2] += du
        Pm[6] += dv
    for e in out.values():
        for key in ("K", "D", "P_rect"):
            e[key] = [float(f"{float(v):e}") for v in e[key]]
    return out


def date_setup(setup: Setup, kitti_cams: dict) -> Setup:
    """``setup`` with cameras 02 and 03 rebuilt from ``kitti_cams``, another date's calibration. The mounts are the
    same.

    ``setup`` is the kitti preset's, with ``--stereo`` or without.
    """
    def raw(c, name):
        K, D = c["K"], c["D"]
        return Camera("brown_conrady", dict(fx=K[0], fy=K[4], cx=K[2], cy=K[5], k1=D[0], k2=D[1], p1=D[2],
                                            p2=D[3], k3=D[4]), int(c["S"][0]), int(c["S"][1]), name=name)

    def rect(c, name):
        Pm = c["P_rect"]
        return Camera("rectilinear", dict(fx=Pm[0], fy=Pm[5], cx=Pm[2], cy=Pm[6]), int(c["S_rect"][0]),
                      int(c["S_rect"][1]), name=name)

    def rig(r, cam):
        return P.Rig(cam, r.T_vehicle_from_cam, r.T_vehicle_from_lidar)

    right = None
    if setup.right is not None:
        right = (rig(setup.right[0], raw(kitti_cams["03"], "kitti_03")),
                 rig(setup.right[1], rect(kitti_cams["03"], "kitti_rect_03")))
    return Setup(rig(setup.raw, raw(kitti_cams["02"], setup.raw.camera.name)),
                 rig(setup.rect, rect(kitti_cams["02"], "kitti_rect_02")), kitti_cams, setup.scale, setup.preset,
                 right)
