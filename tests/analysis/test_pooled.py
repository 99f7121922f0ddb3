"""Pooling runs' overall metrics: the same as one series made of all their comparisons."""

from __future__ import annotations

import numpy as np
import pytest

from xsarm_twist.analysis.analyze import pooled_overall


def _overall(err: np.ndarray, twist: np.ndarray) -> dict:
    """Overall metrics of (N, 3) angular error and twist samples, the way a run reports them."""
    rms = lambda x: float(np.sqrt(np.mean(np.sum(x * x, axis=1))))  # noqa: E731
    o = {"samples": len(err)}
    for part in ("angular", "linear"):
        o[f"rms_error_{part}"] = rms(err)
        o[f"rms_twist_{part}"] = rms(twist)
        o[f"max_error_{part}"] = float(np.linalg.norm(err, axis=1).max())
        o[f"relative_error_{part}"] = o[f"rms_error_{part}"] / o[f"rms_twist_{part}"]
    return o


def test_pooling_equals_the_concatenated_series():
    rng = np.random.default_rng(7)
    runs = [(rng.normal(0, s, (n, 3)), rng.normal(0, 1, (n, 3))) for n, s in ((40, 1e-3), (7, 5e-3), (120, 2e-4))]
    pooled = pooled_overall([_overall(e, t) for e, t in runs])
    whole = _overall(np.vstack([e for e, _ in runs]), np.vstack([t for _, t in runs]))
    assert pooled["samples"] == whole["samples"] == 167 and pooled["runs"] == 3
    for k, v in whole.items():
        if k != "samples":
            assert pooled[k] == pytest.approx(v, rel=1e-12), k


def test_still_runs_and_empty_runs():
    still = {"samples": 10, "rms_error_angular": 1e-9, "rms_twist_angular": 1e-6, "max_error_angular": 2e-9,
             "rms_error_linear": 1e-9, "rms_twist_linear": 1e-7, "max_error_linear": 2e-9,
             "relative_error_angular": None, "relative_error_linear": None}
    empty = {"samples": 0, "rms_error_angular": None, "rms_twist_angular": None, "rms_error_linear": None,
             "rms_twist_linear": None}
    p = pooled_overall([still, empty])
    assert p["samples"] == 10 and p["runs"] == 2
    assert p["relative_error_angular"] is None and p["relative_error_linear"] is None
    assert p["rms_error_angular"] == pytest.approx(1e-9)
    with pytest.raises(ValueError, match="no runs"):
        pooled_overall([])


def test_one_pass_replay_equals_a_replay_per_estimator(demo_run):
    """replay_many shares one TF graph between the estimators; each series must equal its own replay."""
    from xsarm_twist.analysis.analyze import replay_many
    from xsarm_twist.analysis.evaluate import events_from_recording, replay
    from xsarm_twist.analysis.recording import read_recording
    from xsarm_twist.core.estimators import ESTIMATORS
    from xsarm_twist.core.model import px100_model

    model = px100_model()
    rec = read_recording(demo_run / "run.mcap")
    events = events_from_recording(rec, model)
    many = replay_many(events, model, list(ESTIMATORS), "positions")
    assert list(many) == list(ESTIMATORS)
    for name in ESTIMATORS:
        one = replay(events, model, name, "positions")
        assert len(one) == len(many[name]) > 100, name
        np.testing.assert_array_equal(many[name].stamps_ns, one.stamps_ns)
        np.testing.assert_array_equal(many[name].V_measured, one.V_measured)
        np.testing.assert_array_equal(many[name].V_jacobian, one.V_jacobian)
