"""One Layout module per dataset kind: it alone knows the paths, and what its Writer writes its reader reads."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import urdn_cli
from urdn_cli.cameras import Camera
from urdn_cli.data import SplitLine, detect_layout, frame_paths, open_dataset
from urdn_cli.data.layouts import kitti_raw as KL
from urdn_cli.data.layouts import woodscape as WL
from urdn_cli.data.synthetic import presets as P
from urdn_cli.data.synthetic.writer import kitti_cam_to_cam_text, kitti_velo_to_cam_text

#: folder and file names of the KITTI raw and WoodScape trees
NAMES = ("image_0", "image_", "velodyne_points", "oxts", "proj_depth", "dense_depth", "dense_distance",
         "calib_cam_to_cam.txt", "calib_velo_to_cam.txt", "calib_cam_", "timestamps.txt", "_sync", "_extract",
         "rgb_images", "previous_images", "calibration_data", "vehicle_data", "synthetic_gt", "masks", "_prev.png")


def _code_strings(path: Path):
    """(line, text) of every string constant in a module that is not a docstring, an option's
    ``help=`` text or part of a message (an f-string's literal parts count)."""
    tree = ast.parse(path.read_text())
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                skip.add(id(first.value))
        if isinstance(node, ast.keyword) and node.arg == "help":
            skip.update(id(n) for n in ast.walk(node.value))
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) in (
                "UserError", "ValueError", "OSError"):
            skip.update(id(n) for a in node.args[:1] for n in ast.walk(a))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            yield node.lineno, node.value


def test_dataset_paths_are_known_only_in_their_layout_module():
    """No module outside ``data/layouts/`` names a KITTI or WoodScape folder or file in code (the
    formats' readers, the evaluation, the trainer and the synthetic writer go through a layout)."""
    pkg = Path(urdn_cli.__file__).parent
    found = []
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg).as_posix()
        if rel.startswith("data/layouts/") or rel.startswith("calib/"):  # calib: format names of calibration files
            continue
        for line, text in _code_strings(path):
            for name in NAMES:
                if text == name or text.startswith(name + "/") or (name.endswith("_") and text.startswith(name)
                                                                     and len(text) <= len(name) + 3):
                    found.append(f"{rel}:{line}: {text!r}")
    assert found == []


def _kitti_cams(sx: float, sy: float) -> dict:
    from urdn_cli.data.synthetic.writer import _scale_K, _scale_P

    out = {}
    for cid, c in P.KITTI_CAM.items():
        e = {k: list(v) for k, v in c.items()}
        e["S"], e["S_rect"] = [round(c["S"][0] * sx), round(c["S"][1] * sy)], [round(c["S_rect"][0] * sx),
                                                                               round(c["S_rect"][1] * sy)]
        e["K"], e["P_rect"] = _scale_K(c["K"], sx, sy), _scale_P(c["P_rect"], sx, sy)
        out[cid] = e
    return out


