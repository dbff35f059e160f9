"""``evaluate.predict.prediction_crops``: which box ``urdn predict`` cuts a WoodScape release image to, by
its name's id (car) and camera, at the image's size; names that are no release id are left whole."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from urdn_cli.errors import UserError
from urdn_cli.evaluate.predict import checkpoint_crop, prediction_crops


@pytest.fixture
def images(tmp_path):
    paths = {}
    for name in ("06053_RV.png", "06054_RV.png", "00007_MVR_prev.png", "frame_0001.png"):
        p = tmp_path / name
        cv2.imwrite(str(p), np.zeros((966, 1280), np.uint8))
        paths[name] = p
    return paths


def test_omnidet_boxes_per_car_and_camera_at_1280x966(images):
    boxes = prediction_crops(list(images.values()), "default")
    # OmniDet's (left, top, right, bottom): Car1 RV 186,203,1105,630; Car2 (ids from 6054) RV 285,187,1000,572;
    # Car1 MVR 185,5,915,425 (a previous frame's name too); as (x0, y0, width, height)
    assert boxes == [(186, 203, 919, 427), (285, 187, 715, 385), (185, 5, 730, 420), None]
    assert prediction_crops(list(images.values()), "none") == [None] * 4


def test_default_boxes_only_at_the_release_size_and_bad_boxes_refused(tmp_path, images):
    small = tmp_path / "00001_FV.png"
    cv2.imwrite(str(small), np.zeros((120, 160), np.uint8))
    assert prediction_crops([small], "default") == [None]  # OmniDet's boxes are for 1280x966 only
    assert prediction_crops([small], "FV=160,120,1120,846") == [(20, 15, 120, 90)]  # given boxes scale
    with pytest.raises(UserError, match="not inside the 160x120 image") as e:
        prediction_crops([small], "FV=0,0,1400,966")
    assert str(small) in str(e.value)


def test_the_checkpoints_crop_spec():
    class P:
        checkpoint = type("C", (), {"config": {"data": {"crop": "none"}}})()

    assert checkpoint_crop(P()) == "none"
    P.checkpoint = type("C", (), {"config": {}})()
    assert checkpoint_crop(P()) == "default"
