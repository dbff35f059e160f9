"""Export a trained depth network as TorchScript or ONNX, with its camera and size in the metadata.

The exported graph maps images ``(B, 3, H, W)`` float32 RGB in [0, 1] at the training size to metres
``(B, 1, H, W)`` (z-depth when ``output`` is "depth", distance along the ray when "distance"): the
scale-0 output of ``DepthNet``, exactly what ``Predictor`` returns. It is traced at the training size
(the decoder's skip-connection sizes are fixed by it); the batch dimension is free.

A camera-conditioned network (``arch.camera_input = rays``) is exported one of two ways
(``CAMERA_MAPS``): ``baked`` (the default), the maps of one camera (the checkpoint's own, or a named
calibration's, from its ray table as ``urdn predict --calib`` gets it: ``nets/deploy.ServedCameras``)
held in the graph as constants; or ``input``, the maps a second input ``camera_maps`` ``(B or 1, C, N)``
float32: each scale's ``(C, H/2^s, W/2^s)`` maps (``nets/camera_maps.py``, C = 5) flattened row-major
and concatenated along the last axis, scale 0 first, N = Σ_s H/2^s · W/2^s (``pack_maps``; a batch of 1
serves every image). The graph then runs on any camera whose table the caller has.

Metadata (``metadata(ckpt)``, a JSON object): ``format`` "urdn-export", ``version`` 1, ``urdn`` the
version that wrote it, ``camera`` (``Camera.to_dict`` at the training size), ``size`` [W, H],
``output``, ``depth_range``, ``scale_ambiguous``, ``arch``, ``step``, ``input`` and ``output_tensor``
(names, shapes, units), ``camera_maps`` (None for a camera-blind network, ``"baked"`` or ``"input"``),
with ``"baked"`` also ``checkpoint_camera`` (``camera`` is then the baked one), with ``"input"`` also
``camera_input_tensor`` (name, shape, channels, each scale's [W, H], packing). TorchScript keeps it
as the extra file ``urdn.json`` (read back with ``torch.jit.load(path, _extra_files={"urdn.json": ""})``);
ONNX as the model's ``metadata_props`` entry ``urdn`` (plus ``size``, ``output`` and ``camera_model``
for a quick look).
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import torch
from torch import nn

from ..errors import UserError
from ..fsutil import atomic_path

FORMATS = ("torchscript", "onnx")
CAMERA_MAPS = ("input", "baked")
EXPORT_FORMAT = "urdn-export"
EXPORT_VERSION = 1
ONNX_OPSET = 17


class MetresHead(nn.Module):
    """``DepthNet`` reduced to one tensor out: images ``(B, 3, H, W)`` -> metres ``(B, 1, H, W)``."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.net(images)[("metres", 0)]


class CameraMetresHead(nn.Module):
    """A camera-conditioned ``DepthNet`` with its maps as an input: images ``(B, 3, H, W)`` and packed
    camera maps ``(B or 1, C, N)`` (``pack_maps``) -> metres ``(B, 1, H, W)``."""

    def __init__(self, net: nn.Module, sizes: list[tuple[int, int]]):
        super().__init__()
        self.net, self.sizes = net, [(int(h), int(w)) for h, w in sizes]

    def forward(self, images: torch.Tensor, camera_maps: torch.Tensor) -> torch.Tensor:
        maps = [m.expand(images.shape[0], -1, -1, -1) for m in unpack_maps(camera_maps, self.sizes)]
        return self.net(images, maps)[("metres", 0)]


def map_sizes(size, scales: int) -> list[tuple[int, int]]:
    """(H/2^s, W/2^s) of each scale s < ``scales`` of a network at ``size`` (W, H)."""
    return [(int(size[1]) >> s, int(size[0]) >> s) for s in range(scales)]


def pack_maps(maps) -> torch.Tensor:
    """Camera maps ``[(b, C, H_s, W_s)]`` (or ``(C, H_s, W_s)``) per scale -> ``(b, C, N)``: each scale
    flattened row-major, concatenated along the last axis, scale 0 first (the ``camera_maps`` input)."""
    maps = [m.unsqueeze(0) if m.dim() == 3 else m for m in maps]
    return torch.cat([m.flatten(2) for m in maps], 2).contiguous()


def unpack_maps(packed: torch.Tensor, sizes: list[tuple[int, int]]) -> list[torch.Tensor]:
    """The inverse of ``pack_maps``: ``(b, C, N)`` -> ``[(b, C, H_s, W_s)]`` for ``sizes`` [(H_s, W_s)]."""
    parts = torch.split(packed, [h * w for h, w in sizes], dim=2)
    return [p.reshape(-1, packed.shape[1], h, w) for p, (h, w) in zip(parts, sizes, strict=True)]


