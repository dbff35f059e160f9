"""OpenCV, Kalibr, Basalt, COLMAP and native readers, detection, and every writer's round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from urdn_cli.calib import read_camera, render_camera, writable_formats, write_camera
from urdn_cli.cameras import create
from urdn_cli.cameras.catalogue import kitti_rect_camera, woodscape_camera
from urdn_cli.errors import UserError

from .fixtures import BASALT_DS, BASALT_DS0, KALIBR_CAMCHAIN, KITTI_02, KITTI_CAM_TO_CAM, WOODSCAPE_FV, write

# KITTI camera 02 in the layout of OpenCV's calibration sample (the real numbers of K_02, D_02)
OPENCV_KITTI_YAML = """%YAML:1.0
---
image_width: 1392
image_height: 512
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.597910e+02, 0., 6.960217e+02, 0., 9.569251e+02, 2.241806e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -3.691481e-01, 1.968681e-01, 1.353473e-03, 5.677587e-04, -6.770705e-02 ]
avg_reprojection_error: 0.2
"""

OPENCV_KITTI_XML = """<?xml version="1.0"?>
<opencv_storage>
<image_width>1392</image_width>
<image_height>512</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    9.597910e+02 0. 6.960217e+02 0. 9.569251e+02 2.241806e+02 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>1</rows>
  <cols>5</cols>
  <dt>d</dt>
  <data>
    -3.691481e-01 1.968681e-01 1.353473e-03 5.677587e-04 -6.770705e-02</data></distortion_coefficients>
</opencv_storage>
"""

# a cv2.fisheye calibration (OpenCV sample with fisheye_model: 1); KB4 numbers of Basalt's EuRoC kb4 cam0
OPENCV_FISHEYE_YAML = """%YAML:1.0
---
fisheye_model: 1
image_width: 752
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 460.76484651566468, 0., 365.8216696303466, 0., 459.4051018049483, 249.33058113853824, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 4
   dt: d
   data: [ -0.0032436951780087, 0.04444751225262828, -0.0408541223452368, 0.00996706581016977 ]
"""

# COLMAP cameras.txt with EuRoC cam1 (Kalibr's radtan numbers; COLMAP's principal point is +0.5)
COLMAP_TXT = """# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
# Number of cameras: 2
1 OPENCV 752 480 457.587 456.134 380.499 255.738 -0.28368365 0.07451284 -0.00010473 -3.555907e-05
2 SIMPLE_PINHOLE 1242 375 721.5377 610.0593 173.354
"""


def _rays(cam, n=23):
    """Rays of a grid of the camera's valid pixels ``(M, 3)``."""
    g = cam.pixel_grid()[:: max(cam.height // n, 1), :: max(cam.width // n, 1)].reshape(-1, 2)
    rays, ok = cam.unproject(g)
    return rays[ok]


def _same_projection(a, b, tol=1e-9):
    rays = _rays(a)
    ua, va = a.project(rays)
    ub, vb = b.project(rays)
    assert va.all() and vb.all()
    np.testing.assert_allclose(ub, ua, atol=tol, rtol=0)


def test_opencv_yaml_and_xml_read_kitti_02(tmp_path):
    a = read_camera(write(tmp_path, "kitti02.yaml", OPENCV_KITTI_YAML))
    b = read_camera(write(tmp_path, "kitti02.xml", OPENCV_KITTI_XML))
    for cam in (a, b):
        assert cam.model == "brown_conrady" and (cam.width, cam.height) == (1392, 512)
        assert cam.params == KITTI_02
    assert a.source["format"] == "opencv"


def test_opencv_reader_matches_cv2_projectpoints(tmp_path):
    import cv2

    cam = read_camera(write(tmp_path, "k.yaml", OPENCV_KITTI_YAML))
    pts = np.array([[0.3, -0.1, 1.0], [-0.6, 0.2, 1.5], [0.01, 0.02, 3.0]])
    K = np.array([[959.791, 0, 696.0217], [0, 956.9251, 224.1806], [0, 0, 1]])
    D = np.array([-3.691481e-01, 1.968681e-01, 1.353473e-03, 5.677587e-04, -6.770705e-02])
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
    np.testing.assert_allclose(cam.project(pts)[0], ref.reshape(-1, 2), atol=1e-9)

    fe = read_camera(write(tmp_path, "f.yaml", OPENCV_FISHEYE_YAML))
    assert fe.model == "kannala_brandt" and fe.params["k4"] == 0.00996706581016977
    Kf = np.array([[fe.params["fx"], 0, fe.params["cx"]], [0, fe.params["fy"], fe.params["cy"]], [0, 0, 1]])
    Df = np.array([fe.params[k] for k in ("k1", "k2", "k3", "k4")])
    ref, _ = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), Kf, Df)
    np.testing.assert_allclose(fe.project(pts)[0], ref.reshape(-1, 2), atol=1e-8)


