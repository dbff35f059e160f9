"""Kannala-Brandt (OpenCV fisheye, KB4): r = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸).

Parameters ``fx fy cx cy k1 k2 k3 k4``. θ comes from atan2, so rays past 90° work; the domain ends
where r(θ) stops growing (or at 180°). The inverse is safeguarded Newton on θ.
"""

from __future__ import annotations

from .model import RadialModel, Tensor


class KannalaBrandt(RadialModel):
    name = "kannala_brandt"
    params = ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4")
    aliases = ("opencv_fisheye", "kb4", "equidistant", "fisheye")
    iterative = True
    wide = True

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        t2 = theta * theta
        return theta * (1 + t2 * (p[4] + t2 * (p[5] + t2 * (p[6] + t2 * p[7]))))

    @classmethod
    def radius_derivative(cls, p: Tensor, theta: Tensor) -> Tensor:
        t2 = theta * theta
        return 1 + t2 * (3 * p[4] + t2 * (5 * p[5] + t2 * (7 * p[6] + t2 * 9 * p[7])))
