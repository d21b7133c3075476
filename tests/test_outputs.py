"""What the commands print and draw: progress lines (terminal and log), --quiet, the phase
boundary of Fig. 10 and --help text (issue 17, points 4, 5 and 7)."""
import io
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from ngsgel.observers import Progress

from conftest import column_simulation


class _Tty(io.StringIO):
    def isatty(self):
        return True


def _progress_run(stream, tmp_path):
    sim = column_simulation(tmp_path, probes={"u_top": lambda s: s.u(s.mesh(1.0))},
                            observers=[Progress(stream, interval=0.0)], name="col")
    sim.run(10.0)
    return sim


def test_progress_in_a_log_is_lines_without_carriage_returns(tmp_path):
    log = io.StringIO()
    _progress_run(log, tmp_path)
    text = log.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) > 3 and all(l.startswith("col: ") for l in lines)
    # toward the protocol's end: the fraction grows and the last line is the end
    fracs = [float(re.match(r"col: +([\d.]+) %", l).group(1)) for l in lines]
    assert fracs == sorted(fracs) and fracs[-1] == 100.0


def test_progress_on_a_terminal_updates_one_line(tmp_path):
    tty = _Tty()
    _progress_run(tty, tmp_path)
    text = tty.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n") and text.count("\r") >= 1


@pytest.mark.slow
def test_cli_progress_and_quiet(tmp_path):
    """`ngsgel run ... 2> log`: lines, no carriage returns, the equilibrium test's progress;
    --quiet: nothing at all."""
    cmd = [sys.executable, "-m", "ngsgel", "run", "constrained", "--preset", "fast"]
    loud = subprocess.run(cmd + ["--out", str(tmp_path / "a")], capture_output=True, text=True)
    assert loud.returncode == 0, loud.stderr
    assert "\r" not in loud.stderr and "\r" not in loud.stdout
    last = [l for l in loud.stderr.splitlines() if l.startswith("constrained:")][-1]
    assert "100.0 %" in last
    quiet = subprocess.run(cmd + ["--out", str(tmp_path / "b"), "--quiet"], capture_output=True,
                           text=True)
    assert quiet.returncode == 0 and quiet.stdout == "" and quiet.stderr == ""


def test_phase_boundary_is_where_max_swell_crosses_the_threshold():
    """On a grid with max_swell = f(c, d) known, the drawn boundary lies on f = 1e-3."""
    from ngsgel.scenes.constrained import SWELL_THRESHOLD, phase_boundary
    rows = []
    for c in np.logspace(1, np.log10(300), 6):
        for d in np.logspace(-3, 0, 5):
            # swelling grows with salt and falls with d: boundary log10 d = log10 c − 3.5
            s = 1e-3 * 10 ** (np.log10(c) - 3.5 - np.log10(d))
            rows.append({"c_ion_mM": c, "d": d, "cross_diffusion": True,
                         "max_swell": s, "nonmonotonic": s > SWELL_THRESHOLD})
    segs = phase_boundary(rows, True)
    assert segs
    for seg in segs:
        c, d = np.array(seg).T
        # linear interpolation of max_swell between grid points: on the line to 20 %
        assert np.allclose(np.log10(d), np.log10(c) - 3.5, atol=0.35)
    assert phase_boundary(rows, False) == []


@pytest.mark.parametrize("command", [[], ["run"], ["phase-diagram"], ["equilibrium"], ["list"],
                                     ["bench"], ["stress"], ["fit", "kinetics"]])
def test_help_is_plain_text_and_describes_options(command):
    out = subprocess.run([sys.executable, "-m", "ngsgel"] + command + ["--help"],
                         capture_output=True, text=True)
    assert out.returncode == 0
    assert "``" not in out.stdout and ":class:" not in out.stdout and ":func:" not in out.stdout
    # every option has a description: no option line stands alone
    lines = out.stdout.splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"^  (-\S+)(?:, --\S+)?(?: [A-Z_=]+)?$", line)
        if m and m.group(1) not in ("-h",):
            nxt = lines[i + 1] if i + 1 < len(lines) else ""
            assert nxt.startswith(" " * 10) and nxt.strip(), (command, line)
