"""Synthetic driving data for ``urdn synth``: a procedural street world, ray-cast rendering of any lens
model, a simulated 64-beam LiDAR, an analytic ego trajectory, and writers for the KITTI raw and WoodScape
layouts (see ``writer.py`` for what is written where).

Modules: ``presets`` (real KITTI / WoodScape calibration numbers and mounts), ``world`` (primitives),
``raycast`` (tile-culled ray casting), ``texture`` (procedural albedo, Lambertian shading), ``render``
(camera frames + dense ground truth), ``lidar``, ``trajectory``, ``writer``.
"""
