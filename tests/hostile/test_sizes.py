"""Hostile sizes (issue 25, part C1): every size a file declares is bounded before anything is allocated
for it: calibration sizes at parse time (``limits.MAX_SIDE``), image headers before decoding
(``images.MAX_PIXELS``), zip members of checkpoints and ``.npz`` by their declared uncompressed size,
``.npy`` headers by the bytes that follow, the network size a checkpoint declares, velodyne scans by
file size, synth's LiDAR density and frame count in its memory estimate.

Every case runs in ONE child under a 2.5 GiB address-space cap (``batch.run``): before the fix each of
them allocated gigabytes (7 GB for a calibration, 2.7 GB for a 20000² PNG, 1.9 GB inflated, 17 GiB for
the LiDAR rays). Each asserts exit 2 and one stderr line naming the file and the cause; the module's
last test asserts that no input changed and nothing new is on disk.
"""

from __future__ import annotations

import os
import re
import zipfile
from dataclasses import replace
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from urdn_cli.calib import render_camera
from urdn_cli.cameras.catalogue import euroc_ds_camera
from urdn_cli.nets.checkpoint import load_checkpoint

from ..evaluate.checkpoint_fixture import make_checkpoint
from ..lut.fixtures import folding_kb, kitti02, woodscape_fv
from . import batch, forge
from .harness import Untouched, one_error_line

BIG = 99999999
ORBSLAM = """%YAML:1.0
File.version: "1.0"
Camera.type: "Rectified"
Camera1.fx: 500.0
Camera1.fy: 500.0
Camera1.cx: 320.0
Camera1.cy: 240.0
Camera.width: 99999999
Camera.height: 480
"""


def _calibrations(folder) -> dict[str, object]:
    """One calibration file per format (read by ``urdn calib show``) whose width is 99999999 (WoodScape:
    1e12, as the issue's file), edited in the text each format writes."""
    cams = {"native": kitti02(), "opencv-yaml": kitti02(), "opencv-xml": kitti02(), "colmap": kitti02(),
            "ros": kitti02(), "kalibr": euroc_ds_camera(), "basalt": euroc_ds_camera(), "camodocal": folding_kb()}
    out = {}
    for fmt, cam in cams.items():
        text = render_camera(cam, fmt)
        edited = re.sub(rf"(?<![\d.]){cam.width}(?:\.0+)?(?![\d.])", str(BIG), text, count=1)
        assert edited != text, fmt
        out[fmt] = folder / f"wide_{fmt}.{'xml' if fmt == 'opencv-xml' else 'txt' if fmt == 'colmap' else 'yaml'}"
        out[fmt].write_text(edited)
    kitti = render_camera(kitti02(), "kitti")
    out["kitti"] = folder / "calib_cam_to_cam.txt"
    out["kitti"].write_text(re.sub(r"S_02: \S+", "S_02: 9.999999e+07", kitti))
    ws = render_camera(woodscape_fv(), "woodscape")
    out["woodscape"] = folder / "wide_woodscape.json"
    out["woodscape"].write_text(re.sub(r'"width": [\d.]+', '"width": 1e12', ws))
    out["orbslam"] = folder / "wide_orbslam.yaml"
    out["orbslam"].write_text(ORBSLAM)
    return out


