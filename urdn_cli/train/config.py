"""Typed, validated training configuration (TOML), with the ``tiny`` and ``paper`` presets.

Layered, later wins: built-in defaults (the paper's settings) → preset → ``urdn.toml`` ``[train]`` →
``--config FILE`` → ``--set section.key=value`` → explicit command-line flags. Every key is typed;
an unknown key or a bad value raises ``ConfigError`` (a UserError: exit 2) naming it. The resolved
config is written to the run folder as ``config.toml`` with a ``[resolved]`` table (size, output,
camera, scale_ambiguous, world size) that ``load`` accepts back and ignores.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..errors import UserError, did_you_mean
from ..inputs import read_text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(UserError):
    """A bad training configuration: names the key (and file) and the problem."""


@dataclass
class DataConfig:
    root: str = ""  # dataset root (default: urdn.toml [workspace].data)
    calib: str = ""  # calibration file overriding the dataset's own camera
    camera: str = ""  # camera id inside the calibration file
    split: str = "auto"  # auto: eigen_zhou (Monodepth2's) where the dataset has it, else eigen (train/training_data.py)
    size: str = "auto"  # "WxH", or "auto": the preset's size for the camera's aspect
    raw: bool = True  # raw distorted images (False: the rectified pinhole images, for comparison)
    augment: bool = True
    min_speed: float = 0.5
    luts: str = "luts"
    #: a table baked by `urdn lut bake` to train on (it must fit the training camera and size); "": the
    #: user's table at luts/<camera name>_<W>x<H>.h5 when there is one, else training's own (lut/cache.py)
    lut: str = ""
    cache: bool = False  # keep decoded samples in memory (only when augment is off: items are then fixed)
    crop: str = "default"  # WoodScape car-body crops: default (OmniDet's, 1280x966 images), none, or boxes
    workers: int = -1  # DataLoader worker processes; -1: from the core count (train/loader.py); 0: in-process


@dataclass
class ModelConfig:
    encoder_layers: int = 18
    #: depth encoder start: "" (from scratch), "imagenet" (torchvision's file in the torch hub cache) or a
    #: torchvision-format ResNet file (.pth/.pt, or timm's .safetensors)
    pretrained: str = ""
    #: pose encoder (a ResNet-18) start, as pretrained; "auto" follows model.pretrained
    pose_pretrained: str = "auto"
    output: str = "auto"  # auto | depth | distance (auto: distance for fisheye models)
    min_depth: float = 0.1
    max_depth: float = 100.0
    #: metres every output starts near (the depth head's bias; nets/depth_net.py): scale-aware poses move
    #: metres from step one, so the start must be in front of the camera; must lie in [min_depth, max_depth]
    init_depth: float = 10.0
    #: camera input of the depth and pose networks: "none" (camera-blind) or "rays" (per-pixel camera maps
    #: from the run's ray table at the input and every output scale, CamConvs-style; nets/camera_maps.py)
    camera_input: str = "none"


@dataclass
class LossConfig:
    ssim_weight: float = 0.85
    smoothness: float = 0.001
    consistency: float = 0.001
    percentile: float = 95.0
    num_scales: int = 4
    #: "full": every scale's output upsampled and scored at the input size (Monodepth2, the paper);
    #: "native": each scale scored at its own size with that scale's rays (Monodepth's way: a wider
    #: basin for large displacements, e.g. a fisheye's near field); "auto": native for the wide-angle
    #: (fisheye) models, full otherwise (docs/fisheye_basin.md, docs/results.md)
    resolution: str = "auto"


@dataclass
class AblationConfig:
    backward_sequence: bool = True
    super_resolution: bool = True
    cross_sequence: bool = True
    automask: bool = True
    clipping: bool = True


@dataclass
class OptimConfig:
    lr: float = 4e-4  # one-cycle peak
    batch_size: int = 20
    epochs: int = 20
    max_steps: int = 0  # 0: epochs × steps per epoch
    weight_decay: float = 0.0
    lookahead_k: int = 6  # the reference Ranger's (train/optim.py)
    lookahead_alpha: float = 0.5
    beta1: float = 0.95  # RAdam's first-moment decay (β₂ = 0.999)
    eps: float = 1e-5  # added to √v
    grad_centralization: bool = True
    pct_start: float = 0.3
    div_factor: float = 25.0
    final_div_factor: float = 1e3
    grad_clip: float = 0.0  # 0: off


@dataclass
class RunConfig:
    preset: str = "paper"
    seed: int = 0
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    log_every: int = 10
    sample_every: int = 200
    checkpoint_every: int = 100  # steps between last.pt writes (and every epoch end)
    keep_epochs: int = 0  # per-epoch weight checkpoints kept (newest first); 0 keeps all
    validate: bool = True
    val_every_steps: int = 0  # 0: validate after every epoch; N: at an epoch end once N steps have passed
    val_max_images: int = 200
    amp: bool = True  # bf16 autocast, CUDA only
    channels_last: bool = True  # CUDA only


@dataclass
class TrainConfig:
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    ablation: AblationConfig = field(default_factory=AblationConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_toml(self, resolved: dict | None = None) -> str:
        import tomli_w

        d = self.to_dict()
        if resolved:
            d["resolved"] = resolved
        return tomli_w.dumps(d)


SECTIONS = {f.name: f.type for f in fields(TrainConfig)}

PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # the paper: batch 20, 20 epochs, 608×224 KITTI raw / 512×256 WoodScape, ImageNet-initialised encoders
    "paper": {"run": {"preset": "paper"}, "model": {"pretrained": "imagenet"}},
    # learns in minutes on a laptop CPU: ResNet-18 at ~192×64, batch 4
    "tiny": {
        "run": {
            "preset": "tiny",
            "log_every": 5,
            "sample_every": 100,
            "checkpoint_every": 50,
            "val_max_images": 16,
            "keep_epochs": 1,
            "val_every_steps": 100,
        },
        "data": {"augment": False, "cache": True},
        "optim": {"batch_size": 4, "epochs": 40, "max_steps": 500, "lr": 4e-4, "pct_start": 0.2},
    },
}

CHOICES = {
    ("model", "encoder_layers"): (18, 34, 50),
    ("model", "output"): ("auto", "depth", "distance"),
    ("model", "camera_input"): ("none", "rays"),
    ("loss", "resolution"): ("auto", "full", "native"),
    ("run", "preset"): tuple(PRESETS),
}
POSITIVE = {
    ("optim", "lr"),
    ("optim", "batch_size"),
    ("optim", "epochs"),
    ("optim", "lookahead_k"),
    ("model", "min_depth"),
    ("model", "max_depth"),
    ("model", "init_depth"),
    ("loss", "num_scales"),
    ("run", "log_every"),
    ("run", "sample_every"),
    ("run", "checkpoint_every"),
    ("run", "val_max_images"),
    ("optim", "div_factor"),
    ("optim", "final_div_factor"),
    ("optim", "eps"),
}
NON_NEGATIVE = {
    ("optim", "max_steps"),
    ("optim", "weight_decay"),
    ("optim", "grad_clip"),
    ("loss", "smoothness"),
    ("loss", "consistency"),
    ("data", "min_speed"),
    ("run", "seed"),
    ("run", "keep_epochs"),
    ("run", "val_every_steps"),
}
UNIT = {("loss", "ssim_weight"), ("optim", "lookahead_alpha"), ("optim", "pct_start"), ("optim", "beta1")}
#: upper bounds of float keys: finite is not enough (optim.lr = 1e308 trains on NaN, model.max_depth = 1e308
#: overflows the depth conversion); each bound is far beyond any useful value
AT_MOST = {
    ("optim", "lr"): 10.0,
    ("optim", "weight_decay"): 10.0,
    ("optim", "div_factor"): 1e9,
    ("optim", "final_div_factor"): 1e12,
    ("optim", "grad_clip"): 1e9,
    ("optim", "eps"): 1.0,
    ("model", "min_depth"): 1e4,  # metres
    ("model", "max_depth"): 1e5,  # metres
    ("model", "init_depth"): 1e5,  # metres
    ("data", "min_speed"): 1e3,  # m/s
    ("loss", "smoothness"): 1e3,
    ("loss", "consistency"): 1e3,
}


def _field_types(section: str) -> dict[str, type]:
    cls = {
        "data": DataConfig,
        "model": ModelConfig,
        "loss": LossConfig,
        "ablation": AblationConfig,
        "optim": OptimConfig,
        "run": RunConfig,
    }[section]
    return {f.name: {"str": str, "int": int, "float": float, "bool": bool}[f.type] for f in fields(cls)}


def _coerce(section: str, key: str, value: Any, where: str) -> Any:
    types = _field_types(section)
    name = f"{section}.{key}"
    if key not in types:
        raise ConfigError(f"unknown key {name!r}{did_you_mean(key, types)} (known in [{section}]: {', '.join(types)})",
                          where or None)
    t = types[key]
    bad = ConfigError(f"{name} must be {t.__name__}, got {value!r}", where or None)
    if t is bool:
        if isinstance(value, str) and value.lower() in ("true", "false"):
            value = value.lower() == "true"
        if not isinstance(value, bool):
            raise bad
    elif t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
    elif t is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise bad
        value = float(value)
    elif t is str:
        if (section, key) == ("data", "size") and isinstance(value, int) and not isinstance(value, bool):
            raise ConfigError(f"data.size must be a quoted string \"WxH\" (e.g. \"192x64\"), got the number {value!r} "
                              "(TOML reads an unquoted 0x… as a hexadecimal number)", where or None)
        if not isinstance(value, str):
            raise bad
    sk = (section, key)
    if sk in CHOICES and value not in CHOICES[sk]:
        raise ConfigError(f"{name} must be one of {', '.join(map(str, CHOICES[sk]))}, got {value!r}"
                          f"{did_you_mean(value, CHOICES[sk])}", where or None)
    if sk in POSITIVE and not value > 0:
        raise ConfigError(f"{name} must be > 0, got {value!r}", where or None)
    if sk in NON_NEGATIVE and value < 0:
        raise ConfigError(f"{name} must be >= 0, got {value!r}", where or None)
    if sk in UNIT and not 0 <= value <= 1:
        raise ConfigError(f"{name} must be in [0, 1], got {value!r}", where or None)
    if sk in AT_MOST and value > AT_MOST[sk]:
        raise ConfigError(f"{name} must be at most {AT_MOST[sk]:g}, got {value!r}", where or None)
    if sk == ("loss", "percentile") and not 0 < value <= 100:
        raise ConfigError(f"{name} must be in (0, 100], got {value!r}", where or None)
    if sk == ("run", "seed") and value >= 2**32:  # torch and numpy take 0..2^32-1 (a larger one overflows)
        raise ConfigError(f"{name} must be 0..{2**32 - 1}, got {value!r}", where or None)
    if sk == ("data", "workers") and value < -1:
        raise ConfigError(f"{name} must be >= 0, or -1 for one per core, got {value!r}", where or None)
    if sk == ("loss", "num_scales") and value > 4:
        raise ConfigError(f"{name} must be 1..4, got {value!r}", where or None)
    if sk == ("data", "size") and value != "auto":
        parse_size(value, where)
    if sk == ("run", "device") and not (value in ("auto", "cpu", "cuda") or value.startswith("cuda:")):
        raise ConfigError(f"{name} must be auto, cpu, cuda or cuda:N, got {value!r}", where or None)
    return value


def parse_size(text: str, where: str = "") -> tuple[int, int]:
    """``"192x64"`` -> (192, 64) (``limits.parse_size``, then multiples of 32); ConfigError naming
    data.size otherwise."""
    from ..limits import parse_size as parse

    size = parse(text, "data.size", where or None, ConfigError, " or auto")
    if size[0] < 32 or size[1] < 32 or size[0] % 32 or size[1] % 32:
        raise ConfigError(f"data.size must be multiples of 32 of at least 32x32, got {text!r}", where or None)
    return size


def schedule_problem(total_steps: int, pct_start: float) -> str | None:
    """Why the one-cycle schedule cannot run ``total_steps`` with ``pct_start`` (None when it can).

    torch's OneCycleLR (at least 2 steps) divides by ``pct_start·T − 1`` (the warm-up's last step)
    and by ``T·(1 − pct_start)`` (the annealing's length): either being zero is refused here."""
    t = max(int(total_steps), 2)
    warm = float(pct_start * t) - 1
    if warm == 0 or pct_start >= 1:
        return (f"optim.pct_start = {pct_start:g} of {total_steps} step(s) leaves "
                + ("no annealing phase" if pct_start >= 1 else "a warm-up of exactly one step")
                + "; change optim.pct_start (e.g. 0.3) or optim.max_steps")
    return None


def apply(cfg: TrainConfig, updates: dict, where: str = "") -> TrainConfig:
    """Merge a nested mapping ``{section: {key: value}}`` into ``cfg`` (validated, in place)."""
    if not isinstance(updates, dict):
        raise ConfigError("a training config must be a table of sections", where or None)
    for section, table in updates.items():
        if section == "resolved":
            continue
        if section not in SECTIONS:
            raise ConfigError(f"unknown section [{section}]{did_you_mean(section, SECTIONS)} (known: "
                              f"{', '.join(SECTIONS)})", where or None)
        if not isinstance(table, dict):
            raise ConfigError(f"[{section}] must be a table", where or None)
        target = getattr(cfg, section)
        for key, value in table.items():
            setattr(target, key, _coerce(section, key, value, where))
            cfg.__dict__.setdefault("_sources", {}).setdefault(f"{section}.{key}", []).append(
                (where, getattr(target, key)))
    return cfg


def sources(cfg: TrainConfig) -> dict[str, list[tuple[str, Any]]]:
    """``"section.key"`` -> [(where, value)] of every layer that set it, in order (``apply``'s ``where``:
    ``preset NAME``, the workspace's or config file's path, ``--set``, ``command line``); a key absent
    has its built-in default."""
    return getattr(cfg, "_sources", {})


def parse_set(item: str) -> dict:
    """``"optim.lr=1e-4"`` (or a bare unique key ``"lr=1e-4"``) -> ``{"optim": {"lr": 0.0001}}``.

    The value is read as a TOML literal (numbers, true/false, quoted strings); anything else is a string."""
    if "=" not in item:
        raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    if "." in key:
        section, name = key.split(".", 1)
        if section not in SECTIONS:
            raise ConfigError(f"--set: unknown section {section!r} in {key!r}{did_you_mean(section, SECTIONS)} "
                              f"(known: {', '.join(SECTIONS)})")
    else:
        owners = [s for s in SECTIONS if key in _field_types(s)]
        if len(owners) != 1:
            what = "unknown key" if not owners else "ambiguous key (use section.key)"
            hint = did_you_mean(key, [k for s in SECTIONS for k in _field_types(s)]) if not owners else ""
            raise ConfigError(f"--set: {what} {key!r}{hint}")
        section, name = owners[0], key
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    except ValueError as e:  # an integer of more than 4300 digits (Python's int-string limit)
        from ..numeric import int_limit

        if int_limit(e) is None:
            raise
        raise ConfigError(f"--set {key}: the value {int_limit(e)}") from None
    if not isinstance(value, str) and _field_types(section).get(name) is str:
        value = raw.strip()  # a string key takes the text as given: data.size=0x0 is not TOML's hexadecimal 0
    return {section: {name: value}}


def preset(name: str) -> TrainConfig:
    """A fresh config with the named preset applied."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}{did_you_mean(name, PRESETS)} (known: {', '.join(PRESETS)})")
    return apply(TrainConfig(), PRESETS[name], f"preset {name}")


def load_file(path: str | Path) -> dict:
    """Parse a TOML config file -> nested mapping; ConfigError naming the file when it does not parse."""
    path = Path(path)
    try:
        return tomllib.loads(read_text(path, "config file"))
    except FileNotFoundError:
        raise ConfigError("config file not found", path) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"cannot parse config: {e}".replace("\n", " "), path) from None
    except ValueError as e:  # an integer of more than 4300 digits (Python's int-string limit)
        from ..numeric import int_limit

        if int_limit(e) is None:
            raise
        raise ConfigError(f"cannot parse config: {int_limit(e)}", path) from None


def build(
    preset_name: str | None = None,
    workspace: dict | None = None,
    config_file: str | Path | None = None,
    sets: list[str] | tuple[str, ...] = (),
    overrides: dict | None = None,
) -> TrainConfig:
    """Resolve the layers (see module docstring) into one validated TrainConfig."""
    file_d = load_file(config_file) if config_file else {}
    name = preset_name or (file_d.get("run", {}) or {}).get("preset") or "paper"
    if not isinstance(name, str) or name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}{did_you_mean(name, PRESETS)} (known: {', '.join(PRESETS)})",
                          config_file)
    cfg = preset(name)
    ws = workspace or {}
    wsd = ws.get("workspace", {}) or {}
    if ws.get("_path"):  # the tables folder `urdn lut bake` writes to: [workspace].luts, else luts/ beside urdn.toml
        apply(cfg, {"data": {"luts": str(wsd.get("luts") or Path(ws["_path"]).parent / "luts")}}, str(ws["_path"]))
    if ws.get("train"):
        apply(cfg, _flat_or_nested(ws["train"]), str(ws.get("_path", "urdn.toml")))
    for key, section in (("data", "data"), ("calib", "data"), ("camera", "data"), ("size", "data")):
        if wsd.get(key) not in (None, ""):
            target = "root" if key == "data" else key
            apply(cfg, {section: {target: str(wsd[key])}}, str(ws.get("_path", "urdn.toml")))
    if file_d:
        apply(cfg, file_d, str(config_file))
    for item in sets:
        apply(cfg, parse_set(item), "--set")
    if overrides:
        apply(cfg, overrides, "command line")
    if preset_name:
        cfg.run.preset = preset_name
    if cfg.model.min_depth >= cfg.model.max_depth:
        raise ConfigError(
            f"model.min_depth ({cfg.model.min_depth}) must be below model.max_depth ({cfg.model.max_depth})"
        )
    if not cfg.model.min_depth < cfg.model.init_depth < cfg.model.max_depth:
        raise ConfigError(f"model.init_depth ({cfg.model.init_depth}) must lie between model.min_depth "
                          f"({cfg.model.min_depth}) and model.max_depth ({cfg.model.max_depth})")
    if cfg.optim.max_steps:  # the options checked together (the trainer checks the run's real length again)
        problem = schedule_problem(cfg.optim.max_steps, cfg.optim.pct_start)
        if problem is not None:
            raise ConfigError(problem)
    return cfg


def _flat_or_nested(d: dict) -> dict:
    """urdn.toml ``[train]`` may hold sections (``[train.optim]``) or bare unique keys."""
    out: dict = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.setdefault(k, {}).update(v)
        else:
            for s, t in parse_set(f"{k}={_toml_literal(v)}").items():
                out.setdefault(s, {}).update(t)
    return out


def _toml_literal(v: Any) -> str:
    import tomli_w

    return tomli_w.dumps({"v": v})[4:].strip()


def auto_size(preset_name: str, width: int, height: int) -> tuple[int, int]:
    """The training size for a camera of ``width×height`` when data.size is "auto".

    paper: 608×224 for wide (KITTI-like, aspect > 2) images, else 512×256 (WoodScape).
    tiny: the camera's aspect at about 192×64 = 12288 pixels, rounded to multiples of 32."""
    aspect = width / height
    if preset_name == "paper":
        return (608, 224) if aspect > 2 else (512, 256)
    area = 192 * 64
    w = max(32, int(round(math.sqrt(area * aspect) / 32)) * 32)
    h = max(32, int(round(math.sqrt(area / aspect) / 32)) * 32)
    return w, h
