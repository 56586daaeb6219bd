"""The ``tmav`` command (``agents.cli``): a first run that compiles is announced; ``tmav bench`` runs."""

import pytest

from agents import cli


def test_a_first_run_is_announced_until_the_entry_kernel_is_cached(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not cli.kernels_compiled("evaluate")
    assert not cli.kernels_compiled("reproduce")
    assert cli.kernels_compiled("no-such-command")
    with pytest.raises(SystemExit):  # help alone compiles nothing: no notice
        cli.main(["evaluate", "--help"])
    assert cli.FIRST_COMPILE_NOTICE not in capsys.readouterr().err
    monkeypatch.setattr(cli, "_delegate", lambda name, rest: 0)  # the command itself is not run
    assert cli.main(["evaluate"]) == 0
    assert cli.FIRST_COMPILE_NOTICE in capsys.readouterr().err
    # under NUMBA_CACHE_DIR numba keeps one folder per source folder; the entry kernel's index is enough
    index = tmp_path / "envs_c2f8e3f3a573a4b2" / "_kernels.step_block-344.py311.nbi"
    index.parent.mkdir(parents=True)
    index.touch()
    assert cli.kernels_compiled("evaluate") and cli.kernels_compiled("train")
    assert not cli.kernels_compiled("reproduce")
    assert cli.main(["evaluate"]) == 0
    assert cli.FIRST_COMPILE_NOTICE not in capsys.readouterr().err


@pytest.mark.slow
def test_tmav_bench_prints_every_figure():
    """``tmav bench`` (benchmarks/speed.py) runs as a user runs it and reports positive figures."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "agents.cli", "bench", "--quick", "--json", "--num-envs", "4"],
                         capture_output=True, text=True, check=True, timeout=900).stdout
    res = json.loads(out)
    for key in ("sim_realtime_factor", "sim_realtime_factor_accurate", "sim_realtime_factor_free", "import_seconds",
                "env_steps_per_s", "vec_env_steps_per_s", "env_kernel_us", "vec_kernel_ms"):
        assert res[key] > 0, key
    assert res["num_envs"] == 4 and res["machine"]["cores"] >= 1
