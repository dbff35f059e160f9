"""Kannala-Brandt, OpenCV's fisheye or KB4: ``r = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸)``.

Parameters ``fx fy cx cy k1 k2 k3 k4``. θ comes from atan2, so rays past 90° work. The domain ends
where r(θ) stops growing, or at 180°. The inverse is safeguarded Newton on θ.
"""

from __future__ import annotations

import numpy as np

from .model import RadialModel, Tensor, focal_radius, incidence, lstsq


class KannalaBrandt(RadialModel):
    name = "kannala_brandt"
    params = ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4")
    aliases = ("opencv_fisheye", "kb4", "equidistant", "fisheye", "pinhole_equi")  # Kalibr: pinhole-equi
    wide = True

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        """No distortion, and k1..k4 from a linear fit of the radial profile ``r(θ) − θ``."""
        th = incidence(rays)
        k = lstsq(np.stack([th**3, th**5, th**7, th**9], -1), focal_radius(uv, f, c) - th)
        return [[*f, *c, 0, 0, 0, 0], [*f, *c, *k]]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        t2 = theta * theta
        return theta * (1 + t2 * (p[4] + t2 * (p[5] + t2 * (p[6] + t2 * p[7]))))

    @classmethod
    def radius_derivative(cls, p: Tensor, theta: Tensor) -> Tensor:
        t2 = theta * theta
        return 1 + t2 * (3 * p[4] + t2 * (5 * p[5] + t2 * (7 * p[6] + t2 * 9 * p[7])))
