"""Readers for the calibration files of the wider ecosystem, on fixtures in each tool's exact layout:
model and every parameter, through the library and through ``urdn calib show --json``."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.calib import read_camera, write_camera
from urdn_cli.cli.main import app
from urdn_cli.errors import UserError

from . import ecosystem as E
from .fixtures import write

runner = CliRunner()

EUROC_CAM0 = dict(fx=458.654, fy=457.296, cx=367.215, cy=248.375, k1=-0.28340811, k2=0.07395907,
                  p1=0.00019359, p2=1.76187114e-05, k3=0.0)
TUMVI_KB = dict(fx=190.97847715128717, fy=190.9733070521226, cx=254.93170605935475, cy=256.8974428996504,
                k1=0.0034823894022493434, k2=0.0007150348452162257, k3=-0.0020532361418706202,
                k4=0.00020293673591811182)

#: (file name, text, extra show args, format recognised, model, size, params)
LAYOUTS = {
    "vins_mei": ("cam0_mei.yaml", E.VINS_MEI, [], "camodocal", "mei", (752, 480), E.VINS_MEI_PARAMS),
    "vins_pinhole": ("cam0_pinhole.yaml", E.VINS_PINHOLE, [], "camodocal", "brown_conrady", (752, 480),
                     E.VINS_PINHOLE_PARAMS),
    "vins_kb": ("cam0_tumvi.yaml", E.VINS_KB, [], "camodocal", "kannala_brandt", (512, 512), E.VINS_KB_PARAMS),
    "orb_euroc": ("EuRoC.yaml", E.ORB_EUROC, ["--size", "752x480"], "orbslam", "brown_conrady", (752, 480),
                  E.ORB_EUROC_PARAMS),
    "orb_tumvi": ("TUM-VI.yaml", E.ORB_TUMVI, [], "orbslam", "kannala_brandt", (512, 512), E.ORB_TUMVI_PARAMS),
    "openvins": ("kalibr_imucam_chain.yaml", E.OPENVINS_EUROC, [], "kalibr", "brown_conrady", (752, 480),
                 EUROC_CAM0),
    "opencv_sample_yml": ("out_camera_data.yml", E.OPENCV_SAMPLE_YML, [], "opencv", "brown_conrady", (640, 480),
                          E.OPENCV_SAMPLE_PARAMS),
    "opencv_sample_xml": ("out_camera_data.xml", E.OPENCV_SAMPLE_XML, [], "opencv", "brown_conrady", (640, 480),
                          E.OPENCV_SAMPLE_PARAMS),
    "ros_plumb_bob": ("ost.yaml", E.ROS_PLUMB_BOB, [], "ros", "brown_conrady", (752, 480), EUROC_CAM0),
    "ros_equidistant": ("camera_info.yaml", E.ROS_EQUIDISTANT, [], "ros", "kannala_brandt", (512, 512), TUMVI_KB),
    "kalibr_omni_radtan": ("camchain-omni.yaml", E.KALIBR_OMNI_RADTAN, [], "kalibr", "mei", (752, 480),
                           E.VINS_MEI_PARAMS),
    "colmap_radial_fisheye": ("cameras.txt", E.COLMAP_FISHEYE, [], "colmap", "kannala_brandt", (512, 512),
                              dict(fx=190.97, fy=190.97, cx=254.93, cy=256.89, k1=0.0034823894, k2=0.000715034845,
                                   k3=0.0, k4=0.0)),
    "colmap_simple_radial_fisheye": ("cameras.txt", E.COLMAP_FISHEYE, ["--camera", "2"], "colmap",
                                     "kannala_brandt", (512, 512),
                                     dict(fx=190.97, fy=190.97, cx=254.93, cy=256.89, k1=0.0034823894, k2=0.0,
                                          k3=0.0, k4=0.0)),
    "colmap_thin_prism_fisheye": ("cameras.txt", E.COLMAP_FISHEYE, ["--camera", "3"], "colmap", "kannala_brandt",
                                  (512, 512), dict(fx=190.97847715128717, fy=190.9733070521226,
                                                   cx=254.93170605935475, cy=256.8974428996504, k1=0.0034823894,
                                                   k2=0.000715034845, k3=-0.00205323614, k4=0.000202936736)),
}


def _strict(text: str):
    def bad(c):
        raise AssertionError(f"not strict JSON: {c}")

    return json.loads(text, parse_constant=bad)


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_reader_gives_model_and_every_parameter(name, tmp_path):
    fname, text, args, fmt, model, size, params = LAYOUTS[name]
    p = write(tmp_path, fname, text)
    camera = args[args.index("--camera") + 1] if "--camera" in args else None
    wh = tuple(int(v) for v in args[args.index("--size") + 1].split("x")) if "--size" in args else None
    cam = read_camera(p, camera=camera, size=wh)
    assert cam.model == model and (cam.width, cam.height) == size and cam.source["format"] == fmt
    assert cam.params == pytest.approx(params, rel=1e-15, abs=1e-15)
    r = runner.invoke(app, ["calib", "show", str(p), "--json", *args])
    assert r.exit_code == 0, r.stderr
    d = _strict(r.stdout)
    assert d["model"] == model and [d["width"], d["height"]] == list(size)
    assert d["params"] == pytest.approx(params, rel=1e-15, abs=1e-15) and set(d["params"]) == set(params)


def test_vins_mei_and_kalibr_omni_radtan_are_one_camera_and_cv2_omnidir_agrees(tmp_path):
    a = read_camera(write(tmp_path, "cam0_mei.yaml", E.VINS_MEI))
    b = read_camera(write(tmp_path, "camchain.yaml", E.KALIBR_OMNI_RADTAN))
    assert a.params == pytest.approx(b.params, rel=1e-15)
    p = a.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1.0]])
    rays, ok = a.unproject(a.pixel_grid()[::11, ::11].reshape(-1, 2))
    assert ok.all()
    ref, _ = cv2.omnidir.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, p["xi"],
                                       np.array([p["k1"], p["k2"], p["p1"], p["p2"]]))
    np.testing.assert_allclose(a.project(rays)[0], ref.reshape(-1, 2), rtol=0, atol=1e-9)


def test_openvins_keeps_t_imu_cam(tmp_path):
    p = write(tmp_path, "kalibr_imucam_chain.yaml", E.OPENVINS_EUROC)
    c1 = read_camera(p, camera="cam1")
    assert c1.model == "brown_conrady" and c1.params["cx"] == 379.999
    T = np.array(c1.extrinsics["T_ref_from_cam"])
    assert c1.extrinsics["reference"] == "imu"
    np.testing.assert_array_equal(T[:3, 3], [-0.0198435579556, 0.0453689425024, 0.00786212447038])
    np.testing.assert_allclose(np.array(c1.extrinsics["T_cam_from_ref"]) @ T, np.eye(4), atol=1e-12)


def test_orbslam_without_a_size_asks_for_it(tmp_path):
    p = write(tmp_path, "EuRoC.yaml", E.ORB_EUROC)
    r = runner.invoke(app, ["calib", "show", str(p)])
    assert r.exit_code == 2
    line = r.stderr.strip()
    assert "\n" not in line and "no image size" in line and "--size WxH" in line and "ORB-SLAM3" in line
    q = write(tmp_path, "TUM-VI.yaml", E.ORB_TUMVI)
    with pytest.raises(UserError, match="--size 640x480 differs from the file's Camera.width/height 512x512"):
        read_camera(q, size=(640, 480))
    with pytest.raises(UserError, match=r"no camera '2' \(the file has camera 1\)"):
        read_camera(q, camera="2")


def test_rational_models_are_converted_with_a_residual_report(tmp_path):
    ros = read_camera(write(tmp_path, "depth.yaml", E.ROS_RATIONAL))
    col = read_camera(write(tmp_path, "cameras.txt", E.COLMAP_FISHEYE), camera="4")
    for cam in (ros, col):
        assert cam.model == "brown_conrady" and cam.fit["source_model"] == "opencv_rational"
        assert cam.fit["origin"]["params"]["k6"] == 1.5335
        # the report is honest: the written model against the rational one, by cv2.projectPoints
        K = np.array([[504.2, 0, 321.8], [0, 504.3, 329.1], [0, 0, 1.0]])
        uv = cam.pixel_grid()[::9, ::9].reshape(-1, 2)
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, np.array(E.ROS_RATIONAL_D),
                                 criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15)).reshape(-1, 2)
        rays = np.concatenate([xy, np.ones((len(xy), 1))], 1)
        err = np.linalg.norm(cam.project(rays)[0] - uv, axis=1)
        assert 0 < cam.fit["rms_px"] < 1.0 and err.max() <= cam.fit["border_max_px"] + cam.fit["max_px"]
        assert np.sqrt(np.mean(err**2)) == pytest.approx(cam.fit["rms_px"], rel=0.25)
    assert ros.params == pytest.approx(col.params, rel=1e-6, abs=1e-9)  # COLMAP's +0.5 origin undone


def test_colmap_models_no_urdn_model_holds_are_refused(tmp_path):
    bad = E.COLMAP_FISHEYE.replace("0 0 -0.00205323614 0.000202936736 0 0", "1e-4 0 -0.00205323614 0.000202936736 0 0")
    with pytest.raises(UserError, match="THIN_PRISM_FISHEYE with tangential or thin-prism terms"):
        read_camera(write(tmp_path, "cameras.txt", bad), camera="3")


def test_writers_for_the_new_formats_round_trip(tmp_path):
    mei = read_camera(write(tmp_path, "cam0_mei.yaml", E.VINS_MEI))
    kb = read_camera(write(tmp_path, "cam0_tumvi.yaml", E.VINS_KB))
    for cam, fmts in ((mei, ("camodocal", "kalibr", "native")), (kb, ("camodocal", "ros", "kalibr"))):
        for fmt in fmts:
            back = read_camera(write_camera(cam, tmp_path / f"{cam.model}_{fmt}.out", fmt=fmt))
            assert back.model == cam.model and back.params == pytest.approx(cam.params, rel=1e-15), fmt
    text = (tmp_path / "mei_camodocal.out").read_text()
    assert text.startswith("%YAML:1.0\n---\nmodel_type: MEI\n") and "gamma1: 2138.761912201777" in text


@pytest.mark.parametrize("fname,text", [("camchain.yaml", E.KALIBR_OMNI_RADTAN), ("cameras.txt", E.COLMAP_FISHEYE),
                                        ("ost.yaml", E.ROS_PLUMB_BOB), ("c.yaml", E.VINS_MEI)])
def test_forcing_opencv_on_another_format_is_one_line(fname, text, tmp_path):
    p = write(tmp_path, fname, text)
    for fmt in ("opencv-yaml", "opencv-xml", "basalt", "kitti", "ros", "orbslam", "camodocal", "native"):
        r = runner.invoke(app, ["calib", "show", str(p), "--format", fmt])
        if r.exit_code == 0:
            continue  # the format it is (ROS plumb_bob read as ROS)
        assert r.exit_code == 2, (fmt, r.stderr, r.exception)
        assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: ") and "Traceback" not in r.stderr
        assert "forced" in r.stderr, r.stderr


@pytest.mark.parametrize("text,message", [
    (E.OPENCV_SAMPLE_YML[:400], "not valid YAML|missing key"),
    (E.OPENCV_SAMPLE_XML[:500], "not valid XML"),
    ('<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY a "aaaa">]>\n<opencv_storage><image_Width>&a;</image_Width>'
     "</opencv_storage>\n", "DOCTYPE"),
    ("%YAML:1.0\nfoo: [1, 2\n", "not valid YAML"),
    ("%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n", "none of the calibration formats"),
])
def test_truncated_and_hostile_opencv_files_are_one_line(text, message, tmp_path):
    p = write(tmp_path, "c.xml" if text.startswith("<") else "c.yml", text)
    r = runner.invoke(app, ["calib", "show", str(p)])
    assert r.exit_code == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert __import__("re").search(message, r.stderr), r.stderr


def test_a_yaml_alias_bomb_is_refused_at_once(tmp_path):
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
    p = write(tmp_path, "bomb.yaml", "\n".join(lines) + "\n")
    assert p.stat().st_size < 1100
    import time

    t = time.perf_counter()
    r = runner.invoke(app, ["calib", "show", str(p)])
    assert time.perf_counter() - t < 2.0
    assert r.exit_code == 2 and "aliases expand past" in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.parametrize("value", ["true", "'88.2'", '"88.2"', "yes"])
def test_numbers_are_strict(value, tmp_path):
    native = ("format: urdn-camera/1\nmodel: rectilinear\nwidth: 10\nheight: 10\n"
              f"params: {{fx: {value}, fy: 1, cx: 1, cy: 1}}\n")
    with pytest.raises(UserError, match=r"params.fx: expected numbers, got a (boolean|string)"):
        read_camera(write(tmp_path, "n.yaml", native))
    vins = E.VINS_MEI.replace("xi: 3.6313355285286337e+00", f"xi: {value}")
    with pytest.raises(UserError, match=r"mirror_parameters.xi: expected numbers, got a (boolean|string)"):
        read_camera(write(tmp_path, "v.yaml", vins))
    ros = E.ROS_PLUMB_BOB.replace("image_width: 752", f"image_width: {value}")
    with pytest.raises(UserError, match=r"image_width: expected numbers"):
        read_camera(write(tmp_path, "r.yaml", ros))


def test_yaml_12_exponents_without_a_dot_are_numbers(tmp_path):
    cam = read_camera(write(tmp_path, "v.yaml", E.VINS_MEI.replace("6.7297684030310243e-04", "6e-4")))
    assert cam.params["p2"] == 6e-4


def test_a_yaml_file_of_no_format_says_what_each_format_lacks(tmp_path):
    p = write(tmp_path, "x.yaml", "%YAML:1.0\n---\nimage_width: 752\nimage_height: 480\nfocal: 400\n")
    r = runner.invoke(app, ["calib", "show", str(p)])
    assert r.exit_code == 2 and r.stderr.count("\n") == 1
    for fmt, wants in (("Kalibr camchain YAML", "camN blocks with camera_model"),
                       ("ROS camera_info YAML", "distortion_model"),
                       ("CamOdoCal / VINS camera YAML", "model_type"),
                       ("ORB-SLAM3 settings YAML", "Camera.type"),
                       ("OpenCV FileStorage YAML", "Camera_Matrix")):
        assert fmt in r.stderr and wants in r.stderr, (fmt, r.stderr)
    assert "missing key 'camera_matrix'" not in r.stderr


def test_recognised_format_is_named_in_errors(tmp_path):
    p = write(tmp_path, "c.yaml", E.VINS_MEI.replace("   u0: 3.6119856633263799e+02\n", ""))
    with pytest.raises(UserError, match=r"missing key 'u0' in projection_parameters \(read as CamOdoCal / VINS "
                                        r"camera YAML, recognised\)"):
        read_camera(p)


def test_ds_camchain_show_json_is_strict(tmp_path):
    from .fixtures import KALIBR_CAMCHAIN

    r = runner.invoke(app, ["calib", "show", str(write(tmp_path, "camchain.yaml", KALIBR_CAMCHAIN)), "--json"])
    assert r.exit_code == 0 and "NaN" not in r.stdout
    d = _strict(r.stdout)
    assert d["hfov_deg"] is None or math.isfinite(d["hfov_deg"])
