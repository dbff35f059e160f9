"""urdn — UnRectDepthNet: self-supervised, scale-aware monocular depth on raw distorted images.

The public API lives in the subpackages: ``urdn_cli.cameras`` (Camera, create, MODELS),
``urdn_cli.calib`` (read/write/convert calibrations), ``urdn_cli.lut`` (ray lookup tables).
"""

__version__ = "0.2.0"
