"""Every test's daemons keep their journal in the test's own directory, never in ~/.local/state."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(autouse=True)
def _state_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("LEJON_STATE_DIR", str(tmp_path / "lejon-state"))
