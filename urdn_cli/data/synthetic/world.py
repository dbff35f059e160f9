"""The procedural street world: a straight road along world x, pavements, façades, cars, poles, clutter.

World frame: x east, along the street; y north, left of a car driving +x; z up. The road surface is
the plane z = 0. The road centre line is y = 0. Everything is an analytic primitive:

- the ground plane z = 0: road, parking strips and yards, told apart by y;
- axis-aligned boxes ``[lo, hi]``: pavement segments, building blocks, parked cars and clutter. With
  ``dynamic`` the moving cars are boxes too: a moving box is ``[lo, hi] + velocity·t``;
- vertical cylinders, i.e. poles: a centre ``(x, y)``, a radius, and z from 0 to a height.

Every primitive carries a material from ``MATERIALS``, a base colour and a texture seed. Textures are
functions of primitive-local coordinates. So they stay fixed to the surface, and move with a moving
car. Generation is deterministic for a seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MATERIALS = {"sky": 0, "ground": 1, "pavement": 2, "facade": 3, "car": 4, "pole": 5, "clutter": 6}

ROAD_HALF_WIDTH = 5.5  # two 3.5 m lanes (|y| < 3.5) and a 2 m parking strip each side
LANE_HALF = 3.5
CURB_HEIGHT = 0.15
PAVEMENT_SEGMENT = 20.0


@dataclass
class World:
    """Primitive tables, numpy float64.

    Boxes: ``lo`` and ``hi`` ``(B, 3)``, ``box_velocity`` ``(B, 3)``. Cylinders: ``cyl_centre`` ``(C, 2)``,
    ``cyl_radius`` ``(C,)``, ``cyl_height`` ``(C,)``. Per primitive: ``*_material`` int, ``*_colour``
    ``(·, 3)`` in ``[0, 1]``, ``*_seed`` int.
    """

    box_lo: np.ndarray
    box_hi: np.ndarray
    box_velocity: np.ndarray
    box_material: np.ndarray
    box_colour: np.ndarray
    box_seed: np.ndarray
    cyl_centre: np.ndarray
    cyl_radius: np.ndarray
    cyl_height: np.ndarray
    cyl_material: np.ndarray
    cyl_colour: np.ndarray
    cyl_seed: np.ndarray
    pavement_outer: tuple[float, float] = (9.0, -9.0)  # (left y, right y) outer pavement edges
    seed: int = 0
    extent: tuple[float, float] = (-100.0, 400.0)
    meta: dict = field(default_factory=dict)

    def boxes_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Box corners at time ``t`` seconds: lo ``(B, 3)`` and hi ``(B, 3)``."""
        shift = self.box_velocity * float(t)
        return self.box_lo + shift, self.box_hi + shift


def _colour(rng: np.random.Generator, base, spread: float) -> list[float]:
    c = np.asarray(base, dtype=np.float64) * (1 + spread * rng.uniform(-1, 1, 3))
    return np.clip(c, 0.02, 0.98).tolist()


