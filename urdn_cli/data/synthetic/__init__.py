"""Synthetic driving data for ``urdn synth``.

It holds a procedural street world, ray-cast rendering of any lens model, a simulated 64-beam LiDAR,
an analytic ego trajectory, and writers for the KITTI raw and WoodScape layouts. ``writer.py`` says
what is written where.

Modules:

- ``presets``: real KITTI and WoodScape calibration numbers and mounts;
- ``world``: primitives;
- ``raycast``: tile-culled ray casting;
- ``texture``: procedural albedo, Lambertian shading;
- ``render``: camera frames and dense ground truth;
- ``lidar``, ``trajectory`` and ``writer``.
"""
