"""Random dances × random faults on the servo model: the commander never lets a joint reach the
margin of a stop, and its outcome names the fault that was injected.

Each case draws a dance of joint segments (seeded), keeps it only if the pre-flight check accepts
it from the sleep pose, and injects one fault at a random instant of the dance: frozen joint
states, a gap in them, a jump, a mode change by another client, another publisher, a stall of
the commander (with the arm's 0.5 s command timeout), or a restarted driver. The oracle is the
servo model's true positions (tests/core/dance/session_harness.py), never what the session says.
"""

from __future__ import annotations

import numpy as np
import pytest
from session_harness import Harness

from xsarm_twist.core import contract
from xsarm_twist.core.dance import DanceError, check_dance_on_arm, default_servo, parse_dance_text
from xsarm_twist.core.dance.session import Fault, Outcome
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model

MODEL = px100_model()
FAULTS = ("freeze", "gap", "jump", "mode", "intruder", "stall", "restart")
#: The faults the session may name for each injection (a mode change can show first as a joint
#: that does not follow; a restart as a jump of the positions or a new publisher).
NAMED = {
    "freeze": {Fault.FROZEN},
    "gap": {Fault.GAP},
    "jump": {Fault.JUMP},
    "mode": {Fault.MODE},
    "intruder": {Fault.INTRUDER},
    "stall": {Fault.STALL},
    "restart": {Fault.RESTART, Fault.JUMP, Fault.CLOCK_BACK},
}


def random_dance(rng: np.random.Generator):
    """A dance the pre-flight check accepts from the sleep pose: 2-3 segments of constant joint
    velocities, each moving at least one joint at 0.3 rad/s or more."""
    for _ in range(200):
        lines = []
        for k in range(int(rng.integers(2, 4))):
            v = rng.uniform(-0.8, 0.8, 4)
            v[int(rng.integers(4))] = rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 0.8)
            lines.append(f"  - {{name: s{k}, duration: {rng.uniform(0.8, 2.0):.2f}, "
                         f"velocity: [{', '.join(f'{x:.3f}' for x in v)}]}}\n")
        text = "name: random\njoints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n" + "".join(lines)
        dance = parse_dance_text(text, joint_names=MODEL.joint_names)
        try:
            check_dance_on_arm(dance, MODEL, SLEEP_POSITIONS, servo=default_servo()).raise_if_refused()
        except DanceError:
            continue
        return dance
    raise AssertionError("no acceptable random dance in 200 draws")


def inject(h: Harness, fault: str, rng: np.random.Generator) -> None:
    if fault == "freeze":
        h.frozen_q = h.bank.read().positions[:4].copy()
    elif fault == "gap":
        h.silent = True
        h.run(float(rng.uniform(0.3, 0.8)))
        h.silent = False
    elif fault == "jump":
        h.jump = np.zeros(4)
        h.jump[int(rng.integers(4))] = rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.5)
    elif fault == "mode":
        h.set_mode("position")
    elif fault == "intruder":
        h.intruder_name = "/lab/teleop"
    elif fault == "stall":
        h.stalled = True
        h.run(float(rng.uniform(0.45, 0.9)))
        h.stalled = False
    elif fault == "restart":
        h.restart_driver()


CASES = [(seed, fault) for seed in range(2) for fault in FAULTS]


@pytest.mark.parametrize("seed, fault", CASES, ids=[f"{f}-{s}" for s, f in CASES])
def test_no_fault_steers_the_arm_into_a_stop_and_the_outcome_names_it(seed, fault):
    rng = np.random.default_rng([20261221, seed, FAULTS.index(fault)])
    dance = random_dance(rng)
    h = Harness(dance, command_timeout_s=contract.ARM_COMMAND_TIMEOUT_S)
    assert h.run(5.0, until=lambda: h.session.state.value == "running"), h.session.refusal
    h.run(float(rng.uniform(0.3, dance.duration - 0.8)))
    inject(h, fault, rng)
    h.run_to_end()
    h.run(1.0)  # the servos ramp down

    d, joint = h.closest_to_a_limit()
    assert d > contract.LIMIT_MARGIN_RAD, f"{fault}: {joint} came within {d:.4f} rad of its stop"
    assert h.session.outcome is Outcome.ABORTED, (fault, h.session.outcome, h.session.problems)
    assert set(h.session.faults) & NAMED[fault], (fault, h.session.faults, h.session.problems)
    if fault != "mode":  # in position mode the arm holds its last goal, still
        assert np.all(h.bank.true_velocities()[:4] == 0.0), "the arm is still moving"
