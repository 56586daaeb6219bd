"""The integrator against a Radau reference of the same model (tmav_gym.reference.radau), 10 s of
9 m/s 0.5 Hz X wind per case. The bars are the project's: taut 1 mm / 2 % tension RMS;
slack-and-snap 1 cm / 5 % of the 20 ms force. The default 2 ms step must meet the taut bar;
the accurate mode must meet all of them."""

import numpy as np
import pytest

from tmav_gym.reference.radau import BARS, CASES, compare, reference_run, scheme_run

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def references():
    return {case: reference_run(case, 10.0) for case in CASES}


@pytest.mark.parametrize("case", list(CASES))
def test_accurate_mode_meets_the_bars(references, case):
    m = compare(scheme_run(case, 10.0, "accurate"), references[case])
    for key, bar in BARS[case].items():
        assert m[key] <= bar, (case, key, m)


def test_default_step_meets_the_taut_bar(references):
    m = compare(scheme_run("taut", 10.0, "fixed"), references["taut"])
    for key, bar in BARS["taut"].items():
        assert m[key] <= bar, m


def test_second_order_convergence_on_the_taut_tether(references):
    errors = [compare(scheme_run("taut", 10.0, "fixed", h), references["taut"])["max_position_error_mm"]
              for h in (2e-3, 1e-3, 5e-4)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.7), (errors, orders)
