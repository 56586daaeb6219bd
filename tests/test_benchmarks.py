"""Every script in ``benchmarks/`` still runs as the docs tell a user to run it, on small inputs.

The docs quote figures these scripts print, so a kernel signature change that breaks one should fail
here rather than at the next measurement. Each runs in its own process (``python -m benchmarks.X``):
tests import the package only (``test_floors``). The timing benchmarks' figures are not checked
(the machine is shared); what is checked is that each finishes and prints its table.
``benchmarks.speed`` is ``tmav bench`` (``test_cli``); ``benchmarks.cache_bits`` has its own test
(``tests/physics/test_cache_bits.py``).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (module and arguments, a line fragment its output must hold)
RUNS = [
    (["lanes", "--quick"], "whole ROS2 step"),
    (["statics"], "worst unbalanced node force"),
    (["trajectory_digest", "--steps", "5"], "FreeHover-v0"),
    (["winch_speed", "--quick", "--physics", "--sizes", "8"], "physics alone"),
    (["winch_speed", "--quick", "--slack", "--sizes", "8"], "drum speed 10/50/90 %"),
    (["vector_scaling", "--quick"], "1024"),
    (["render_fps"], "render_mode='rgb_array'"),
    (["accuracy", "--quick", "--cases", "taut"], "meets"),
    (["free_flight_bound", "--episodes", "1"], "lower bound"),
    (["free_flight_mpc", "--episodes", "1"], "test seeds"),
    (["free_flight_tuning", "--episodes", "1"], "the paper's law"),
    (["tethered_headroom", "--episodes", "1"], "wind_rejection"),
    (["takeoff_ramp", "--episodes", "2"], "tension"),
    (["first_run"], "warm"),
]


@pytest.mark.slow
@pytest.mark.parametrize("args, expected", RUNS, ids=[" ".join(a) for a, _ in RUNS])
def test_benchmark_runs(args, expected):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-m", f"benchmarks.{args[0]}", *args[1:]], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert expected in proc.stdout, proc.stdout[-3000:]
