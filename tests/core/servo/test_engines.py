"""The integration engines (xsarm_twist.core.servo.engines) on their own, and how the bank uses them.

Oracles: q0 + v·t (exact), q0 + v/rate per tick whatever dt (xs_sdk_sim.py's nominal period).
"""

from __future__ import annotations

import ast
import inspect

import pytest

from xsarm_twist.core.servo import bank as servo
from xsarm_twist.core.servo import engines, motion, profiles, servo_state
from xsarm_twist.core.servo.engines import ExactEngine, NominalEngine, make_engine
from xsarm_twist.core.servo.profiles import PROFILES, get_profile
from xsarm_twist.core.servo.servo_state import JointSpec, ServoState

EXACT = 1e-12


def joint(q0=0.0, mode="velocity"):
    s = ServoState(JointSpec("waist", -3.0, 3.0, 3.14), q0)
    s.mode = mode
    return {"waist": s}


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_make_engine_follows_nominal_integration(name):
    engine = make_engine(get_profile(name))
    assert isinstance(engine, NominalEngine if PROFILES[name].nominal_integration else ExactEngine)
    assert engine.profile is not None and engine.profile.name == name


def test_the_bank_never_branches_on_the_integration_mode():
    """Only make_engine reads nominal_integration; the bank delegates to its engine object."""
    tree = ast.parse(inspect.getsource(servo))
    reads = [n for n in ast.walk(tree) if isinstance(n, ast.Attribute) and n.attr == "nominal_integration"]
    assert reads == []
    src = ast.parse(inspect.getsource(engines))
    readers = [
        f.name for f in ast.walk(src) if isinstance(f, ast.FunctionDef)
        and any(isinstance(n, ast.Attribute) and n.attr == "nominal_integration" for n in ast.walk(f))
    ]
    assert readers == ["make_engine"]


def test_exact_engine_integrates_in_closed_form_and_ignores_goals_without_torque():
    eng = ExactEngine(get_profile("ideal"))
    js = joint(0.5)
    eng.command(js["waist"], 0.25, 0.0)
    assert eng.advance(js, 0.0, 2.0) == []
    assert eng.state(js["waist"], 2.0) == pytest.approx((0.5 + 0.25 * 2.0, 0.25), abs=EXACT)
    eng.set_torque(js["waist"], False, 2.0)
    eng.command(js["waist"], 1.0, 2.0)
    assert eng.state(js["waist"], 3.0) == pytest.approx((1.0, 0.0), abs=EXACT)  # held still


def test_exact_engine_reports_one_stop_at_the_exact_instant():
    eng = ExactEngine(get_profile("ideal"))
    js = joint(2.0)
    eng.command(js["waist"], 0.5, 0.0)
    (event,) = eng.advance(js, 0.0, 4.0)
    assert (event.joint, event.limit, event.position) == ("waist", "upper", 3.0)
    assert event.time == pytest.approx(2.0, abs=EXACT)
    assert eng.advance(js, 4.0, 5.0) == []  # resting against the stop is not a new contact


def test_nominal_engine_ticks_the_nominal_period_whatever_dt():
    eng = NominalEngine(get_profile("interbotix-sim"))
    js = joint(0.0)
    eng.command(js["waist"], 0.3, 0.0)
    for dt in (0.001, 0.5, 0.0):
        eng.advance(js, 0.0, dt)
    q, v = eng.state(js["waist"], 123.0)
    assert q == pytest.approx(3 * 0.3 / 30.0, abs=EXACT) and v == pytest.approx(0.3, abs=EXACT)


def test_nominal_engine_torque_and_reboot_only_record_the_flag():
    eng = NominalEngine(get_profile("interbotix-sim"))
    js = joint(0.0)
    eng.command(js["waist"], 0.3, 0.0)
    eng.set_torque(js["waist"], False, 0.0)
    eng.command(js["waist"], 0.6, 0.0)  # xs_sdk_sim.py takes goals with torque off
    eng.advance(js, 0.0, 1.0 / 30.0)
    assert js["waist"].torque is False and js["waist"].q == pytest.approx(0.6 / 30.0, abs=EXACT)
    eng.reboot(js["waist"], True, 0.0, servo_state.RAM_RESET)
    assert js["waist"].torque is True and js["waist"].vel_goal == 0.6


def test_servo_re_exports_the_split_modules():
    """``xsarm_twist.core.servo.bank`` keeps every public name, the same objects as the new modules'."""
    for name in servo.__all__:
        obj = getattr(servo, name)
        homes = [m for m in (engines, motion, profiles, servo_state) if getattr(m, name, None) is obj]
        assert homes or name in ("ServoBank", "MotionTrace"), name  # the two classes defined there
    for module in (engines, motion, profiles, servo_state):
        for name in module.__all__:
            assert hasattr(module, name), (module.__name__, name)
