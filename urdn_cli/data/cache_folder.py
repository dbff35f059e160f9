"""Where urdn caches what it derives from a dataset (projected ground truth, decoded video frames).

``urdn eval``'s ground-truth cache (``evaluate/sources.py``) and the frames layout's decoded video
(``data/layouts/frames.py``) both go in ``default_dir(root)``; docs/design.md lists every cache.
"""

from __future__ import annotations

import os
from pathlib import Path


def default_dir(data_root: Path) -> Path:
    """``<data_root>/.urdn_cache`` when the data folder is writable, else ``~/.cache/urdn``."""
    d = Path(data_root) / ".urdn_cache"
    if os.access(data_root, os.W_OK) or d.is_dir() and os.access(d, os.W_OK):
        return d
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "urdn"