def _checkpoint_bomb(good, path) -> None:
    """``good`` with its largest tensor record replaced by a deflated one declaring 1.9 GB (1.9 MB on disk)."""
    with zipfile.ZipFile(good) as z:
        infos = z.infolist()
        biggest = max((i for i in infos if "/data/" in i.filename), key=lambda i: i.file_size)
        members = [forge.bomb_member(i.filename, 1_900_000_000) if i is biggest
                   else (i.filename, z.read(i), 0, i.file_size, i.CRC) for i in infos]
    forge.write_zip(path, members)


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    """Build every input, run every case in one capped child, keep the results and the snapshot."""
    root = tmp_path_factory.mktemp("sizes")
    d = root / "in"
    d.mkdir()
    good = make_checkpoint(d / "good.pt", kitti02(), size=(64, 32))
    huge = d / "huge.pt"
    replace(load_checkpoint(good), size=(16384, 16384)).save(huge)
    _checkpoint_bomb(good, d / "bomb.pt")
    small = d / "small.png"
    cv2.imwrite(str(small), np.full((32, 64, 3), 120, np.uint8))
    forge.zero_png(d / "zeros20000.png", 20000, 20000)
    forge.forged_jpeg(d / "forged.jpg", 20000, 20000)
    forge.forged_avi(d / "wide.avi", 12000, 12000)  # FFmpeg itself refuses beyond ~16000²
    rng = np.random.default_rng(0)
    ok, buf = cv2.imencode(".jpg", rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
    (d / "cut.jpg").write_bytes(buf.tobytes()[: len(buf) // 2])
    npy = forge.npy_header((4, 15000, 16384))  # 3.9 GB of float32 from 3.8 MB: more than the cap
    forge.write_zip(d / "bomb.npz", [forge.bomb_member("depth.npy", len(npy) + 4 * 15000 * 16384 * 4, npy)])
    (d / "forged.npy").write_bytes(forge.npy_header((50000, 50000)) + bytes(64))  # 10 GB declared, 64 B held
    sparse_dir = tmp_path_factory.mktemp("sparse")  # outside the snapshot: hashing 2 GB of holes is slow
    sparse = sparse_dir / "0000000000.bin"
    with open(sparse, "wb") as f:
        f.truncate(2 * 2**30)
    calibs = _calibrations(d)

    def predict(image, ckpt=good):
        return ("cli", ["predict", "--checkpoint", str(ckpt), str(image), "--out", str(d / "out")])

    cases = {f"calib-{k}": ("cli", ["calib", "show", str(p)]) for k, p in calibs.items()}
    cases.update({
        "png-20000": predict(d / "zeros20000.png"),
        "jpeg-20000": predict(d / "forged.jpg"),
        "jpeg-truncated": predict(d / "cut.jpg"),
        "train-image": ("call", "urdn_cli.data.dataset:load_image", [str(d / "zeros20000.png"), [64, 32], [64, 32]]),
        "video-12000": ("call", "urdn_cli.data.layouts.frames:decoded_frames", [str(d / "wide.avi"), str(d / "cache")]),
        "ckpt-16384-predict": predict(small, huge),
        "ckpt-16384-export": ("cli", ["export", str(huge), "--format", "torchscript", "--out", str(d / "m.ts")]),
        "ckpt-bomb": predict(small, d / "bomb.pt"),
        "npz-bomb": ("call", "urdn_cli.evaluate.sources:load_predictions",
                     [str(d / "bomb.npz"), 4, None, ["a 1 l", "a 2 l", "a 3 l", "a 4 l"]]),
        "npy-forged": ("call", "urdn_cli.evaluate.groundtruth:read_depth_npy", [str(d / "forged.npy")]),
        "velodyne-2GB": ("call", "urdn_cli.data.kitti:read_velodyne", [str(sparse)]),
        "synth-lidar-step": ("cli", ["synth", str(d / "s1"), "--lidar-step", "1e-5", "--size", "64x32",
                                     "--frames", "3", "--sequences", "1"]),
        "synth-frames": ("cli", ["synth", str(d / "s2"), "--frames", "1000000000", "--size", "64x32",
                                 "--sequences", "1"]),
    })
    before = sparse.stat()
    with Untouched(d) as u:
        results = batch.run(cases, cwd=str(root), gib=2.5, timeout=600)
    return SimpleNamespace(results=results, untouched=u, d=d, calibs=calibs, sparse=sparse, sparse_before=before,
                           cases=cases)


@pytest.mark.slow  # one child under an address-space cap running every case: ~20-40 s
@pytest.mark.parametrize("fmt", ["native", "kitti", "woodscape", "opencv-yaml", "opencv-xml", "colmap", "ros",
                                 "kalibr", "basalt", "camodocal", "orbslam"])
def test_calibration_size_is_bounded_at_parse_time(probe, fmt):
    line = one_error_line(probe.results[f"calib-{fmt}"], str(probe.calibs[fmt]), "outside the limit of 1..16384 px")
    assert ("1000000000000" if fmt == "woodscape" else "9999999") in line


@pytest.mark.slow
@pytest.mark.parametrize("case, name", [("png-20000", "zeros20000.png"), ("jpeg-20000", "forged.jpg")])
def test_image_header_is_bounded_before_decoding(probe, case, name):
    one_error_line(probe.results[case], str(probe.d / name), "declares 20000x20000 px", "before decoding")


@pytest.mark.slow
def test_video_frame_size_is_bounded_before_decoding(probe):
    one_error_line(probe.results["video-12000"], str(probe.d / "wide.avi"), "declares 12000x12000 = 144000000 px")


@pytest.mark.slow
def test_training_reads_the_header_before_decoding(probe):
    one_error_line(probe.results["train-image"], str(probe.d / "zeros20000.png"), "20000x20000")


@pytest.mark.slow
def test_truncated_jpeg_is_refused(probe):
    one_error_line(probe.results["jpeg-truncated"], str(probe.d / "cut.jpg"), "truncated (no end marker)")


@pytest.mark.slow
@pytest.mark.parametrize("cmd", ["predict", "export"])
def test_checkpoint_size_is_bounded_before_the_network_runs(probe, cmd):
    one_error_line(probe.results[f"ckpt-16384-{cmd}"], "16384x16384 (the checkpoint's size)", "needs about",
                   "of memory")


@pytest.mark.slow
def test_deflated_checkpoint_member_is_refused_on_its_declared_size(probe):
    one_error_line(probe.results["ckpt-bomb"], str(probe.d / "bomb.pt"), "declares 1.8 GiB uncompressed",
                   "zip bomb")


@pytest.mark.slow
def test_npz_member_is_bounded_by_its_declared_size(probe):
    # 3.7 GiB declared (within the 8 GiB bound) does not fit what the cap leaves: refused before numpy inflates it
    one_error_line(probe.results["npz-bomb"], str(probe.d / "bomb.npz"), "3.7 GiB uncompressed, declared",
                   "needs about 3.7 GiB of memory")


@pytest.mark.slow
def test_npy_header_is_bounded_by_the_bytes_that_follow(probe):
    one_error_line(probe.results["npy-forged"], str(probe.d / "forged.npy"), "declares 9.3 GiB")


@pytest.mark.slow
def test_velodyne_scan_is_bounded_by_its_size(probe):
    one_error_line(probe.results["velodyne-2GB"], str(probe.sparse), "2.0 GiB is over the 64 MiB limit",
                   "velodyne scan")
    after = probe.sparse.stat()
    assert (after.st_size, after.st_mtime_ns) == (probe.sparse_before.st_size, probe.sparse_before.st_mtime_ns)


@pytest.mark.slow
@pytest.mark.parametrize("case, needle", [("synth-lidar-step", "--lidar-step 1e-05 (2304000000 rays a sweep)"),
                                          ("synth-frames", "--frames 1000000000")])
def test_synth_estimate_counts_lidar_density_and_frames(probe, case, needle):
    one_error_line(probe.results[case], needle, "needs about")


@pytest.mark.slow
def test_nothing_changed_and_nothing_new(probe):
    assert set(probe.results) == set(probe.cases)
    probe.untouched.assert_unchanged()
    assert not any(os.path.exists(probe.d / n) for n in ("out", "m.ts", "s1", "s2", "cache"))
