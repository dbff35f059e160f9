"""ImageNet weights that arrive by themselves: torchvision's ResNet file, downloaded with torch's own
``torch.hub.load_state_dict_from_url`` (no torchvision) into torch's hub cache
(``torch.hub.get_dir()/checkpoints``, as torchvision stores it), its SHA-256 checked against the
prefix in its name (``resnet18-f37072fd.pth``: the file's hash starts with ``f37072fd``).

``fetch(num_layers)`` returns the cached file, downloading it first when it is not there; offline (or
on any failed download) one UserError says where to put the file and where to get it. A download that
fails its hash leaves nothing in the cache (torch writes beside the target and deletes it). The base
URL is ``IMAGENET_URL`` unless ``$URDN_IMAGENET_URL`` names another (a mirror, or a ``file://``
folder).
"""

from __future__ import annotations

import os
import re
import socket
import sys
from pathlib import Path

from ..errors import UserError

#: torchvision's ImageNet file names per depth (IMAGENET1K_V1 first, then the older names and V2),
#: as ``torch.hub`` stores them in ``torch.hub.get_dir()/checkpoints`` once downloaded
IMAGENET_FILES: dict[int, tuple[str, ...]] = {
    18: ("resnet18-f37072fd.pth", "resnet18-5c106cde.pth"),
    34: ("resnet34-b627a593.pth", "resnet34-333f7ec4.pth"),
    50: ("resnet50-0676ba61.pth", "resnet50-19c8e357.pth", "resnet50-11ad3fa6.pth"),
}
IMAGENET_URL = "https://download.pytorch.org/models/"
ENV_URL = "URDN_IMAGENET_URL"
#: seconds a connection may stall before the download is given up (torch's downloader has no timeout)
TIMEOUT_S = 60.0


def cache_folder(hub_dir: str | Path | None = None) -> Path:
    """``<hub_dir or torch.hub.get_dir()>/checkpoints``."""
    import torch

    return Path(hub_dir if hub_dir is not None else torch.hub.get_dir()) / "checkpoints"


def fetch(num_layers: int, hub_dir: str | Path | None = None, progress: bool | None = None) -> Path:
    """The torchvision ImageNet file for ResNet-``num_layers`` in the hub cache, downloaded (and its hash
    checked) when absent. ``progress``: torch's download bar on stderr (default: when stderr is a
    terminal). UserError (one line) when it cannot be had."""
    import torch

    folder = cache_folder(hub_dir)
    names = IMAGENET_FILES[num_layers]
    for name in names:
        if (folder / name).is_file():
            return folder / name
    name = names[0]
    url = (os.environ.get(ENV_URL) or IMAGENET_URL).rstrip("/") + "/" + name
    dest = folder / name
    where = f"download {IMAGENET_URL}{name} elsewhere and put it at {dest} (or set model.pretrained to a file, " \
            "or to \"\" to train from scratch)"
    old = socket.getdefaulttimeout()
    socket.setdefaulttimeout(TIMEOUT_S)
    try:
        torch.hub.load_state_dict_from_url(url, model_dir=str(folder), map_location="cpu",
                                           progress=sys.stderr.isatty() if progress is None else progress,
                                           check_hash=True, file_name=name, weights_only=True)
    except RuntimeError as e:
        if "hash" not in str(e).lower():
            raise UserError(f"cannot read the downloaded ImageNet weights ({str(e).splitlines()[0][:80]})",
                            dest) from None
        prefix = re.search(r"-([a-f0-9]+)\.", name).group(1)
        raise UserError(f"the file downloaded from {url} is not torchvision's (its SHA-256 does not start with "
                        f"{prefix}); nothing was kept: {where}", dest) from None
    except (OSError, ValueError) as e:  # URLError, HTTPError, timeouts, a full disk
        reason = getattr(e, "reason", None) or e.__class__.__name__
        raise UserError(f"ImageNet weights for ResNet-{num_layers} are not in the cache and cannot be downloaded "
                        f"from {url} ({reason}): {where}") from None
    finally:
        socket.setdefaulttimeout(old)
    if not dest.is_file():
        raise UserError(f"the download from {url} left no file: {where}", dest)
    return dest
