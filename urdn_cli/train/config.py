"""Typed, validated training configuration (TOML), with the ``tiny`` and ``paper`` presets.

Each key is declared once, as a dataclass field made by ``key``: its default, help text, unit and
checks (choices, bounds, a key's own test) live in the field's metadata. Validation (``_coerce``),
``urdn train --help``'s key list and ``urdn train --show-config`` (``train/config_text.py``) read it.
Why not pydantic: the config is six plain dataclasses whose ``to_dict()`` names a run (experiment
run keys are made from it), every message is one line in the project's own words, and the few checks
fit in a dict; a pydantic model would change the types, the messages and the import cost of ``--help``.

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
from collections.abc import Callable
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


def key(default: Any, help: str, *, choices: tuple = (), gt: float | None = None, ge: float | None = None,
        interval: str = "", le: float | None = None, span: tuple[int, int] | None = None, unit: str = "",
        check: Callable[[Any, str], None] | None = None) -> Any:
    """A config key's dataclass field: its default, help text and checks, declared once (``fields(cls)[i].metadata``).

    ``choices``: the allowed values. ``gt``/``ge``: a lower bound (> or >=). ``interval``: both bounds
    at once, in interval notation (``"[0, 1]"``, ``"(0, 100]"``). ``le``: an upper bound. ``span``: an
    integer range ``(lo, hi)``, both included. ``unit``: the value's unit (``m``, ``m/s``, ``steps``).
    ``check(value, where)``: a key's own test, run on the value as given (before its type is checked);
    it raises ConfigError for the types it knows and lets the others through. ``_coerce`` runs the
    checks in this order, each with its own message."""
    meta = {"help": help, "choices": tuple(choices), "gt": gt, "ge": ge, "interval": interval, "le": le,
            "span": span, "unit": unit, "check": check}
    return field(default=default, metadata=meta)


def _check_size(value: Any, where: str) -> None:
    """data.size: an unquoted TOML number (``0x40``) is refused by name; a string is parsed (or "auto")."""
    if isinstance(value, int) and not isinstance(value, bool):
        raise ConfigError(f"data.size must be a quoted string \"WxH\" (e.g. \"192x64\"), got the number {value!r} "
                          "(TOML reads an unquoted 0x… as a hexadecimal number)", where or None)
    if isinstance(value, str) and value != "auto":
        parse_size(value, where)


def _check_device(value: Any, where: str) -> None:
    """run.device: auto, cpu, cuda or cuda:N."""
    if isinstance(value, str) and not (value in ("auto", "cpu", "cuda") or value.startswith("cuda:")):
        raise ConfigError(f"run.device must be auto, cpu, cuda or cuda:N, got {value!r}", where or None)


def _check_workers(value: Any, where: str) -> None:
    """data.workers: a count, or -1 for one per core."""
    if isinstance(value, int) and not isinstance(value, bool) and value < -1:
        raise ConfigError(f"data.workers must be >= 0, or -1 for one per core, got {value!r}", where or None)


# Upper bounds of float keys (``le``): finite is not enough (optim.lr = 1e308 trains on NaN, model.max_depth =
# 1e308 overflows the depth conversion); each bound is far beyond any useful value.


@dataclass
class DataConfig:
    root: str = key("", "dataset root (default: urdn.toml [workspace].data)")
    calib: str = key("", "calibration file overriding the dataset's own camera")
    camera: str = key("", "camera id inside the calibration file")
    split: str = key("auto", "auto: eigen_zhou (Monodepth2's) where the dataset has it, else eigen "
                             "(train/training_data.py)")
    size: str = key("auto", "\"WxH\" (multiples of 32), or \"auto\": the preset's size for the camera's aspect",
                    check=_check_size)
    raw: bool = key(True, "raw distorted images (false: the rectified pinhole images, for comparison)")
    augment: bool = key(True, "colour and flip augmentation of the training samples")
    min_speed: float = key(0.5, "samples slower than this are skipped (no motion to learn from)", ge=0, le=1e3,
                           unit="m/s")
    luts: str = key("luts", "folder of baked ray tables (urdn.toml [workspace].luts, else luts/ beside urdn.toml)")
    lut: str = key("", "a table baked by `urdn lut bake` to train on (it must fit the training camera and size); "
                       "\"\": the user's table at luts/<camera name>_<W>x<H>.h5 when there is one, else training's "
                       "own (lut/cache.py)")
    cache: bool = key(False, "keep decoded samples in memory (only when augment is off: items are then fixed)")
    crop: str = key("default", "WoodScape car-body crops: default (OmniDet's, 1280x966 images), none, or boxes")
    workers: int = key(-1, "DataLoader worker processes; -1: from the core count (train/loader.py); 0: in-process",
                       check=_check_workers)
    lenses: str = key("", "a lens zoo's lenses to train on (--data ZOO with lenses.json): comma list of lens or "
                          "family names, \"-name\" leaves one out; \"\": every lens (data/zoo.py)")
    sampler: str = key("auto", "training draws: uniform (each sample once per epoch, shuffled), camera (each "
                               "calibration equally likely per draw, train/camera_sampler.py); auto: camera for a lens "
                               "zoo of several lenses, else uniform", choices=("auto", "uniform", "camera"))


@dataclass
class ModelConfig:
    encoder_layers: int = key(18, "ResNet depth of the depth encoder", choices=(18, 34, 50))
    pretrained: str = key("", "depth encoder start: \"\" (from scratch), \"imagenet\" (torchvision's file in the "
                              "torch hub cache) or a torchvision-format ResNet file (.pth/.pt, or timm's .safetensors)")
    pose_pretrained: str = key("auto", "pose encoder (a ResNet-18) start, as model.pretrained; \"auto\" follows "
                                       "model.pretrained")
    output: str = key("auto", "what the network predicts; auto: distance for fisheye models, else depth",
                      choices=("auto", "depth", "distance"))
    min_depth: float = key(0.1, "nearest output", gt=0, le=1e4, unit="m")
    max_depth: float = key(100.0, "farthest output", gt=0, le=1e5, unit="m")
    init_depth: float = key(10.0, "every output starts near this (the depth head's bias; nets/depth_net.py): "
                                  "scale-aware poses move metres from step one, so the start must be in front of "
                                  "the camera; must lie in [min_depth, max_depth]", gt=0, le=1e5, unit="m")
    camera_input: str = key("none", "camera input of the depth and pose networks: none (camera-blind) or rays "
                                    "(per-pixel camera maps from the run's ray table at the input and every output "
                                    "scale, CamConvs-style; nets/camera_maps.py)", choices=("none", "rays"))
    width: float = key(1.0, "channel multiplier of the depth and pose networks (1: the paper's ResNet and decoder; "
                            "0.25: stages of 16/32/64/128 channels, a sixteenth of the weights, what the tests train); "
                            "ImageNet weights need 1", ge=0.0625, le=4.0)


@dataclass
class LossConfig:
    ssim_weight: float = key(0.85, "weight of SSIM against L1 in the photometric error", interval="[0, 1]")
    smoothness: float = key(0.001, "weight β of the edge-aware smoothness term", ge=0, le=1e3)
    consistency: float = key(0.001, "weight γ of the cross-sequence consistency term", ge=0, le=1e3)
    percentile: float = key(95.0, "photometric errors above this percentile are clipped (ablation.clipping)",
                            interval="(0, 100]", unit="%")
    num_scales: int = key(4, "output scales scored (1: the input size only)", gt=0, span=(1, 4))
    resolution: str = key("auto", "full: every scale's output upsampled and scored at the input size (Monodepth2, "
                                  "the paper); native: each scale scored at its own size with that scale's rays "
                                  "(Monodepth's way: a wider basin for large displacements, e.g. a fisheye's near "
                                  "field); auto: native for the wide-angle (fisheye) models, full otherwise "
                                  "(docs/fisheye_basin.md, docs/results.md)", choices=("auto", "full", "native"))


@dataclass
class AblationConfig:
    backward_sequence: bool = key(True, "t also reconstructs t−1 and t+1 (the backward sequence)")
    super_resolution: bool = key(True, "every scale's output is upsampled to the input size by the depth decoder")
    cross_sequence: bool = key(True, "cross-sequence depth consistency term")
    automask: bool = key(True, "Monodepth2's auto-mask of pixels an unwarped source explains better")
    clipping: bool = key(True, "percentile clipping of the photometric error (loss.percentile)")


@dataclass
class OptimConfig:
    lr: float = key(4e-4, "one-cycle peak learning rate", gt=0, le=10.0)
    batch_size: int = key(20, "samples per step (over all processes)", gt=0)
    epochs: int = key(20, "passes over the training split", gt=0)
    max_steps: int = key(0, "steps to train; 0: epochs × steps per epoch", ge=0, unit="steps")
    weight_decay: float = key(0.0, "decoupled weight decay", ge=0, le=10.0)
    lookahead_k: int = key(6, "Lookahead's steps between syncs (the reference Ranger's; train/optim.py)", gt=0,
                           unit="steps")
    lookahead_alpha: float = key(0.5, "Lookahead's step towards the fast weights", interval="[0, 1]")
    beta1: float = key(0.95, "RAdam's first-moment decay (β₂ = 0.999)", interval="[0, 1]")
    eps: float = key(1e-5, "added to √v", gt=0, le=1.0)
    grad_centralization: bool = key(True, "gradient centralization (Ranger's)")
    pct_start: float = key(0.3, "share of the steps spent warming up to optim.lr", interval="[0, 1]")
    div_factor: float = key(25.0, "the one-cycle start is optim.lr / div_factor", gt=0, le=1e9)
    final_div_factor: float = key(1e3, "the one-cycle end is the start / final_div_factor", gt=0, le=1e12)
    grad_clip: float = key(0.0, "gradient norm clip; 0: off", ge=0, le=1e9)


@dataclass
class RunConfig:
    preset: str = key("paper", "the preset the config starts from", choices=tuple(PRESETS))
    seed: int = key(0, "seed of torch, numpy and the data order", ge=0, span=(0, 2**32 - 1))
    device: str = key("auto", "auto | cpu | cuda | cuda:N", check=_check_device)
    log_every: int = key(10, "steps between metrics.jsonl records", gt=0, unit="steps")
    sample_every: int = key(200, "steps between sample images", gt=0, unit="steps")
    checkpoint_every: int = key(100, "steps between last.pt writes (and every epoch end)", gt=0, unit="steps")
    keep_epochs: int = key(0, "per-epoch weight checkpoints kept (newest first); 0 keeps all", ge=0)
    validate: bool = key(True, "validate on the validation split")
    val_every_steps: int = key(0, "0: validate after every epoch; N: at an epoch end once N steps have passed", ge=0,
                               unit="steps")
    val_max_images: int = key(200, "validation images scored", gt=0)
    amp: bool = key(True, "bf16 autocast, CUDA only")
    channels_last: bool = key(True, "channels-last memory format, CUDA only")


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

_CLASSES = {"data": DataConfig, "model": ModelConfig, "loss": LossConfig, "ablation": AblationConfig,
            "optim": OptimConfig, "run": RunConfig}


def key_fields(section: str) -> dict[str, dataclasses.Field]:
    """The keys of a section -> their dataclass fields (the metadata of ``key``), in declaration order."""
    return {f.name: f for f in fields(_CLASSES[section])}


def _field_types(section: str) -> dict[str, type]:
    return {name: {"str": str, "int": int, "float": float, "bool": bool}[f.type]
            for name, f in key_fields(section).items()}


def _in_interval(value: float, interval: str) -> bool:
    """Whether ``value`` lies in ``"[lo, hi]"`` / ``"(lo, hi]"`` (a bracket includes its end, a parenthesis not)."""
    lo, hi = (float(x) for x in interval[1:-1].split(","))
    above = value >= lo if interval[0] == "[" else value > lo
    below = value <= hi if interval[-1] == "]" else value < hi
    return above and below


def _bounds_problem(meta: Any, value: Any) -> str | None:
    """What ``value`` breaks of a key's declared checks (``key``'s metadata), as "must be …"; None when nothing."""
    if meta["choices"] and value not in meta["choices"]:
        choices = meta["choices"]
        return f"must be one of {', '.join(map(str, choices))}, got {value!r}{did_you_mean(value, choices)}"
    if meta["gt"] is not None and not value > meta["gt"]:
        return f"must be > {meta['gt']:g}, got {value!r}"
    if meta["ge"] is not None and value < meta["ge"]:
        return f"must be >= {meta['ge']:g}, got {value!r}"
    if meta["interval"] and not _in_interval(value, meta["interval"]):
        return f"must be in {meta['interval']}, got {value!r}"
    if meta["le"] is not None and value > meta["le"]:
        return f"must be at most {meta['le']:g}, got {value!r}"
    if meta["span"] is not None and not meta["span"][0] <= value <= meta["span"][1]:
        return f"must be {meta['span'][0]}..{meta['span'][1]}, got {value!r}"
    return None


def _coerce(section: str, key: str, value: Any, where: str) -> Any:
    """``value`` for ``section.key`` checked against its field (type, then ``key``'s checks); ConfigError naming it."""
    found = key_fields(section)
    name = f"{section}.{key}"
    if key not in found:
        raise ConfigError(f"unknown key {name!r}{did_you_mean(key, found)} (known in [{section}]: {', '.join(found)})",
                          where or None)
    meta = found[key].metadata
    if meta["check"] is not None:
        meta["check"](value, where)
    t = _field_types(section)[key]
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
        if not isinstance(value, str):
            raise bad
    problem = _bounds_problem(meta, value)
    if problem is not None:
        raise ConfigError(f"{name} {problem}", where or None)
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
    if preset_name:  # --preset wins over a config file's run.preset (recorded, for --show-config)
        apply(cfg, {"run": {"preset": preset_name}}, "command line")
    if cfg.model.min_depth >= cfg.model.max_depth:
        raise ConfigError(
            f"model.min_depth ({cfg.model.min_depth}) must be below model.max_depth ({cfg.model.max_depth})"
        )
    if not cfg.model.min_depth < cfg.model.init_depth < cfg.model.max_depth:
        raise ConfigError(f"model.init_depth ({cfg.model.init_depth}) must lie between model.min_depth "
                          f"({cfg.model.min_depth}) and model.max_depth ({cfg.model.max_depth})")
    problem = pretrained_width_problem(cfg.model)
    if problem is not None:
        raise ConfigError(problem)
    if cfg.optim.max_steps:  # the options checked together (the trainer checks the run's real length again)
        problem = schedule_problem(cfg.optim.max_steps, cfg.optim.pct_start)
        if problem is not None:
            raise ConfigError(problem)
    return cfg


def pretrained_width_problem(model: ModelConfig) -> str | None:
    """Why ``model.pretrained`` / ``model.pose_pretrained`` cannot start a network of ``model.width`` (None when they
    can): pretrained ResNet weights have the full channel counts, so a width other than 1 trains from scratch."""
    if model.width == 1.0:
        return None
    given = [(k, v) for k, v in (("pretrained", model.pretrained), ("pose_pretrained", model.pose_pretrained))
             if v not in ("", "auto")]
    if not given:
        return None
    k, v = given[0]
    return (f"model.{k} = {v!r} needs model.width = 1 (pretrained ResNet weights have the full channel counts), "
            f"got model.width = {model.width:g}; set model.{k} = \"\" to train the narrow network from scratch")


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
