"""Interrupted and resumed = uninterrupted, for every scene (issue 17).

Each scene runs (fast preset, figures and companion runs on) once without interruption and
twice interrupted by a real signal from outside — SIGINT during the main run and SIGTERM during
a later part of the job (a companion run where the scene has one) — then resumed with
``ngsgel run SCENE --resume OUT``. The two folders must hold the same files with the same
contents: series.csv and every figure's data byte for byte, the figures themselves, the VTK
frames, and summary.json up to the run-time fields (wall/CPU seconds and the number of resumes,
which must count the segments); the .pvd time stamps strictly increase.
"""
import json
import signal
import subprocess
import sys
import time

import pytest

from _runs import command, rows as count_rows, same_outputs

pytestmark = pytest.mark.slow

# scene -> (extra settings, [(signal, file whose rows we watch, rows before the signal)])
CASES = {
    "constrained": (["figures=true"], [("SIGINT", "series.csv", 40),
                                        ("SIGTERM", "runs/fig9_200mM_d0.01_nocross/series.csv",
                                         20)]),
    "axon": (["figures=true", "reference=false"], [("SIGINT", "series.csv", 30),
                                 ("SIGTERM", "runs/no_cross/series.csv", 20)]),
    "cylinder": ([], [("SIGINT", "series.csv", 20), ("SIGTERM", "series.csv", 80)]),
    "beam": (["figures=true"], [("SIGINT", "series.csv", 30),
                                 ("SIGTERM", "runs/no_cross/series.csv", 20)]),
}


def _interrupted(scene, out, sets, sig, watch, rows):
    """Run, send ``sig`` once ``watch`` has ``rows`` rows, then resume to the end."""
    proc = subprocess.Popen(command(scene, out, sets), stderr=subprocess.PIPE, text=True)
    while proc.poll() is None and count_rows(out / watch) < rows:
        time.sleep(0.005)
    sent = proc.poll() is None
    if sent:
        proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=600)
    assert sent, f"{scene} ended before {watch} had {rows} rows: choose an earlier point"
    assert proc.returncode == 128 + getattr(signal, sig), err
    assert f"resume with ngsgel run {scene} --resume {out}" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "--resume" in summary["resume"]
    resumed = subprocess.run([sys.executable, "-m", "ngsgel", "run", scene, "--resume", str(out),
                              "--quiet"], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr


@pytest.mark.parametrize("scene", list(CASES))
def test_resumed_equals_uninterrupted(scene, tmp_path):
    sets, points = CASES[scene]
    full = tmp_path / "full"
    done = subprocess.run(command(scene, full, sets), capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr
    assert json.loads((full / "summary.json").read_text())["status"] == "finished"
    for k, (sig, watch, rows) in enumerate(points):
        out = tmp_path / f"interrupted{k}"
        _interrupted(scene, out, sets, sig, watch, rows)
        same_outputs(full, out)
