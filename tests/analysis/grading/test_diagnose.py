"""The diagnosis recovers exactly the pitfalls planted in a synthetic node, alone and in random sets.

The node of :mod:`tests.analysis.grading.synthetic` is an independent, per-sample implementation of
a student's computation; the grader sees only its inputs and its two output streams.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.analysis.grading.synthetic import session
from xsarm_twist.analysis.grading.diagnose import (
    FACTOR,
    FLOOR,
    GT_PITFALLS,
    INCOMPATIBLE,
    JACOBIAN_PITFALLS,
    MASKED,
    decide,
    fit_ground_truth,
    fit_jacobian,
)
from xsarm_twist.analysis.grading.reference import JointTruth
from xsarm_twist.core.model import px100_model


def _diagnose(inp):
    truth = JointTruth(inp.truth_ns, inp.truth_q, inp.truth_qdot, px100_model())
    return decide(fit_ground_truth(inp, truth)), decide(fit_jacobian(inp, truth))


def _random_set(rng, names, most):
    while True:
        k = int(rng.integers(0, most + 1))
        chosen = frozenset(rng.choice(names, size=k, replace=False).tolist()) if k else frozenset()
        if not any(bad <= chosen for bad in INCOMPATIBLE + MASKED):
            return chosen


def test_clean_node_has_no_pitfall_and_the_correct_model_fits():
    gt, jac = _diagnose(session())
    assert gt.found == () and jac.found == ()
    assert gt.explained and jac.explained
    assert gt.residual_correct < 1e-9 and jac.residual_correct < 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_random_planted_combinations_are_recovered_exactly(seed):
    rng = np.random.default_rng(1000 + seed)
    planted_gt = _random_set(rng, list(GT_PITFALLS), 3)
    planted_j = _random_set(rng, list(JACOBIAN_PITFALLS), 3)
    stuck = bool(rng.integers(0, 2))
    gt, jac = _diagnose(session(planted_gt, planted_j, seed=seed, stuck=stuck))
    assert set(gt.found) == planted_gt, (planted_gt, gt)
    expected_j = planted_j
    if stuck and "joint_state_mapping" in planted_j and "commanded_qdot" not in planted_j:
        # q and q̇ stuck at zero: the node's Jacobian twist is zero, whatever else it does to it
        expected_j = {"joint_state_mapping"}
    assert set(jac.found) == expected_j, (planted_j, stuck, jac)
    for d in (gt, jac):
        assert d.explained and d.residual_found <= FLOOR
        for h, r_without in d.without.items():  # the rule, as stated: each one lowers the residual FACTOR×
            assert r_without >= FACTOR * d.residual_found, (h, d)


def test_a_series_no_hypothesis_explains_is_reported_as_unexplained():
    inp = session()
    out = inp.outputs
    rng = np.random.default_rng(7)
    noisy = type(out)(out.gt_log_ns, out.gt + rng.normal(0, 0.3, out.gt.shape), out.err_log_ns, out.err)
    gt, _ = _diagnose(type(inp)(**{**inp.__dict__, "outputs": noisy}))
    assert gt.found == () and not gt.explained and gt.residual_found > FLOOR
