"""``tmav evaluate``: a saved policy runs in the configuration it was trained for; asked for another,
or given a path that is no policy, an unreadable model or no stable-baselines3, it answers in one
line with exit code 2."""

from __future__ import annotations

import json
import shutil
import sys

import pytest

from agents.evaluate import SHIPPED
from agents import cli

TETHERED = str(SHIPPED / "residual_tethered")
QUICK = ["--paper-episodes", "1", "--random-episodes", "1"]


def tmav_evaluate(tmp_path, *args) -> int:
    return cli.main(["evaluate", *args, *QUICK, "--out", str(tmp_path / "evaluate")])


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.replace(cli.FIRST_COMPILE_NOTICE, "").strip()  # a first run says it compiles
    assert err.startswith("tmav evaluate: ") and "\n" not in err, err
    return err


@pytest.mark.parametrize("policies, configs", [([TETHERED], ["free"]), (["paper", TETHERED], ["free", "tethered"])])
def test_a_policy_asked_for_a_configuration_it_was_not_trained_for_is_refused(tmp_path, capsys, policies, configs):
    assert tmav_evaluate(tmp_path, "--policies", *policies, "--configs", *configs) == 2
    err = one_line_error(capsys)
    assert "residual_tethered" in err and "trained tethered" in err and "free" in err
    assert not (tmp_path / "evaluate").exists()


def test_without_configs_a_named_policy_runs_in_its_own(tmp_path, capsys):
    assert tmav_evaluate(tmp_path, "--policies", "paper", TETHERED, "--json") == 0
    results = json.loads(capsys.readouterr().out)["results"]
    assert {(r["policy"], r["config"]) for r in results} == {
        ("paper", "free"), ("paper", "tethered"), ("residual_tethered", "tethered")}


def test_nothing_to_evaluate_is_a_usage_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        tmav_evaluate(tmp_path, "--policies")
    assert exc.value.code == 2


def test_a_missing_or_unreadable_policy_is_one_line(tmp_path, capsys):
    assert tmav_evaluate(tmp_path, "--policies", str(tmp_path / "no_such_policy")) == 2
    assert "no_such_policy" in one_line_error(capsys)
    broken = tmp_path / "broken"
    shutil.copytree(TETHERED, broken)
    (broken / "model.zip").write_bytes(b"not a zip")
    assert tmav_evaluate(tmp_path, "--policies", str(broken)) == 2
    assert "model.zip" in one_line_error(capsys)


def test_a_missing_train_extra_is_named(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import stable_baselines3 fails
    assert tmav_evaluate(tmp_path, "--policies", TETHERED) == 2
    assert "pip install 'tmav-gym[train]'" in one_line_error(capsys)