def test_kalibr_camchain(tmp_path):
    p = write(tmp_path, "camchain-ds.yaml", KALIBR_CAMCHAIN)
    c0 = read_camera(p)
    assert c0.model == "double_sphere" and (c0.width, c0.height) == (752, 480)
    assert c0.params == pytest.approx(BASALT_DS0, rel=1e-15)
    c1 = read_camera(p, camera="cam1")
    assert c1.model == "brown_conrady"
    assert c1.params == {"fx": 457.587, "fy": 456.134, "cx": 379.999, "cy": 255.238, "k1": -0.28368365,
                         "k2": 0.07451284, "p1": -0.00010473, "p2": -3.555907e-05, "k3": 0.0}
    assert c1.extrinsics["reference"] == "cam0"
    assert c1.extrinsics["T_cam_from_ref"][0][3] == -0.1100741
    with pytest.raises(UserError, match=r"no camera 'cam2' \(the file has cam0, cam1\)"):
        read_camera(p, camera="cam2")


def test_basalt_ds_and_the_ucm_alpha_form(tmp_path):
    p = write(tmp_path, "calib.json", BASALT_DS)
    c = read_camera(p)
    assert c.model == "double_sphere" and c.params == BASALT_DS0
    T = np.array(c.extrinsics["T_ref_from_cam"])
    assert c.extrinsics["reference"] == "imu" and T[0, 3] == -0.016774788924641532
    assert read_camera(p, camera="1").params["fx"] == 361.6713883800533
    with pytest.raises(UserError, match=r"no camera '2' \(the file has cameras 0..1\)"):
        read_camera(p, camera="2")
    # Basalt ucm: α = 0.6, f_basalt = 200 -> ξ = 1.5, f = 500; the same pixel for the same ray
    d = json.loads(BASALT_DS)
    d["value0"]["intrinsics"][0] = {"camera_type": "ucm", "intrinsics": {
        "fx": 200.0, "fy": 190.0, "cx": 370.0, "cy": 250.0, "alpha": 0.6}}
    u = read_camera(write(tmp_path, "ucm.json", json.dumps(d)))
    assert u.model == "ucm"
    assert u.params == pytest.approx({"fx": 500.0, "fy": 475.0, "cx": 370.0, "cy": 250.0, "xi": 1.5}, rel=1e-14)
    X = np.array([0.4, -0.3, 0.2])
    n = np.linalg.norm(X)
    basalt_u = 200.0 * X[0] / (0.6 * n + 0.4 * X[2]) + 370.0  # Basalt's UnifiedCamera::project
    assert u.project(X)[0][0] == pytest.approx(basalt_u, abs=1e-9)


