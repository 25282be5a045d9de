"""A session killed in the middle (SIGKILL) loses no completed mark."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ctem import io as ctem_io

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("num_before_kill", [25, 60])
def test_sigkill_mid_session_keeps_every_completed_mark(tmp_path, num_before_kill):
    worker = Path(__file__).with_name("kill_worker.py")
    proc = subprocess.Popen([sys.executable, str(worker), str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    done = []
    try:
        for line in proc.stdout:
            done.append(int(line.split()[1]))
            if len(done) >= num_before_kill:
                # Killed while it is busy with the next mark: that gesture may be lost.
                proc.send_signal(signal.SIGKILL)
                break
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read()
    table = ctem_io.read_counts(tmp_path / "counts-victim.csv")     # parses: never half-written
    on_disk = set(table["mark_id"].astype(int))
    assert set(done) <= on_disk
    # No gaps: every mark up to the last one saved is there (the worker may have saved a
    # few more than we read from its pipe before the kill landed).
    assert on_disk == set(range(1, max(on_disk) + 1))
    moved = table[table["mark_id"].isin([m for m in done if m % 5 == 0])]
    assert (moved["x_m"] == 1.0).all() and (moved["y_m"] == 2.0).all()
    # The killed worker's lock is left behind, stale: the next opening clears it.
    from counting.lock import lock_path
    from counting.session import CountingSession
    from ctem.io import SurfaceMeta

    assert lock_path(tmp_path, "victim").exists()
    surface = SurfaceMeta(surface_id="kill-test", pixel_size_m=1.0, shape=(256, 256))
    resumed = CountingSession.open(surface, "victim", tmp_path)
    assert resumed._lock.cleared_stale and len(resumed) == len(table)
    resumed.close()
