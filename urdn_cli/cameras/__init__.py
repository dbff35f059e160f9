"""Camera models: ``Camera``, ``create`` and the ``MODELS`` registry (canonical name -> model class)."""

from .base import Camera, create
from .registry import MODELS, canonical, get

__all__ = ["Camera", "MODELS", "canonical", "create", "get"]
