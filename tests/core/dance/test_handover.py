"""A pre-flight verdict is taken only for exactly the inputs it was computed from."""

from __future__ import annotations

import dataclasses

import numpy as np

from xsarm_twist.core.dance import check_dance_on_arm, default_servo, load_dance, parse_dance
from xsarm_twist.core.dance.handover import check_start
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.resources import data_path


def _dance():
    return parse_dance({"joints": ["elbow"], "segments": [{"duration": 1, "velocity": [-0.5]}]})


def test_the_verdict_is_check_dance_on_arm_on_the_same_inputs():
    model = px100_model()
    dance = load_dance(data_path("dances", "handout.yaml"), joint_names=model.joint_names)
    c = check_start(dance, model, SLEEP_POSITIONS, servo=default_servo())
    direct = check_dance_on_arm(dance, model, SLEEP_POSITIONS, servo=default_servo())
    assert c.verdict.accepted == direct.accepted
    np.testing.assert_array_equal(c.verdict.prediction.q, direct.prediction.q)
    np.testing.assert_array_equal(c.verdict.prediction.qdot_cmd, direct.prediction.qdot_cmd)
    assert c.verdict.closest_straight_arm.distance == direct.closest_straight_arm.distance
    assert c.verdict.message == direct.message


def test_any_other_input_is_not_covered():
    model, dance, servo = px100_model(), _dance(), default_servo()
    c = check_start(dance, model, SLEEP_POSITIONS, servo=servo)
    assert c.applies_to(dance, model, np.array(SLEEP_POSITIONS), servo=default_servo())
    nudged = np.array(SLEEP_POSITIONS)
    nudged[2] = np.nextafter(nudged[2], 2.0)  # one ulp: another start, another computation
    assert not c.applies_to(dance, model, nudged, servo=servo)
    assert not c.applies_to(_dance(), model, SLEEP_POSITIONS, servo=servo)  # equal text, another object
    assert not c.applies_to(dance, model, SLEEP_POSITIONS, servo=default_servo(200))
    assert not c.applies_to(dance, model, SLEEP_POSITIONS, servo=None)
    assert not c.applies_to(dance, model, SLEEP_POSITIONS, servo=servo, margin=0.06)
    assert not c.applies_to(dance, model, SLEEP_POSITIONS, servo=servo, compensate_servo=False)
    assert not c.applies_to(dance, dataclasses.replace(model), SLEEP_POSITIONS, servo=servo)
    assert not c.applies_to(dance, model, SLEEP_POSITIONS[:3], servo=servo)
