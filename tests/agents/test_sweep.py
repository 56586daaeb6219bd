"""``tmav sweep``: the seed of each trial reaches its run, and a 2-trial local Ray sweep of a tiny
config trains both and gathers them into one table and CSV."""

from __future__ import annotations

import csv
import json
import sys

import pytest

from agents import cli
from agents.sweep import config_for_seed, seed_summary

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TINY = (
    "# a tiny run\n[env]\ntethered = true\naction_mode = \"residual\"\n"
    "[ppo]\nnum_envs = 4\nn_steps = 64\nbatch_size = 256\nn_epochs = 1\n"
    "[run]\nseed = 7  # replaced per trial\neval_every = 256\neval_episodes = 2\ncheckpoint_every = 256\n"
)


def test_the_trial_seed_replaces_the_config_s_and_keeps_the_rest():
    text = config_for_seed(TINY, 3)
    cfg = tomllib.loads(text)
    assert cfg["run"]["seed"] == 3 and cfg["run"]["eval_every"] == 256 and cfg["ppo"]["num_envs"] == 4
    assert "# a tiny run" in text and "seed = 7" not in text
    without_run = TINY.partition("[run]")[0]
    assert tomllib.loads(config_for_seed(without_run, 5))["run"] == {"seed": 5}


def test_seed_summary_is_mean_and_sample_spread_over_seeds():
    rows = [{"config": "a", "validation_rms": v, "base_rms": 0.02} for v in (0.01, 0.02, 0.03)]
    rows.append({"config": "b", "seed": 0, "error": "boom"})
    a, b = seed_summary(rows)
    assert a["seeds"] == 3 and a["validation_rms_mean"] == pytest.approx(0.02)
    assert a["validation_rms_std"] == pytest.approx(0.01)
    assert b["seeds"] == 0


def test_a_two_trial_local_sweep_trains_both_seeds_and_gathers_them(tmp_path, capsys):
    config = tmp_path / "train_tiny.toml"
    config.write_text(TINY)
    out = tmp_path / "sweep"
    code = cli.main(["sweep", str(config), "--seeds", "0", "1", "--out", str(out), "--timesteps", "512"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["seed"]) for r in rows] == [0, 1] and not any(r["error"] for r in rows)
    for r in rows:
        record = json.loads((out / f"tiny_s{r['seed']}" / "record.json").read_text())
        assert record["seed"] == int(r["seed"]) and record["timesteps"] >= 512
        assert float(r["validation_rms"]) == record["evaluations"][-1]["rms_mean"]
        assert float(r["base_rms"]) == record["validation"]["paper_rms_mean"]
    # two seeds are two different trainings
    assert rows[0]["validation_rms"] != rows[1]["validation_rms"]
    assert f"{config}: 2 seeds, validation RMS" in printed
