"""Export a trained depth network as TorchScript or ONNX, with its camera and size in the metadata.

The exported graph maps images ``(B, 3, H, W)`` float32 RGB in [0, 1] at the training size to metres
``(B, 1, H, W)`` (z-depth when ``output`` is "depth", distance along the ray when "distance"): the
scale-0 output of ``DepthNet``, exactly what ``Predictor`` returns. It is traced at the training size
(the decoder's skip-connection sizes are fixed by it); the batch dimension is free.

Metadata (``metadata(ckpt)``, a JSON object): ``format`` "urdn-export", ``version`` 1, ``urdn`` the
version that wrote it, ``camera`` (``Camera.to_dict`` at the training size), ``size`` [W, H],
``output``, ``depth_range``, ``scale_ambiguous``, ``arch``, ``step``, ``input`` and ``output_tensor``
(names, shapes, units). TorchScript keeps it as the extra file ``urdn.json`` (read back with
``torch.jit.load(path, _extra_files={"urdn.json": ""})``); ONNX as the model's ``metadata_props``
entry ``urdn`` (plus ``size``, ``output`` and ``camera_model`` for a quick look).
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


def metadata(ckpt) -> dict:
    """The export's metadata (see the module docstring) from a ``Checkpoint``."""
    from .. import __version__

    W, H = int(ckpt.size[0]), int(ckpt.size[1])
    return {
        "format": EXPORT_FORMAT,
        "version": EXPORT_VERSION,
        "urdn": __version__,
        "camera": ckpt.camera,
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


def export(ckpt, fmt: str, out: str | Path, batch: int = 1) -> dict:
    """Write the depth network of ``ckpt`` (a ``Checkpoint``) to ``out`` in ``fmt``, atomically
    (a temporary name, renamed when whole). Returns the metadata written."""
    from ..limits import check_memory, net_memory

    require(fmt)
    W, H = int(ckpt.size[0]), int(ckpt.size[1])  # the checkpoint's size, bounded before the network is built
    check_memory(net_memory((W, H), max(batch, 2)), f"exporting the network at {W}x{H} (the checkpoint's size)")
    net = ckpt.depth_net("cpu")
    head = MetresHead(net).eval()
    meta = metadata(ckpt)
    example = torch.rand(batch, 3, H, W, generator=torch.Generator().manual_seed(0))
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


def _export_onnx(head: nn.Module, example: torch.Tensor, path: Path, meta: dict) -> None:
    import onnx

    with torch.no_grad():
        torch.onnx.export(head, (example,), str(path), dynamo=False, input_names=["images"],
                          output_names=["metres"], dynamic_axes={"images": {0: "batch"}, "metres": {0: "batch"}},
                          opset_version=ONNX_OPSET)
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


def run_exported(path: str | Path, images: torch.Tensor) -> torch.Tensor:
    """Run an exported file on images ``(B, 3, H, W)`` -> metres ``(B, 1, H, W)`` (TorchScript with
    torch, ONNX with onnxruntime)."""
    path = Path(path)
    if _is_zip(path):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            m = torch.jit.load(str(path), map_location="cpu")
        with torch.no_grad():
            return m(images.float())
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return torch.from_numpy(sess.run(["metres"], {"images": images.float().numpy()})[0])


def _is_zip(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(2) == b"PK"
