"""The ego vehicle's trajectory. It is analytic, so poses, velocities and accelerations agree exactly.

The vehicle drives along the street, +x, in its lane, weaving gently: ``y(x) = y_lane + A·sin(k·x + ψ0)``.
Its speed changes: ``ẋ(t) = v0 + a·sin(ω·t + φ)``. Speed ``v = ẋ·√(1 + y′²)`` stays within 3–15 m/s.
Heading is ``yaw = atan(y′)``: 0 is east, world +x, counter-clockwise, as in OXTS. The yaw rate is
``ẋ·y″ / (1 + y′²)``. The vehicle frame is ISO 8855 on the road surface: x forward, y left, z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    v0: float
    a: float
    omega: float
    phi: float
    amp: float
    k: float
    psi0: float
    y_lane: float = -1.75
    x0: float = 0.0

    def x(self, t):
        t = np.asarray(t, dtype=np.float64)
        return self.x0 + self.v0 * t - self.a / self.omega * (np.cos(self.omega * t + self.phi) - np.cos(self.phi))

    def state(self, t) -> dict[str, np.ndarray]:
        """At times ``t`` ``(N,)`` seconds: ``position`` ``(N, 3)``, and ``yaw``, ``speed``, ``yaw_rate``,
        ``accel_forward`` and ``accel_left``, each ``(N,)``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        x = self.x(t)
        xd = self.v0 + self.a * np.sin(self.omega * t + self.phi)
        xdd = self.a * self.omega * np.cos(self.omega * t + self.phi)
        ph = self.k * x + self.psi0
        y = self.y_lane + self.amp * np.sin(ph)
        yp = self.amp * self.k * np.cos(ph)
        ypp = -self.amp * self.k ** 2 * np.sin(ph)
        g = np.sqrt(1 + yp ** 2)
        speed = xd * g
        yaw_rate = xd * ypp / (1 + yp ** 2)
        accel = xdd * g + xd * xd * yp * ypp / g
        return {
            "position": np.stack([x, y, np.zeros_like(x)], -1),
            "yaw": np.arctan(yp), "speed": speed, "yaw_rate": yaw_rate,
            "accel_forward": accel, "accel_left": speed * yaw_rate,
        }

    def T_world_from_vehicle(self, t: float) -> np.ndarray:
        """4×4 pose of the vehicle frame at time ``t``."""
        s = self.state([t])
        c, si = np.cos(s["yaw"][0]), np.sin(s["yaw"][0])
        T = np.eye(4)
        T[:3, :3] = [[c, -si, 0], [si, c, 0], [0, 0, 1]]
        T[:3, 3] = s["position"][0]
        return T


def make(seed: int) -> Trajectory:
    """A random trajectory, deterministic for ``seed``: mean speed 5–11 m/s, with changes of ±1–3 m/s."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 4242]))
    v0 = float(rng.uniform(5.0, 11.0))
    a = float(rng.uniform(1.0, min(3.0, v0 - 3.5, 14.5 - v0)))
    return Trajectory(
        v0=v0, a=a, omega=2 * np.pi / float(rng.uniform(6, 16)), phi=float(rng.uniform(0, 2 * np.pi)),
        amp=float(rng.uniform(0.2, 0.5)), k=2 * np.pi / float(rng.uniform(60, 120)),
        psi0=float(rng.uniform(0, 2 * np.pi)),
    )
