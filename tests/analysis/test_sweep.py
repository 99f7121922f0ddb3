"""The rate sweep recovers each estimator's order: 1 for the classroom formula, 2 for the log."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.analysis.helpers import png_size, run_cli
from xsarm_twist.analysis.plots import HEIGHT_PX, WIDTH_PX
from xsarm_twist.analysis.sweep import _servo_positions, default_motion, fit_slope, run_sweep
from xsarm_twist.core.model import px100_model

RATES = (20.0, 40.0, 80.0)


@pytest.fixture(scope="module")
def sweep():
    return run_sweep(RATES, ("log_midpoint", "classroom", "central"), duration_s=2.0)


def test_slopes_are_the_orders(sweep):
    assert sweep.slopes["classroom"] == pytest.approx(1.0, abs=0.2)
    assert sweep.slopes["log_midpoint"] == pytest.approx(2.0, abs=0.2)
    assert sweep.slopes["central"] == pytest.approx(2.0, abs=0.2)
    for part in (sweep.slopes_angular, sweep.slopes_linear):
        assert part["classroom"] == pytest.approx(1.0, abs=0.2) and part["log_midpoint"] == pytest.approx(2.0, abs=0.2)


def test_errors_have_the_predicted_size(sweep):
    # Taylor: a first difference stamped at the end errs by ≈ (dt/2)|V̇|, the log at the midpoint by O(dt²)
    for r in sweep.table("classroom"):
        lm = next(x for x in sweep.table("log_midpoint") if x.rate_hz == r.rate_hz)
        assert lm.rms_error_relative < 0.1 * r.rms_error_relative
        assert 0.005 < r.rms_error_relative < 0.5
    assert [r.samples for r in sweep.table("log_midpoint")] == [40, 80, 160]


def test_servo_model_reproduces_the_analytic_motion():
    # the sweep's premise: exact mean velocities per command step leave no integration error
    model, motion = px100_model(), default_motion()
    q = _servo_positions(model, motion, 25.0, 1.0)
    np.testing.assert_allclose(q, motion.q(np.arange(q.shape[0]) / 25.0), atol=1e-12)


def test_fit_slope():
    dt = np.array([0.1, 0.05, 0.02])
    assert fit_slope(dt, 3.0 * dt**2) == pytest.approx(2.0)
    assert np.isnan(fit_slope([0.1], [1.0]))


def test_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown estimator"):
        run_sweep((10, 20), ("nope",))
    with pytest.raises(ValueError, match="fewer than 4 samples"):
        run_sweep((1, 2), duration_s=1.0)


def test_sweep_command(capsys, tmp_path):
    code, out, err = run_cli(capsys, "sweep", "--rates", "20,40,80", "--duration", 2, "--estimators",
                             "log_midpoint,classroom", "--json", "--out", tmp_path)
    assert code == 0
    assert err.count("xsarm-twist sweep: ") == 3  # one progress line per rate, on stderr
    r = json.loads(out)
    assert set(r["slopes"]) == {"log_midpoint", "classroom"}
    assert r["slopes"]["classroom"] == pytest.approx(1.0, abs=0.2)
    assert r["slopes"]["log_midpoint"] == pytest.approx(2.0, abs=0.2)
    assert len(r["table"]) == 6 and {"rate_hz", "rms_error_angular", "rms_error_linear"} <= set(r["table"][0])
    assert png_size((tmp_path / "sweep.png").read_bytes()) == (WIDTH_PX, HEIGHT_PX)
    assert json.loads((tmp_path / "sweep.json").read_text())["slopes"] == r["slopes"]
    code, out, _ = run_cli(capsys, "sweep", "--rates", "20,40", "--duration", 1)
    assert code == 0 and "slope" in out and "classroom" in out
    code, _, err = run_cli(capsys, "sweep", "--estimators", "bogus")
    assert code == 2 and "choose from" in err
    code, _, err = run_cli(capsys, "sweep", "--rates", "10")
    assert code == 2 and "at least two rates" in err


def test_rates_and_estimators_take_spaces_or_commas(capsys):
    """`--rates 10 100` (as --q takes its values) and `--rates 10,100` are the same sweep."""
    spaced = run_cli(capsys, "sweep", "--rates", "20", "40", "--duration", 1, "--estimators", "classroom",
                     "log_midpoint", "--json")
    commas = run_cli(capsys, "sweep", "--rates", "20,40", "--duration", 1, "--estimators", "classroom,log_midpoint",
                     "--json")
    assert spaced[0] == commas[0] == 0
    a, b = json.loads(spaced[1]), json.loads(commas[1])
    assert a["rates_hz"] == b["rates_hz"] == [20.0, 40.0] and a["slopes"] == b["slopes"]
    code, _, err = run_cli(capsys, "sweep", "--rates", "10", "abc")
    assert code == 2 and "'abc' is not a rate" in err and "Traceback" not in err
    code, _, err = run_cli(capsys, "sweep", "--rates", "10", "10")
    assert code == 2 and "at least two rates" in err and err.count("\n") == 1