def test_kitti_writer_writes_what_the_reader_reads(tmp_path):
    """A KITTI tree written by ``kitti_raw.Writer`` alone (no rendering: known pixels and values) opens as
    a dataset: raw frames matched to sync ones by timestamp, OXTS displacements, ground truth paths."""
    root = tmp_path / "k"
    w = KL.Writer(root)
    W, H = 87, 32  # KITTI's 1392×512 / 16
    w.date("2011_09_26", kitti_cam_to_cam_text(_kitti_cams(W / 1392, H / 512)), kitti_velo_to_cam_text())
    t0 = 1_317_000_000 * 10**9
    rng = np.random.default_rng(0)
    speeds = [10.0, 12.0, 14.0, 16.0]
    for kind, n, delay in (("sync", 4, 0), ("extract", 6, 3_000_000)):
        stamps = [t0 + (i - (kind == "extract")) * 100_000_000 + delay for i in range(n)]
        dw = w.drive("2011_09_26", "2011_09_26_drive_0001", kind, ["02"], stamps)
        for f in range(n):
            rgb = np.full((H, W, 3), (f + (kind == "sync")) / 10.0)
            depth = rng.uniform(2, 50, (H, W)).astype(np.float32)
            dw.frame("02", f, rgb, depth, depth * 1.1)
            dw.lidar(f, np.array([[10.0, 0.0, 0.0, 0.5]]))
            dw.oxts(f, {"lat": 49.0, "lon": 8.4, "vf": speeds[min(f, 3)]})
    w.splits({"train": ["2011_09_26/2011_09_26_drive_0001_sync 0000000002 l"]})
    assert detect_layout(root) == "kitti"
    line = SplitLine("2011_09_26/2011_09_26_drive_0001_sync", 2, "l")
    fp = frame_paths(root, line, raw=True)
    assert fp.image == root / "2011_09_26/2011_09_26_drive_0001_extract/image_02/data/0000000003.png"
    assert fp.velodyne == root / "2011_09_26/2011_09_26_drive_0001_sync/velodyne_points/data/0000000002.bin"
    assert frame_paths(root, line, raw=False).improved_gt.is_file()
    # Monodepth2's JPEG copies: eval (frame_paths) finds the .jpg where the .png is gone, as training does
    png = frame_paths(root, line, raw=False).image
    png.rename(png.with_suffix(".jpg"))
    assert frame_paths(root, line, raw=False).image == png.with_suffix(".jpg")
    png.with_suffix(".jpg").rename(png)
    ds = open_dataset(root, "eigen", "train", size=(W, H), raw=True, min_speed=0.0)
    item = ds[0]
    # extract frame e is sync frame e − 1: the raw frames are sync 1, 2, 3, whose grey is (f + 1) / 10
    np.testing.assert_allclose(item["color"][:, 0, 0, 0].numpy(), [0.2, 0.3, 0.4], atol=1 / 255)
    np.testing.assert_allclose(item["displacement"].numpy(), [1.3, 1.5], rtol=1e-5)  # mean speed × 0.1 s
    assert ds.cameras["2011_09_26/02/raw"].params["fx"] == pytest.approx(P.KITTI_CAM["02"]["K"][0] * W / 1392,
                                                                         rel=1e-6)


def test_woodscape_writer_writes_what_the_reader_reads(tmp_path):
    """A WoodScape tree written by ``woodscape.Writer`` alone opens as a dataset of (previous, current)
    pairs with its per-image calibration and vehicle-data displacement."""
    root = tmp_path / "ws"
    w = WL.Writer(root)
    fv = P.woodscape_camera().scaled(64, 48)
    text = WL.calibration_json(fv, P.woodscape_T_vehicle_from_cam(), "FV")
    assert json.loads(text)["intrinsic"]["width"] == 64
    for fid in (3, 9):
        iid = WL.image_id(fid, "FV")
        w.image(iid, np.full((48, 64, 3), 0.6))
        w.previous(iid, np.full((48, 64, 3), 0.2))
        w.vehicle(iid, True, 1_000_000 * fid, 36.0)
        w.vehicle(iid, False, 1_000_000 * fid + 50_000, 36.0)  # 50 ms at 10 m/s: 0.5 m
        w.calibration(iid, text)
        w.ground_truth(iid, np.ones((48, 64), np.float32), np.ones((48, 64), np.float32), np.zeros((1, 4)))
    w.splits({"train": [WL.split_line(3, "FV"), WL.split_line(9, "FV")]})
    assert (root / "splits/eigen/train_files.txt").read_text() == "00003_FV.png\n00009_FV.png\n"
    assert detect_layout(root) == "woodscape"
    ds = open_dataset(root, "eigen", "train", size=(64, 48), crop="none")
    assert len(ds) == 2 and ds[0]["pair"]
    np.testing.assert_allclose(ds[0]["displacement"].numpy(), [0.5, 0.0], rtol=1e-5)
    np.testing.assert_allclose(ds[0]["color"][:2, 0, 0, 0].numpy(), [0.2, 0.6], atol=1 / 255)
    cam = next(iter(ds.native_cameras.values()))
    assert isinstance(cam, Camera) and cam.params["k1"] == pytest.approx(fv.params["k1"], rel=1e-6)
    fp = frame_paths(root, SplitLine("", 9, "FV"))
    assert fp.dense_depth == root / "synthetic_gt/dense_depth/00009_FV.npy" and fp.velodyne.is_file()
