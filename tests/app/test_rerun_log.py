"""``--rerun``: the recording holds one camera image per rendered frame and the scalars at the control rate."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rerun")


def test_rerun_recording_has_every_frame(tmp_path: Path) -> None:
    from sim.course import GeneratorSpec, generate_course, save_course

    course = tmp_path / "c.yaml"
    save_course(generate_course(4, GeneratorSpec(gates=2)), course)
    rrd = tmp_path / "run.rrd"
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "autoski.cli", "run", "--course", str(course), "--perception",
                           "vision", "--rerun", str(rrd), "--out", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    assert rerun is not None
    printed = subprocess.run([rerun, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120,
                             env={"RERUN_ANALYTICS": "0", "PATH": str(Path(sys.executable).parent)}).stdout

    def rows(entity: str) -> int:
        return sum(int(m.group(1)) for m in re.finditer(rf"with (\d+) rows .* - {re.escape(entity)} - ", printed))

    ticks = sum(1 for _ in (out / "trace.csv").open()) - 1
    frames = (ticks - 1) // 10 + 1  # one frame at reset, then every 10th control tick
    assert rows("/camera/image") == frames
    assert rows("/scalars/speed_mps") == ticks - 1