def test_colmap_half_pixel_origin(tmp_path):
    p = write(tmp_path, "cameras.txt", COLMAP_TXT)
    c = read_camera(p)
    assert c.model == "brown_conrady" and c.params["cx"] == pytest.approx(379.999, abs=1e-12)
    assert c.params["cy"] == pytest.approx(255.238, abs=1e-12) and c.params["k3"] == 0.0
    r = read_camera(p, camera="2")
    assert r.model == "rectilinear"
    assert r.params == pytest.approx({"fx": 721.5377, "fy": 721.5377, "cx": 609.5593, "cy": 172.854}, abs=1e-12)
    # written back, COLMAP's file holds cx + 0.5; read again the camera projects identically
    out = write_camera(c, tmp_path / "out" / "cameras.txt")
    assert "380.499" in out.read_text()
    _same_projection(c, read_camera(out))


ALL = [
    create("rectilinear", 1242, 375, **kitti_rect_camera().params),
    create("stereographic", 640, 480, fx=250.0, fy=251.0, cx=320.3, cy=239.1),
    create("brown_conrady", 1392, 512, **KITTI_02),
    create("brown_conrady", 752, 480, fx=457.587, fy=456.134, cx=379.999, cy=255.238, k1=-0.28368365,
           k2=0.07451284, p1=-0.00010473, p2=-3.555907e-05, k3=0.0),
    create("kannala_brandt", 752, 480, fx=460.76484651566468, fy=459.4051018049483, cx=365.8216696303466,
           cy=249.33058113853824, k1=-0.0032436951780087, k2=0.04444751225262828, k3=-0.0408541223452368,
           k4=0.00996706581016977),
    create("polynomial", 1280, 966, **woodscape_camera().params),
    create("ucm", 752, 480, fx=500.0, fy=475.0, cx=370.0, cy=250.0, xi=1.5),
    create("eucm", 752, 480, fx=460.97, fy=459.78, cx=365.82, cy=249.33, alpha=0.5984, beta=1.1124),
    create("double_sphere", 752, 480, **BASALT_DS0),
    create("mei", 752, 480, fx=2138.7619122017772, fy=2131.5886210259278, cx=361.19856633263799,
           cy=248.27644773395667, xi=3.6313355285286337, k1=1.1757726639872075, k2=15.491281051140213,
           p1=-8.1237172954550494e-04, p2=6.7297684030310243e-04),
]


@pytest.mark.parametrize("cam", ALL, ids=lambda c: f"{c.model}_{c.width}")
def test_every_writer_round_trips(cam, tmp_path):
    fmts = writable_formats(cam)
    assert fmts[0] == "native"
    expect = {"rectilinear": 8, "stereographic": 1, "brown_conrady": 8 if cam.params.get("k3") == 0 else 6,
              "kannala_brandt": 8, "polynomial": 2, "ucm": 3, "eucm": 3, "double_sphere": 3, "mei": 3}[cam.model]
    assert len(fmts) == expect, fmts
    for fmt in fmts:
        out = write_camera(cam, tmp_path / f"{fmt}.calib", fmt=fmt)
        back = read_camera(out)  # detected from content
        assert (back.width, back.height) == (cam.width, cam.height), fmt
        if not (fmt in ("kitti", "ros") and cam.model == "rectilinear"):  # zero distortion: brown_conrady
            assert back.model == cam.model, fmt
        _same_projection(cam, back)


def test_a_format_that_cannot_hold_the_model_names_those_that_can(tmp_path):
    cam = ALL[-2]  # double sphere
    with pytest.raises(UserError, match="formats that can: native, kalibr, basalt"):
        write_camera(cam, tmp_path / "x.yaml", fmt="colmap")
    assert not (tmp_path / "x.yaml").exists()
    with pytest.raises(UserError, match="Kalibr's radtan has no k3"):
        render_camera(ALL[2], "kalibr")
    with pytest.raises(UserError, match="unknown calibration format 'matlab'"):
        render_camera(ALL[2], "matlab")