def generate(seed: int, x_min: float, x_max: float, dynamic: bool = False,
             ego_start_x: float = 0.0, ego_lane_y: float = -1.75, cars: int = 1,
             lead_speed: float = 8.0) -> World:
    """A street world covering ``x_min <= x <= x_max`` metres, deterministic for ``seed``.

    The ego lane, centred at ``ego_lane_y``, is kept free of standing obstacles. With ``dynamic``, ``cars``
    cars move:

    - the first drives in the opposite lane towards the ego vehicle. It starts 45 m ahead of
      ``ego_start_x``, at 7 m/s;
    - the second drives ahead of the ego vehicle in its lane. It starts 25 m ahead, at ``lead_speed`` m/s.
      The writer passes the ego trajectory's mean speed. So it is a car that keeps its distance.
      Photometric self-supervision sees it as infinitely far, which is what auto-masking exists for;
    - the others drive in the opposite lane, 30–60 m apart behind the first, at 5–12 m/s.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919]))
    boxes: list[tuple] = []  # (lo, hi, velocity, material, colour, seed)
    cyls: list[tuple] = []  # (cx, cy, radius, height, material, colour, seed)

    def box(lo, hi, mat, colour, vel=(0.0, 0.0, 0.0)):
        boxes.append((list(lo), list(hi), list(vel), MATERIALS[mat], colour, int(rng.integers(1 << 30))))

    outer = {}
    for side in (1, -1):
        width = float(rng.uniform(2.5, 4.0))
        y_in, y_out = side * ROAD_HALF_WIDTH, side * (ROAD_HALF_WIDTH + width)
        outer[side] = y_out
        pav_colour = _colour(rng, [0.62, 0.6, 0.57], 0.08)
        x = x_min
        while x < x_max:  # pavements in segments, so each has a small bounding sphere
            x1 = min(x + PAVEMENT_SEGMENT, x_max)
            box([x, min(y_in, y_out), 0.0], [x1, max(y_in, y_out), CURB_HEIGHT], "pavement", pav_colour)
            x = x1
        # building blocks at varying set-backs with gaps
        x = x_min + float(rng.uniform(0, 10))
        while x < x_max:
            length = float(rng.uniform(8, 28))
            setback = float(rng.choice([0.0, 0.0, rng.uniform(0.5, 6.0)]))
            depth = float(rng.uniform(8, 14))
            height = float(rng.uniform(6, 22))
            y_front = y_out + side * setback
            y_back = y_front + side * depth
            hue = [[0.72, 0.55, 0.42], [0.8, 0.78, 0.7], [0.6, 0.62, 0.66], [0.75, 0.45, 0.35],
                   [0.85, 0.8, 0.6]][int(rng.integers(5))]
            box([x, min(y_front, y_back), 0.0], [x + length, max(y_front, y_back), height], "facade",
                _colour(rng, hue, 0.1))
            x += length + float(rng.choice([0.0, 0.0, rng.uniform(2, 12)]))
        # parked cars in the parking strip
        x = x_min + float(rng.uniform(0, 8))
        while x < x_max:
            if rng.uniform() < 0.6:
                length, width_c, height_c = rng.uniform(3.8, 4.8), rng.uniform(1.7, 1.9), rng.uniform(1.4, 1.7)
                yc = side * (ROAD_HALF_WIDTH - 1.0)
                box([x, yc - width_c / 2, 0.0], [x + length, yc + width_c / 2, height_c], "car",
                    _colour(rng, rng.uniform(0.1, 0.9, 3), 0.05))
                x += length + float(rng.uniform(0.8, 3))
            else:
                x += float(rng.uniform(5, 15))
        # poles near the curb
        x = x_min + float(rng.uniform(0, 10))
        while x < x_max:
            cyls.append((x, side * (ROAD_HALF_WIDTH + 0.5), float(rng.uniform(0.08, 0.16)),
                         float(rng.uniform(4, 8)), MATERIALS["pole"], _colour(rng, [0.45, 0.46, 0.48], 0.1),
                         int(rng.integers(1 << 30))))
            x += float(rng.uniform(12, 30))
        # clutter on the pavement: bins, boxes, bollards
        x = x_min + float(rng.uniform(0, 5))
        while x < x_max:
            sx, sy, sz = rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.0), rng.uniform(0.5, 1.3)
            yc = side * (ROAD_HALF_WIDTH + float(rng.uniform(1.0, width - 0.6)))
            box([x, yc - sy / 2, CURB_HEIGHT], [x + sx, yc + sy / 2, CURB_HEIGHT + sz], "clutter",
                _colour(rng, rng.uniform(0.15, 0.85, 3), 0.05))
            x += float(rng.uniform(4, 14))
    if dynamic and cars >= 1:
        x0 = ego_start_x + 45.0
        y0 = -ego_lane_y
        box([x0, y0 - 0.9, 0.0], [x0 + 4.5, y0 + 0.9, 1.5], "car", [0.8, 0.12, 0.1], vel=(-7.0, 0.0, 0.0))
    if dynamic and cars >= 2:  # drawn from their own stream: one or two cars leave the world as it was
        crng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919, 2]))
        x0 = ego_start_x + 25.0
        box([x0, ego_lane_y - 0.9, 0.0], [x0 + 4.5, ego_lane_y + 0.9, 1.5], "car",
            _colour(crng, [0.15, 0.3, 0.75], 0.1), vel=(float(lead_speed), 0.0, 0.0))
        x = ego_start_x + 45.0
        for _ in range(cars - 2):
            x += float(crng.uniform(30.0, 60.0))
            length = float(crng.uniform(3.9, 4.8))
            box([x, -ego_lane_y - 0.9, 0.0], [x + length, -ego_lane_y + 0.9, float(crng.uniform(1.4, 1.7))], "car",
                _colour(crng, crng.uniform(0.1, 0.9, 3), 0.05), vel=(-float(crng.uniform(5.0, 12.0)), 0.0, 0.0))

    def arr(rows, i, dtype=np.float64):
        return np.array([r[i] for r in rows], dtype=dtype)

    return World(
        box_lo=arr(boxes, 0).reshape(-1, 3), box_hi=arr(boxes, 1).reshape(-1, 3),
        box_velocity=arr(boxes, 2).reshape(-1, 3), box_material=arr(boxes, 3, np.int64),
        box_colour=arr(boxes, 4).reshape(-1, 3), box_seed=arr(boxes, 5, np.int64),
        cyl_centre=np.stack([arr(cyls, 0), arr(cyls, 1)], -1).reshape(-1, 2), cyl_radius=arr(cyls, 2),
        cyl_height=arr(cyls, 3), cyl_material=arr(cyls, 4, np.int64), cyl_colour=arr(cyls, 5).reshape(-1, 3),
        cyl_seed=arr(cyls, 6, np.int64), pavement_outer=(outer[1], outer[-1]), seed=int(seed),
        extent=(float(x_min), float(x_max)), meta={"dynamic": bool(dynamic)},
    )
