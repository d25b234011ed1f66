"""Fixtures of the baseline tests."""
from __future__ import annotations

import pytest


@pytest.fixture
def hub(tmp_path, monkeypatch):
    """An empty torch home (``TORCH_HOME`` set for this process); returns its checkpoint folder,
    where ``lomatch``/``romatch``/``romav2`` look for weights. For the CLI, pass ``TORCH_HOME``."""
    home = tmp_path / "torch_home"
    monkeypatch.setenv("TORCH_HOME", str(home))
    return home / "hub" / "checkpoints"