def test_write_format_from_the_file_name(tmp_path):
    kb = ALL[4]
    assert "<opencv_storage>" in write_camera(kb, tmp_path / "c.xml").read_text()
    assert "OPENCV_FISHEYE" in write_camera(kb, tmp_path / "cameras.txt").read_text()
    assert '"camera_type": "kb4"' in write_camera(kb, tmp_path / "c.json").read_text()
    assert "format: urdn-camera/1" in write_camera(kb, tmp_path / "c.yaml").read_text()
    poly = ALL[5]
    assert '"radial_poly"' in write_camera(poly, tmp_path / "p.json").read_text()


BAD = {
    "empty": ("", "empty file"),
    "blank": ("\n  \n", "empty file"),
    "binary": (bytes(range(256)) * 4, "binary data"),
    "not-utf8": (b"\xff\xfe\xfa model: x", "binary data"),
    "unknown": ("hello: world\n", "a YAML mapping that is none of the calibration formats; tried as urdn-camera/1 "
                "YAML .*Kalibr camchain YAML .*ROS camera_info YAML .*OpenCV FileStorage YAML"),
    "json-other": ('{"a": 1}', "a JSON object that is none of the JSON calibration formats: tried as Basalt"),
    "json-broken": ('{"value0": ', "not valid JSON"),
    "native-nan": ("format: urdn-camera/1\nmodel: rectilinear\nwidth: 10\nheight: 10\n"
                   "params: {fx: .nan, fy: 1, cx: 1, cy: 1}\n", "params.fx: value 1 is nan"),
    "native-model": ("format: urdn-camera/1\nmodel: mystery\nwidth: 10\nheight: 10\nparams: {fx: 1}\n",
                     "unknown camera model 'mystery'"),
    "native-missing": ("format: urdn-camera/1\nmodel: rectilinear\nwidth: 10\nheight: 10\n"
                       "params: {fx: 1, fy: 1, cx: 1}\n", "missing parameter cy"),
    "opencv-count": (OPENCV_KITTI_YAML.replace("rows: 5", "rows: 6"), "camera_matrix|distortion_coefficients"),
    "opencv-missing": (OPENCV_KITTI_YAML.replace("image_height: 512\n", ""), "missing key 'image_height'"),
    "opencv-thin-prism": (OPENCV_KITTI_YAML.replace("rows: 5", "rows: 12").replace(
        "-6.770705e-02 ]", "-6.770705e-02, 0., 0., 0., 1e-3, 0., 0., 0. ]"), "thin-prism or tilt terms"),
    "kalibr-count": (KALIBR_CAMCHAIN.replace("intrinsics: [-0.2409573942178872, ", "intrinsics: ["),
                     "cam0.intrinsics: expected 6 values, got 5"),
    "kalibr-nan": (KALIBR_CAMCHAIN.replace("0.566996899163044,", ".nan,"), "cam0.intrinsics: value 2 is nan"),
    "kalibr-model": (KALIBR_CAMCHAIN.replace("camera_model: ds", "camera_model: fov"), "'fov' is not supported"),
    "basalt-missing": (BASALT_DS.replace('"xi": -0.2409573942178872,', ""), "missing key 'xi'"),
    "basalt-type": (BASALT_DS.replace('"camera_type": "ds"', '"camera_type": "fov"', 1), "'fov' is not supported"),
    "colmap-count": (COLMAP_TXT.replace(" -3.555907e-05", ""), "line 4 OPENCV params: expected 8 values, got 7"),
    "colmap-model": (COLMAP_TXT.replace("1 OPENCV", "1 SIMPLE_FOV"), "'SIMPLE_FOV' is not supported"),
    "colmap-fov": (COLMAP_TXT.replace("1 OPENCV 752 480 457.587 456.134 380.499 255.738 -0.28368365 0.07451284 "
                                      "-0.00010473 -3.555907e-05", "1 FOV 752 480 457.587 456.134 380.5 255.7 0.9"),
                   "FOV model .* is held by no urdn model"),
    "kitti-garbage": (KITTI_CAM_TO_CAM + "this is not a key\n", "expected 'KEY: values'"),
    "woodscape-nan": (WOODSCAPE_FV.replace('"k2": -31.988', '"k2": NaN'), "intrinsic.k2: value 1 is nan"),
    "woodscape-size": (WOODSCAPE_FV.replace('"width": 1280.0', '"width": 1280.5'), "intrinsic.width: must be"),
    "basalt-nan": (BASALT_DS.replace('"fx": 349.7560023050409', '"fx": NaN'), "intrinsics.fx: value 1 is nan"),
    "basalt-resolution": (BASALT_DS.replace("[[752, 480], [752, 480]]", "[[752], [752, 480]]"),
                          r"resolution\[0\]: expected 2 values, got 1"),
    "colmap-nan": (COLMAP_TXT.replace("457.587 456.134", "nan 456.134"), "value 1 is nan"),
    "opencv-nan": (OPENCV_KITTI_YAML.replace("9.597910e+02,", ".nan,"), "camera_matrix.data: value 1 is nan"),
    "opencv-fisheye-count": (OPENCV_FISHEYE_YAML.replace("cols: 4", "cols: 5").replace(
        "0.00996706581016977 ]", "0.00996706581016977, 0. ]"), "fisheye model needs 4 values"),
    "kalibr-resolution": (KALIBR_CAMCHAIN.replace("resolution: [752, 480]\n  rostopic: /cam0",
                                                  "resolution: [752]\n  rostopic: /cam0"),
                          "cam0.resolution: expected 2 values, got 1"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_is_one_line_naming_the_file(name, tmp_path):
    content, message = BAD[name]
    p = tmp_path / f"{name}.calib"
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content)
    with pytest.raises(UserError) as e:
        read_camera(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) and "\n" not in msg
    assert __import__("re").search(message, msg), msg


def test_rectified_is_for_kitti_only(tmp_path):
    with pytest.raises(UserError, match="--rectified applies to KITTI"):
        read_camera(write(tmp_path, "c.json", BASALT_DS), rectified=True)


def test_extrinsics_survive_kalibr_and_basalt_writers(tmp_path):
    cam = read_camera(write(tmp_path, "calib.json", BASALT_DS))  # T_imu_cam of EuRoC cam0
    T = np.array(cam.extrinsics["T_ref_from_cam"])
    for fmt in ("basalt", "kalibr"):
        back = read_camera(write_camera(cam, tmp_path / f"out_{fmt}", fmt=fmt))
        assert back.extrinsics["reference"] == "imu"
        np.testing.assert_allclose(back.extrinsics["T_ref_from_cam"], T, atol=1e-12)


def test_missing_file_and_forced_format(tmp_path):
    with pytest.raises(UserError, match="No such file"):
        read_camera(tmp_path / "nope.yaml")
    p = write(tmp_path, "fv.json", WOODSCAPE_FV)
    with pytest.raises(UserError, match="missing key 'value0'"):
        read_camera(p, fmt="basalt")
    with pytest.raises(UserError, match="unknown calibration format 'bogus'"):
        read_camera(p, fmt="bogus")


def test_registry_imports_its_readers_statically_and_detects_by_declared_syntax():
    """formats.py names its reader modules in import statements (no importlib / __import__ by a
    string), and detection tries exactly the formats that declare the document's syntax."""
    import ast
    import inspect

    from urdn_cli.calib import formats

    tree = ast.parse(inspect.getsource(formats))
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} | {
        n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    assert not {"importlib", "import_module", "__import__"} & names
    reg = formats._fill()
    by = {s: [f.name for f in formats._by_syntax(s)] for s in ("xml", "json", "text", "yaml")}
    assert by == {"xml": ["opencv-xml"], "json": ["basalt", "woodscape"], "text": ["kitti", "colmap"],
                  "yaml": ["native", "kalibr", "ros", "camodocal", "orbslam", "opencv-yaml"]}
    assert sum(map(len, by.values())) == len(reg)
    assert not hasattr(formats, "format_names")
