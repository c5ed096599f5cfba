"""`make demo` on a fresh install: `lejon demo` in real time on an empty numba cache, in a process
of its own, finishes every figure of the course and its clock never falls behind (numba compiles
its kernels before the services declare themselves alive, `services.warm_up`, not inside the
first figure). Costs the kernels' compile time plus the demo's ~12 s."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from services.harness import demo

ROW = re.compile(r"^\s*(\d+)\s+\S+(?: \S+)*\s{2,}(finished|failed|cancelled|—)\s")


def test_the_realtime_demo_on_a_cold_cache_finishes_every_figure(tmp_path: Path) -> None:
    cache = tmp_path / "numba"
    cache.mkdir()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    plot = tmp_path / "demo.png"
    proc = subprocess.run(
        [sys.executable, "-m", "services.cli.main", "demo", "--out", str(plot)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    rows = [m.group(2) for line in proc.stdout.splitlines() if (m := ROW.match(line))]
    assert rows == ["finished"] * len(demo.COURSE), proc.stdout + proc.stderr
    assert proc.returncode == 0, proc.stderr
    assert "late, resynchronised" not in proc.stderr, proc.stderr  # the clock never waited on a compile
    assert any(cache.rglob("*.nbi")), "the kernels were not compiled into the empty cache"
    assert plot.stat().st_size > 0
