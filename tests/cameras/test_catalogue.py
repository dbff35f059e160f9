"""The lens catalogue is what the published files say: each lens read back from its file's verbatim text."""

from __future__ import annotations

import pytest

from urdn_cli.calib import read_camera
from urdn_cli.cameras.catalogue import LENSES, lens

from ..calib.fixtures import BASALT_DS, KITTI_CAM_TO_CAM, WOODSCAPE_FV, write


@pytest.mark.parametrize("name, file, text, kw", [
    ("kitti_02", "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM, {"camera": "02"}),
    ("kitti_rect_02", "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM, {"camera": "02", "rectified": True}),
    ("woodscape_fv", "00000_FV.json", WOODSCAPE_FV, {}),
    ("euroc_ds", "calibration.json", BASALT_DS, {"camera": "0"}),
])
def test_catalogue_lenses_are_the_published_files(tmp_path, name, file, text, kw):
    want = read_camera(write(tmp_path, file, text), **kw)
    got = lens(name)
    assert (got.model, got.width, got.height) == (want.model, want.width, want.height)
    assert got.params == pytest.approx(want.params, rel=1e-15, abs=1e-12)


def test_unknown_lens_names_the_known_ones():
    with pytest.raises(ValueError, match="known: " + ", ".join(LENSES)):
        lens("kitti_99")


def test_synthetic_presets_and_benchmarks_take_the_catalogues_numbers():
    from urdn_cli.cameras import catalogue
    from urdn_cli.data.synthetic import presets as P

    assert P.KITTI_CAM is catalogue.KITTI_CAM and P.WOODSCAPE_FV is catalogue.WOODSCAPE_FV
    assert P.kitti_rigs()[0].camera == lens("kitti_02") and P.woodscape_rig().camera == lens("woodscape_fv")


def test_the_kitti_writer_writes_the_published_file_from_the_catalogue():
    """calib.kitti's whole-file writers (what the synthetic KITTI layout writes) give KITTI's own text:
    every line of the published files (the fixtures, verbatim; cam_to_cam without camera 01) is
    written as is, and the velo_to_cam file exactly."""
    from urdn_cli.calib.kitti import write_cam_to_cam, write_velo_to_cam
    from urdn_cli.cameras import catalogue as C
    from urdn_cli.data.synthetic import presets as P

    from ..calib.fixtures import KITTI_VELO_TO_CAM

    text = write_cam_to_cam(C.KITTI_CAM, C.KITTI_CALIB_TIME, C.KITTI_CORNER_DIST)
    lines = text.splitlines()
    assert [ln for ln in KITTI_CAM_TO_CAM.splitlines() if ln not in lines] == []
    assert len(lines) == 2 + 4 * 8
    assert write_velo_to_cam(P.KITTI_VELO_R, P.KITTI_VELO_T, P.KITTI_VELO_CALIB_TIME) == KITTI_VELO_TO_CAM
