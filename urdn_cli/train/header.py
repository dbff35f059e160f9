"""What ``urdn train`` prints before its first step: the run's header and its warnings.

``header(cfg, trainer, run_dir, resume)`` -> (lines, warnings), each a plain string:

- ``preset``: the preset's name;
- ``size``: the training size and where it came from (``size_source``): the preset (``data.size =
  auto``: the preset's size for the camera's aspect), the workspace's ``urdn.toml``, a ``--config``
  file, ``--set`` or the command line;
- ``device``: the device and torch's CPU threads, with the loader's worker processes;
- ``run``: the run folder, new or resumed;
- ``ray table``: each distinct calibration's table: path, and whether it is given (``data.lut``),
  the user's own (``luts/<camera>_<W>x<H>.h5``), reused, or baked now;
- ``data``: root, layout, training and validation samples, calibrations, and the scale: odometry,
  or none (scale-ambiguous: depths up to an unknown scale, evaluate with ``--median-scaling``);
- ``tensorboard``: on (``RUN/tb``) or off (the extra is not installed).

Warnings: a workspace (``urdn.toml``) value over one the preset sets (``data.size`` always counts:
the preset picks the size), a training size whose aspect is more than 10 % off the camera's, and
``data.camera`` naming another camera than the data's frames are.
Where each value came from is ``config.sources(cfg)`` (recorded by ``config.apply``).
"""

from __future__ import annotations

from pathlib import Path

from .config import auto_size, sources


def _label(where: str, ws_path: str | None) -> str:
    """A human name for a config layer (``config.apply``'s ``where``)."""
    if where.startswith("preset "):
        return where
    if where in ("--set", "command line"):
        return where
    if ws_path and where == ws_path:
        return f"workspace {where}"
    return f"--config {where}"


def size_source(cfg, native: tuple[int, int] | None, ws_path: str | None = None) -> str:
    """Where ``data.size`` came from, as printed: ``auto: preset tiny's size for a 1392x512 camera`` or
    ``--set`` / ``workspace PATH`` / ``--config PATH`` / ``command line``."""
    hist = sources(cfg).get("data.size", [])
    if not hist or hist[-1][1] == "auto":
        cam = f" for a {native[0]}x{native[1]} camera" if native else ""
        return f"auto: preset {cfg.run.preset}'s size{cam}"
    return _label(hist[-1][0], ws_path)


def override_warnings(cfg, ws_path: str | None, native: tuple[int, int] | None) -> list[str]:
    """A line per key whose workspace value replaced the preset's (``data.size``: any workspace size
    replaces the one the preset would pick)."""
    if not ws_path:
        return []
    out = []
    for key, hist in sources(cfg).items():
        wheres = [w for w, _ in hist]
        if ws_path not in wheres:
            continue
        value = [v for w, v in hist if w == ws_path][-1]
        final_from_ws = hist[-1][0] == ws_path
        preset_vals = [v for w, v in hist if w.startswith("preset ")]
        if key == "data.size" and final_from_ws and value != "auto":
            pick = f" ({'x'.join(map(str, auto_size(cfg.run.preset, *native)))} for this camera)" if native else ""
            out.append(f"{ws_path} sets data.size = {value}, not preset {cfg.run.preset}'s size{pick}; "
                       "--set data.size=auto gives the preset's")
        elif preset_vals and final_from_ws and preset_vals[-1] != value:
            out.append(f"{ws_path} sets {key} = {value!r} over preset {cfg.run.preset}'s {preset_vals[-1]!r}")
    return out


def aspect_warning(size: tuple[int, int], native: tuple[int, int] | None) -> str | None:
    """The training size's aspect (W/H) differs from the camera's by more than 10 %: the lens is then
    stretched (``224x608`` for a 1392x512 camera: height first?); None otherwise."""
    if not native:
        return None
    a, b = size[0] / size[1], native[0] / native[1]
    if abs(a / b - 1) <= 0.10:
        return None
    hint = " (width first: WxH)" if abs(size[1] / size[0] / b - 1) <= 0.10 else ""
    return (f"the training size {size[0]}x{size[1]} has aspect {a:.2f}, the camera {native[0]}x{native[1]} "
            f"{b:.2f}{hint}: the lens is stretched by {a / b:.2f}")


def aspect_warnings(size: tuple[int, int], native: tuple[int, int] | None,
                    others: list[tuple[int, int]]) -> list[str]:
    """``aspect_warning`` of the first camera (``native``), then of each other camera of the run (a lens
    zoo's, a split's: ``others``, (W, H) each), all scaled to the one training ``size``: one line per
    aspect ratio not already said (within 1 %)."""
    out, said = [], []
    for cam in ([native] if native else []) + list(dict.fromkeys(others)):
        a = cam[0] / cam[1]
        w = aspect_warning(size, cam)
        if any(abs(a / b - 1) <= 0.01 for b in said):
            continue
        said.append(a)
        if w:
            out.append(w)
    return out