def metadata(ckpt, camera_maps: str | None = None, camera: dict | None = None) -> dict:
    """The export's metadata (see the module docstring) from a ``Checkpoint``; ``camera_maps``: None
    (camera-blind), "baked" (``camera``: the baked camera at the training size, default the
    checkpoint's) or "input"."""
    from .. import __version__

    W, H = int(ckpt.size[0]), int(ckpt.size[1])
    extra: dict = {"camera_maps": camera_maps}
    if camera_maps == "baked":
        extra["checkpoint_camera"] = ckpt.camera
    if camera_maps == "input":
        from .camera_maps import CHANNELS

        sizes = map_sizes(ckpt.size, max(ckpt.arch["scales"]) + 1)
        extra["camera_input_tensor"] = {
            "name": "camera_maps", "shape": ["B or 1", len(CHANNELS), sum(h * w for h, w in sizes)],
            "dtype": "float32", "channels": list(CHANNELS), "scales": [[w, h] for h, w in sizes],
            "packing": "each scale's (C, H_s, W_s) maps flattened row-major, concatenated along the last axis, "
                       "scale 0 first; from the camera's ray table at the network's size (nets/camera_maps.py)"}
    return {
        "format": EXPORT_FORMAT,
        "version": EXPORT_VERSION,
        "urdn": __version__,
        "camera": ckpt.camera if camera is None else camera,
        "size": [W, H],
        "output": ckpt.output,
        "depth_range": [float(ckpt.depth_range[0]), float(ckpt.depth_range[1])],
        "scale_ambiguous": bool(ckpt.scale_ambiguous),
        "arch": dict(ckpt.arch),
        "step": int(ckpt.step),
        "input": {"name": "images", "shape": ["B", 3, H, W], "dtype": "float32", "range": [0.0, 1.0],
                  "channels": "RGB"},
        "output_tensor": {"name": "metres", "shape": ["B", 1, H, W], "dtype": "float32",
                          "unit": "m", "quantity": ckpt.output},
        **extra,
    }


def require(fmt: str) -> None:
    """UserError (one line) when ``fmt`` is unknown or its packages are not installed."""
    if fmt not in FORMATS:
        raise UserError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt == "onnx":
        missing = [m for m in ("onnx",) if not _importable(m)]
        if missing:
            raise UserError("--format onnx needs the onnx package, which is not installed: "
                            "pip install 'urdn[onnx]' (onnx, onnxruntime)")


