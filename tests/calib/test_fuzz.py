"""Property test: whatever bytes ``urdn calib show`` is given, it answers exit 0 with strict JSON or
exit 2 with one line on stderr, never a traceback (random bytes, random YAML, truncated copies of
every fixture layout)."""

from __future__ import annotations

import json

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from urdn_cli.cli.main import app

from . import ecosystem as E
from . import fixtures as F
from .test_formats import COLMAP_TXT, OPENCV_FISHEYE_YAML, OPENCV_KITTI_XML, OPENCV_KITTI_YAML

runner = CliRunner()
FIXTURES = {
    "kitti": F.KITTI_CAM_TO_CAM, "woodscape": F.WOODSCAPE_FV, "basalt": F.BASALT_DS, "kalibr": F.KALIBR_CAMCHAIN,
    "opencv_yaml": OPENCV_KITTI_YAML, "opencv_xml": OPENCV_KITTI_XML, "opencv_fisheye": OPENCV_FISHEYE_YAML,
    "colmap": COLMAP_TXT, "vins_mei": E.VINS_MEI, "vins_pinhole": E.VINS_PINHOLE, "vins_kb": E.VINS_KB,
    "orb_euroc": E.ORB_EUROC, "orb_tumvi": E.ORB_TUMVI, "openvins": E.OPENVINS_EUROC,
    "opencv_sample": E.OPENCV_SAMPLE_YML, "opencv_sample_xml": E.OPENCV_SAMPLE_XML, "ros": E.ROS_PLUMB_BOB,
    "ros_kb": E.ROS_EQUIDISTANT, "kalibr_omni": E.KALIBR_OMNI_RADTAN, "colmap_fisheye": E.COLMAP_FISHEYE.replace(
        "4 FULL_OPENCV", "# 4 FULL_OPENCV"),  # the rational fit takes a second: left to test_ecosystem
}
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
                derandomize=True)


def _show(tmp_path, data: bytes, name: str = "c.yaml", must_fail: bool = False, extra: tuple = (),
          as_json: bool = True) -> None:
    p = tmp_path / name
    p.write_bytes(data)
    r = runner.invoke(app, ["calib", "show", str(p), *extra, *(["--json"] if as_json else [])])
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    if r.exit_code == 0 and not must_fail:
        if as_json:
            d = json.loads(r.stdout, parse_constant=lambda c: (_ for _ in ()).throw(AssertionError(c)))
            assert d["model"] and d["params"]
        else:
            assert "model" in r.stdout
        return
    assert r.exit_code == 2, (r.exit_code, r.stderr, data[:200])
    assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1, r.stderr
    assert str(p) in r.stderr


@settings(max_examples=50, **SETTINGS)
@given(st.binary(min_size=0, max_size=600))
def test_random_bytes(tmp_path, data):
    _show(tmp_path, data, must_fail=True)


_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                  st.text(max_size=12))
_keys = st.sampled_from(["cam0", "camera_model", "intrinsics", "model_type", "Camera.type", "Camera.fx",
                         "camera_matrix", "data", "rows", "cols", "distortion_model", "model", "params", "format",
                         "image_width", "projection_parameters", "resolution", "x", "value0"]) | st.text(max_size=8)
_yaml_values = st.recursive(_leaf, lambda c: st.lists(c, max_size=4) | st.dictionaries(_keys, c, max_size=5),
                            max_leaves=25)


@settings(max_examples=50, **SETTINGS)
@given(_yaml_values, st.booleans())
def test_random_yaml(tmp_path, value, header):
    text = ("%YAML:1.0\n---\n" if header else "") + yaml.safe_dump(value, allow_unicode=True)
    _show(tmp_path, text.encode("utf-8"))


FORMAT_NAMES = ["native", "kitti", "woodscape", "opencv-yaml", "opencv-xml", "kalibr", "basalt", "colmap", "ros",
                "camodocal", "orbslam"]


@settings(max_examples=60, **SETTINGS)
@given(st.sampled_from(sorted(FIXTURES)), st.floats(0.0, 1.0), st.booleans())
def test_truncated_fixtures(tmp_path, name, frac, from_end):
    data = FIXTURES[name].encode()
    cut = int(len(data) * frac)
    piece = data[:cut] if not from_end else data[cut:]
    suffix = ".xml" if "xml" in name else ".txt" if name in ("kitti", "colmap", "colmap_fisheye") else ".yaml"
    _show(tmp_path, piece, "c" + suffix)


@settings(max_examples=40, **SETTINGS)
@given(st.sampled_from(sorted(FIXTURES)), st.sampled_from(FORMAT_NAMES), st.sampled_from([None, "0", "1", "2",
                                                                                         "cam1", "02", "[/x]"]),
       st.sampled_from([None, "752x480", "10x10"]), st.booleans())
def test_every_flag_on_every_fixture(tmp_path, name, fmt, camera, size, as_json):
    """Forced formats, camera ids and sizes, human or JSON output: exit 0 or one line with exit 2."""
    extra = ("--format", fmt) + (("--camera", camera) if camera else ()) + (("--size", size) if size else ())
    _show(tmp_path, FIXTURES[name].encode(), "c.txt", extra=extra, as_json=as_json)