def camera_warning(cfg, data_camera_ids: list[str]) -> str | None:
    """``data.camera`` names another camera than the one the data's frames are (KITTI ``image_02``
    frames calibrated as camera 03); None when they agree or either is unknown."""
    want = str(cfg.data.camera or "").strip()
    ids = sorted({str(c) for c in data_camera_ids if c})
    if not want or not ids:
        return None

    def norm(c: str) -> str:
        return c.zfill(2) if c.isdigit() else c

    if all(norm(want) == norm(c) for c in ids):
        return None
    return (f"data.camera = {want} but the training frames are camera {', '.join(ids)}: they are warped with "
            f"camera {want}'s calibration (pass --camera {ids[0]}, or leave it out)")


def table_lines(cfg, cameras: list, size: tuple[int, int], scales: int) -> list[str]:
    """Per distinct training calibration: its ray table's path and state (module docstring)."""
    from ..lut.cache import auto_path, default_path

    out, seen = [], set()
    folder = Path(cfg.data.luts)
    for cam in cameras:
        sha = cam.geometry_sha256()
        if sha in seen:
            continue
        seen.add(sha)
        if cfg.data.lut:
            out.append(f"{cfg.data.lut} (given: data.lut)")
            continue
        mine = default_path(cam, size, folder)
        if mine.exists():
            out.append(f"{mine} (yours, reused)")
            continue
        p = auto_path(cam, size, scales, folder)
        out.append(f"{p} ({'reused' if p.exists() else 'baked now'})")
    return out


def _base(ds):
    return getattr(ds, "base", ds)


def header(cfg, trainer, run_dir: Path, resume: bool, ws_path: str | None = None,
           data_camera_ids: list[str] | None = None) -> tuple[list[str], list[str]]:
    """(lines, warnings) of ``urdn train``'s header (module docstring); ``trainer`` is the constructed
    ``Trainer`` (its device, size, loss resolution and datasets)."""
    import torch

    from .logging import tensorboard_available

    td = trainer.data
    train, val = _base(td.train), (_base(td.val) if td.val is not None else None)
    native = next(iter(getattr(train, "native", {}).values()), None)
    if cfg.data.calib:
        from .training_data import native_camera

        cam = native_camera(cfg)
        native = (cam.width, cam.height)
    W, H = trainer.size
    scales = cfg.loss.num_scales if trainer.loss_resolution == "native" else 1
    n_val = len(val) if val is not None else 0
    odometry = ("odometry: metric scale" if td.has_odometry else
                "no odometry: scale-ambiguous (depths up to an unknown scale; evaluate with --median-scaling)")
    workers = "in-process loading" if cfg.data.workers == 0 else (
        "loader workers from the core count" if cfg.data.workers < 0 else f"{cfg.data.workers} loader workers")
    state = "resumed" if resume else "new"
    lines = [
        f"preset       {cfg.run.preset}",
        f"size         {W}x{H} ({size_source(cfg, native, ws_path)})",
        f"device       {trainer.device}, {torch.get_num_threads()} threads, {workers}",
        f"run          {run_dir} ({state})",
        *[f"ray table    {t}" for t in table_lines(cfg, td.cameras, (W, H), scales)],
        f"data         {td.root or cfg.data.root} ({getattr(train, 'layout', '?')} layout): {len(train)} training "
        "samples, "
        f"{n_val} validation, {len(td.cameras)} calibration(s)",
        f"scale        {odometry}",
        "tensorboard  " + (f"on ({Path(run_dir) / 'tb'})" if tensorboard_available()
                           else "off (pip install 'urdn[tensorboard]')"),
    ]
    warnings = override_warnings(cfg, ws_path, native)
    warnings += aspect_warnings((W, H), native, list(getattr(train, "native", {}).values()))
    cw = camera_warning(cfg, data_camera_ids or [])
    if cw:
        warnings.append(cw)
    return lines, warnings


def data_camera_ids(root: Path, dataset, n: int = 1) -> list[str]:
    """The camera id (``FramePaths.camera_id``) of the dataset's first ``n`` samples' frames."""
    from ..data.layouts import get_layout

    ds = _base(dataset)
    lay = get_layout(ds.layout)
    return [lay.frame_paths(Path(root), s.line, raw=ds.raw).camera_id for s in ds.samples[:n]]