def _importable(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


def camera_mode(ckpt, camera_maps: str | None, calib) -> str | None:
    """How ``ckpt``'s network takes its camera: None for a camera-blind one, else ``camera_maps``
    (default "baked"). UserError for a value outside ``CAMERA_MAPS``, for ``--camera-maps`` or
    ``--calib`` on a camera-blind checkpoint, and for ``--calib`` with ``input``."""
    if camera_maps is not None and camera_maps not in CAMERA_MAPS:
        raise UserError(f"--camera-maps must be one of {', '.join(CAMERA_MAPS)}, got {camera_maps!r}")
    if ckpt.arch.get("camera_input", "none") == "none":
        if camera_maps is not None or calib is not None:
            raise UserError("a camera-blind checkpoint (camera_input = none) takes no camera maps: --camera-maps "
                            "and --calib are for a camera-conditioned one (model.camera_input = rays)", ckpt.path)
        return None
    mode = camera_maps or "baked"
    if mode == "input" and calib is not None:
        raise UserError("--calib names the camera baked into the graph (--camera-maps baked); with --camera-maps "
                        "input every caller gives its own camera's maps")
    return mode


def build_head(ckpt, mode: str | None, camera=None, luts: str | Path | None = None):
    """(head, camera dict, inputs): the eager module to export for ``mode`` (``camera_mode``) with its
    metadata camera, and ``inputs(n)`` -> example inputs of ``n`` images (random images; with
    ``input``, the checkpoint's own camera's packed maps, batch 1). ``camera``: the calibration to bake
    (any size, cut to what its images are; default the checkpoint's), its table from ``luts``
    (``nets/deploy.ServedCameras``, default training's folder)."""
    W, H = int(ckpt.size[0]), int(ckpt.size[1])
    net = ckpt.depth_net("cpu")
    cam_dict = None

    def images(n: int, seed: int = 0) -> torch.Tensor:
        return torch.rand(n, 3, H, W, generator=torch.Generator().manual_seed(seed))

    if mode is None:
        return MetresHead(net).eval(), cam_dict, lambda n, seed=0: (images(n, seed),)
    from .deploy import ServedCameras
    from .predictor import Predictor

    served = ServedCameras(Predictor(net, ckpt.camera_obj(), ckpt.size, ckpt.output, ckpt, "cpu"), luts)
    if mode == "baked":
        if camera is not None:
            net.bind_camera([m[0] for m in served.maps(camera)])
            cam_dict = served.served(camera).to_dict()
        return MetresHead(net).eval(), cam_dict, lambda n, seed=0: (images(n, seed),)
    packed = pack_maps(net.camera_slot.get())
    head = CameraMetresHead(net, map_sizes(ckpt.size, max(ckpt.arch["scales"]) + 1)).eval()
    return head, cam_dict, lambda n, seed=0: (images(n, seed), packed)


def export(ckpt, fmt: str, out: str | Path, batch: int = 1, camera_maps: str | None = None, camera=None,
           luts: str | Path | None = None) -> dict:
    """Write the depth network of ``ckpt`` (a ``Checkpoint``) to ``out`` in ``fmt``, atomically
    (a temporary name, renamed when whole). Returns the metadata written. ``camera_maps`` / ``camera``
    / ``luts``: a camera-conditioned network's camera (``camera_mode``, ``build_head``)."""
    from ..limits import check_memory, net_memory

    require(fmt)
    mode = camera_mode(ckpt, camera_maps, camera)
    W, H = int(ckpt.size[0]), int(ckpt.size[1])  # the checkpoint's size, bounded before the network is built
    check_memory(net_memory((W, H), max(batch, 2)), f"exporting the network at {W}x{H} (the checkpoint's size)")
    head, cam_dict, inputs = build_head(ckpt, mode, camera, luts)
    meta = metadata(ckpt, mode, cam_dict)
    # traced at a batch of 2 with maps of 1 when the maps are an input: both batches stay free
    example = inputs(batch) if mode != "input" else (inputs(max(batch, 2))[0], inputs(1)[1])
    out = Path(out)
    with atomic_path(out, suffix=out.suffix or ".tmp") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # tracer warnings about the fixed training size are expected
        if fmt == "torchscript":
            with torch.no_grad():
                traced = torch.jit.trace(head, example, check_trace=False)
            buf = io.BytesIO()  # in memory, then one write: torch's own file writer aborts on a full disk
            torch.jit.save(traced, buf, _extra_files={"urdn.json": json.dumps(meta)})
            tmp.write_bytes(buf.getbuffer())
        else:
            _export_onnx(head, example, tmp, meta)
    return meta


def _export_onnx(head: nn.Module, example: tuple, path: Path, meta: dict) -> None:
    import onnx

    names = ["images", "camera_maps"][:len(example)]
    axes = {"images": {0: "batch"}, "metres": {0: "batch"}}
    if len(example) > 1:
        axes["camera_maps"] = {0: "camera_batch"}
    with torch.no_grad():
        torch.onnx.export(head, tuple(example), str(path), dynamo=False, input_names=names,
                          output_names=["metres"], dynamic_axes=axes, opset_version=ONNX_OPSET)
    model = onnx.load(str(path))
    props = {"urdn": json.dumps(meta), "size": f"{meta['size'][0]}x{meta['size'][1]}", "output": meta["output"],
             "camera_model": str(meta["camera"].get("model", ""))}
    for k, v in props.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.save(model, str(path))


def read_metadata(path: str | Path) -> dict:
    """The metadata of an exported file (TorchScript or ONNX, told apart by content)."""
    path = Path(path)
    if _is_zip(path):  # TorchScript archives are zip files
        extra = {"urdn.json": ""}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # torch.jit is deprecated, not gone
            torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
        return json.loads(extra["urdn.json"])
    import onnx

    model = onnx.load(str(path))
    return json.loads({p.key: p.value for p in model.metadata_props}["urdn"])


def run_exported(path: str | Path, images: torch.Tensor, camera_maps: torch.Tensor | None = None) -> torch.Tensor:
    """Run an exported file on images ``(B, 3, H, W)`` (and, for a graph with camera input, packed
    maps ``(B or 1, C, N)``, ``pack_maps``) -> metres ``(B, 1, H, W)`` (TorchScript with torch, ONNX
    with onnxruntime)."""
    path = Path(path)
    args = (images.float(),) if camera_maps is None else (images.float(), camera_maps.float())
    if _is_zip(path):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            m = torch.jit.load(str(path), map_location="cpu")
        with torch.no_grad():
            return m(*args)
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    feed = dict(zip(["images", "camera_maps"], (a.numpy() for a in args), strict=False))
    return torch.from_numpy(sess.run(["metres"], feed)[0])


def _is_zip(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(2) == b"PK"
