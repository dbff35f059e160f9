"""Ray lookup tables: the unit ray of every pixel centre at every training scale, stored in HDF5.

The paper's training needs the unprojection of every pixel at the training resolution. Some models
have no closed-form inverse: brown_conrady, kannala_brandt and polynomial. For them it is a per-pixel
solve, done once here and stored. Training must never run with a table that belongs to another camera
or size. So ``load`` compares geometry and raises ``LutMismatch`` naming what differs.

Public API, as in docs/design.md, File formats: LUT::

    bake(camera, size=(W, H), scales=4, crop=None) -> Lut
    save(lut, path) -> Path                                 # atomic (temporary name + rename)
    load(path, expect=None, size=None, crop=None) -> Lut    # LutMismatch (a ValueError) on mismatch
    Lut.camera, Lut.size, Lut.num_scales, Lut.rays(s), Lut.valid(s)
    default_path(camera, size) -> Path                      # luts/<camera.name>_<W>x<H>.h5 (the user's)
    auto_path(camera, size, scales) -> Path                 # luts/auto/<model>-<W>x<H>-s<N>-<sha12>.h5
    get_or_bake(camera, size, scales=4, folder="luts") -> Lut  # never overwrites the user's table
    check(path, calibration=None) -> CheckReport

``load(expect=...)`` always compares the *training camera*: the lens at the table's size, the
geometry the rays were solved for. A camera at the table's size is compared as it is. A camera at any
other size is taken to be the whole, uncropped image at another resolution. ``crop``, in native
pixels, is applied first when given. The camera is then brought to the table's size by the resize
rule of docs/design.md, Conventions.
"""

from .bake import bake, divisibility_problem, nearest_divisible_sizes, scale_sizes
from .cache import auto_path, default_path, get_or_bake
from .store import FORMAT, load, save
from .table import Lut, LutMismatch, ScaleInfo, compare_cameras, training_camera
from .verify import CheckReport, check

__all__ = [
    "FORMAT",
    "CheckReport",
    "Lut",
    "LutMismatch",
    "ScaleInfo",
    "auto_path",
    "bake",
    "check",
    "compare_cameras",
    "default_path",
    "divisibility_problem",
    "get_or_bake",
    "load",
    "nearest_divisible_sizes",
    "save",
    "scale_sizes",
    "training_camera",
]
