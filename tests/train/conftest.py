"""Fixtures for the training tests."""

from __future__ import annotations

import pytest

from .train_cameras import CAMERAS, camera


@pytest.fixture(params=sorted(CAMERAS))
def any_camera(request):
    return camera(request.param)
