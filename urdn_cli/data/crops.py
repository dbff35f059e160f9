"""WoodScape car-body crops: one box per car and camera, carried into the camera as a principal-point shift.

Boxes are (left, top, right, bottom) in 1280×966 pixels, right and bottom exclusive (PIL's
``Image.crop`` convention, which OmniDet uses), so the kept window is ``[left, right) × [top, bottom)``.
For images of another size (urdn's synthetic renders) the box is scaled by the pixel-edge rule
``x' = x·W'/1280`` (and likewise for y) and rounded. Car1 is every id below ``CAR2_FIRST_ID``.

``data.crop`` in the training config: ``"default"`` (OmniDet's boxes below, for the release's 1280×966
images only: urdn's synthetic renders at other sizes have no car body), ``"none"``, or entries
``"[Car1.|Car2.]CAM=l,t,r,b"`` separated by spaces or ``;`` that replace the defaults they name
(without a car: both cars), e.g. ``"FV=0,0,1280,966 Car2.RV=285,187,1000,572"``; given boxes
apply at every image size (scaled).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..cameras import Camera
from ..errors import UserError

CAR2_FIRST_ID = 6054
REFERENCE_SIZE = (1280, 966)

#: OmniDet's car-body crops (left, top, right, bottom) per car and camera, 1280×966 pixels
DEFAULT_CROPS: dict[tuple[str, str], tuple[int, int, int, int]] = {
    ("Car1", "FV"): (114, 110, 1176, 610), ("Car1", "MVL"): (343, 5, 1088, 411),
    ("Car1", "MVR"): (185, 5, 915, 425), ("Car1", "RV"): (186, 203, 1105, 630),
    ("Car2", "FV"): (160, 272, 1030, 677), ("Car2", "MVL"): (327, 7, 1096, 410),
    ("Car2", "MVR"): (175, 4, 935, 404), ("Car2", "RV"): (285, 187, 1000, 572),
}

_ENTRY = re.compile(r"^(?:(Car[12])\.)?([A-Za-z]{2,3})=(\d+),(\d+),(\d+),(\d+)$")


def car_of(image_id: int) -> str:
    """``"Car1"`` for ids below 6054, else ``"Car2"``."""
    return "Car1" if int(image_id) < CAR2_FIRST_ID else "Car2"


@dataclass(frozen=True)
class Crops:
    """Boxes by (car, camera); ``any_size``: apply them to images of any size (scaled), not only 1280×966."""

    boxes: dict
    any_size: bool = False


def parse_crops(spec: str) -> Crops | None:
    """``data.crop`` -> Crops, or None for ``"none"``. UserError on a bad entry."""
    spec = (spec or "default").strip()
    if spec == "none":
        return None
    boxes = dict(DEFAULT_CROPS)
    if spec == "default":
        return Crops(boxes)
    for item in re.split(r"[;\s]+", spec):
        if not item or item == "default":
            continue
        m = _ENTRY.match(item)
        if not m:
            raise UserError(f"data.crop: expected '[Car1.|Car2.]CAM=left,top,right,bottom', got {item!r}")
        car, cam = m.group(1), m.group(2).upper()
        box = tuple(int(m.group(k)) for k in range(3, 7))
        for c in ((car,) if car else ("Car1", "Car2")):
            boxes[(c, cam)] = box
    return Crops(boxes, any_size=True)


def box_for(crops: Crops | None, image_id: int, camera: str, size: tuple[int, int]
            ) -> tuple[int, int, int, int] | None:
    """The crop (x0, y0, width, height) of ``camera`` on the car of ``image_id`` for an image of ``size``
    (W, H), or None without a box. ValueError when the box does not lie inside the image."""
    if crops is None or (car_of(image_id), camera) not in crops.boxes:
        return None
    if not crops.any_size and tuple(size) != REFERENCE_SIZE:
        return None
    left, top, right, bottom = crops.boxes[(car_of(image_id), camera)]
    sx, sy = size[0] / REFERENCE_SIZE[0], size[1] / REFERENCE_SIZE[1]
    x0, y0, x1, y1 = round(left * sx), round(top * sy), round(right * sx), round(bottom * sy)
    if not (0 <= x0 < x1 <= size[0] and 0 <= y0 < y1 <= size[1]):
        raise ValueError(f"crop box ({left}, {top}, {right}, {bottom}) of {car_of(image_id)} {camera} "
                         f"is not inside the {size[0]}x{size[1]} image")
    return x0, y0, x1 - x0, y1 - y0


def crop_camera(camera: Camera, box: tuple[int, int, int, int] | None) -> Camera:
    """The camera of the cropped window (principal point shifted by the box's corner)."""
    return camera if box is None else camera.cropped(*box)
