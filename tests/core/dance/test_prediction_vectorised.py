"""The vectorised prediction and check against the implementation they replaced (issue 12, speed).

Oracle: :func:`reference_prediction.reference_predict_trajectory`, the predictor as it was before
it was vectorised (the servo bank stepped and read sample by sample, turning points found while
sampling), kept verbatim, and the check re-derived from it here with plain per-row measures
(``straight_arm_distance`` and ``task_pose`` called one configuration at a time). The new code must
give the same floats: every comparison is exact.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from reference_prediction import reference_predict_trajectory

from xsarm_twist.core.dance import (
    DanceError,
    check_dance_on_arm,
    check_prediction,
    command_schedule,
    command_times,
    default_servo,
    load_dance,
    parse_dance,
    parse_expression,
    predict_trajectory,
)
from xsarm_twist.core.dance.checks import _ConfigurationMeasure
from xsarm_twist.core.kinematics import fk_and_jacobian_space, straight_arm_distance
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.core.resolved_rate import TwistTracker, _pose_and_jacobian, task_pose
from xsarm_twist.core.safety import ServoRamp
from xsarm_twist.resources import data_path

MODEL = px100_model()
NAMES = list(MODEL.joint_names)
LOWER, UPPER, VMAX = np.asarray(MODEL.lower), np.asarray(MODEL.upper), np.asarray(MODEL.velocity_limits)
SHIPPED = sorted(p.stem for p in data_path("dances").glob("*.yaml"))  # every shipped dance, twist dances too


def assert_same_prediction(new, old) -> None:
    for name in ("t", "q", "qdot", "qdot_cmd", "segment"):
        a, b = getattr(new, name), getattr(old, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        assert np.array_equal(a, b), f"{name} differs at {np.flatnonzero(np.any((a != b).reshape(len(a), -1), axis=1))[:5]}"
    assert new.accel_time_s == old.accel_time_s and new.servo == old.servo
    assert len(new.twist_ticks) == len(old.twist_ticks)
    for x, y in zip(new.twist_ticks, old.twist_ticks):
        assert (x.k, x.t, x.segment_index) == (y.k, y.t, y.segment_index)
        assert np.array_equal(x.qdot, y.qdot)
        assert np.array_equal(x.twist.x_reference, y.twist.x_reference)
        assert np.array_equal(x.twist.path_error, y.twist.path_error)


def reference_check(dance, q0, servo, margin=0.05, threshold=0.2, dt=0.002):
    """check_dance_on_arm re-derived from the old predictor and per-row measures."""
    ordered = dance.reordered(NAMES)
    model = MODEL if ordered.has_twist else None
    main = reference_predict_trajectory(ordered, q0, LOWER, UPPER, VMAX, dt, 0.0, servo, model=model)
    if main.servo is not None and main.servo.velocity_resolution is not None:
        plain = reference_predict_trajectory(ordered, q0, LOWER, UPPER, VMAX, dt, 0.0, main.servo,
                                             quantize=False, model=model)
        main = dataclasses.replace(main, variants=(plain,))

    def measure(q):
        return float(straight_arm_distance(q, MODEL))

    def height(q):
        return float(task_pose(MODEL, q)[2])

    violations = check_prediction(main, margin, measure, threshold, height if ordered.has_twist else None)
    closest = min((p.measure_approach(measure) for p in (main, *main.variants)), key=lambda a: a.distance)
    return main, violations, closest


def assert_same_verdict(dance, q0, servo, margin=0.05, threshold=0.2, dt=0.002) -> None:
    verdict = check_dance_on_arm(dance, MODEL, q0, margin=margin, servo=servo, singularity_threshold=threshold, dt=dt)
    main, violations, closest = reference_check(dance, q0, servo, margin, threshold, dt)
    assert_same_prediction(verdict.prediction, main)
    assert len(verdict.prediction.variants) == len(main.variants)
    for a, b in zip(verdict.prediction.variants, main.variants):
        assert_same_prediction(a, b)
    assert list(verdict.violations) == violations  # kinds, times, values, messages
    assert verdict.closest_straight_arm.distance == closest.distance
    assert (verdict.closest_straight_arm.t, verdict.closest_straight_arm.segment_index) == (closest.t, closest.segment_index)
    assert np.array_equal(verdict.closest_straight_arm.q, closest.q)
    return verdict


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("servo", [default_servo(), None, ServoRamp.xs_sdk("velocity", 15)],
                         ids=["xs_sdk-time-300", "no-ramp", "xs_sdk-velocity-15"])
def test_shipped_dances_predict_and_check_as_before(name, servo):
    dance = load_dance(data_path("dances", name + ".yaml"), joint_names=NAMES)
    assert_same_verdict(dance, SLEEP_POSITIONS, servo)


def test_untruncated_and_ramp_only_predictions_as_before():
    dance = load_dance(data_path("dances", "handout.yaml"), joint_names=NAMES)
    for kwargs in ({"servo": default_servo(), "quantize": False}, {"accel_time_s": 0.15}, {"dt": 0.0007}):
        new = predict_trajectory(dance, SLEEP_POSITIONS, LOWER, UPPER, VMAX, **kwargs)
        old = reference_predict_trajectory(dance, SLEEP_POSITIONS, LOWER, UPPER, VMAX, **kwargs)
        assert_same_prediction(new, old)
    # without limits or velocity saturation, and a dance of one tick
    one = parse_dance({"joints": ["elbow"], "rate_hz": 2, "segments": [{"duration": 0.3, "velocity": [2.5]}]})
    for servo in (None, default_servo()):
        assert_same_prediction(predict_trajectory(one, [0.4], servo=servo), reference_predict_trajectory(one, [0.4], servo=servo))


def random_expression(rng) -> float | str:
    kind = int(rng.integers(6))
    a = float(rng.uniform(-3.5, 3.5))
    if kind == 0:
        return a
    if kind == 1:
        return f"{a:.4f}*sin({rng.uniform(0.5, 30):.3f}*t)"
    if kind == 2:
        return f"{a:.4f}*clip(1 - s / {rng.uniform(0.005, 0.05):.4f}, 0, 1)"
    if kind == 3:
        return f"{a:.4f}*sign(sin({rng.uniform(1, 20):.3f}*s))"  # reversals: turning points
    if kind == 4:
        return f"{a:.4f}*smoothstep(s)"
    return 0.0


def random_dance(rng):
    rate = float(rng.choice([1, 7, 25, 50, 100, 333]))
    segments = [{"duration": float(rng.uniform(0.01, 1.5)), "velocity": [random_expression(rng) for _ in NAMES]}
                for _ in range(int(rng.integers(1, 4)))]
    return parse_dance({"joints": NAMES, "rate_hz": rate, "segments": segments}, "random.yaml")


def random_servo(rng):
    r = rng.random()
    if r < 0.15:
        return None
    if r < 0.75:
        return ServoRamp.xs_sdk("time", int(rng.choice([0, 50, 300, 1000])))
    return ServoRamp.xs_sdk("velocity", int(rng.choice([5, 15, 60])))


@pytest.mark.timeout(120)
def test_random_dances_predict_and_check_as_before():
    rng = np.random.default_rng(1212)
    checked = refused = 0
    for _ in range(60):
        dance = random_dance(rng)
        q0 = rng.uniform(LOWER + 0.02, UPPER - 0.02)
        servo = random_servo(rng)
        dt = float(rng.choice([0.002, 0.0013, 0.01]))
        verdict = assert_same_verdict(dance, q0, servo, margin=float(rng.choice([0.0, 0.05])), dt=dt)
        checked += 1
        refused += not verdict.accepted
        if not verdict.accepted:
            with pytest.raises(DanceError) as exc:
                verdict.raise_if_refused()
            assert str(exc.value) == verdict.message
    assert checked == 60 and 5 <= refused <= 55  # both verdicts were exercised


@pytest.mark.timeout(120)
def test_random_twist_dances_check_as_before():
    rng = np.random.default_rng(77)
    for _ in range(4):
        vz = f"{rng.uniform(-0.05, 0.05):.4f}*sin(pi*s)"
        dance = parse_dance({"joints": NAMES, "rate_hz": float(rng.choice([25, 50])), "segments": [
            {"duration": float(rng.uniform(0.3, 1.0)), "velocity": [0.0, 0.3, -0.3, 0.0]},
            {"duration": float(rng.uniform(0.5, 1.5)), "twist": {"vy": float(rng.uniform(-0.05, 0.05)), "vz": vz}},
            {"duration": 0.5, "velocity": [0.0, -0.2, 0.2, 0.1]}]}, "twist.yaml")
        assert_same_verdict(dance, SLEEP_POSITIONS, default_servo() if rng.random() < 0.7 else None)


def test_measures_many_are_the_rows_one_by_one():
    rng = np.random.default_rng(4)
    q = rng.uniform(-3.0, 3.0, (3000, 4))
    distance = _ConfigurationMeasure(lambda x: straight_arm_distance(x, MODEL))
    height = _ConfigurationMeasure(lambda x: (MODEL.T_world_base @ fk_and_jacobian_space(MODEL, x)[0])[..., 2, 3])
    assert np.array_equal(distance.many(q), [float(straight_arm_distance(row, MODEL)) for row in q])
    assert np.array_equal(height.many(q), [float(task_pose(MODEL, row)[2]) for row in q])
    assert distance(q[0]) == float(straight_arm_distance(q[0], MODEL))


def test_a_measure_without_many_is_called_per_row_and_checked():
    dance = parse_dance({"joints": NAMES, "segments": [{"duration": 0.2, "velocity": [0.1, 0, 0, 0]}]})
    p = predict_trajectory(dance, SLEEP_POSITIONS, LOWER, UPPER, VMAX)
    calls = []

    def waist(q):
        calls.append(1)
        return float(q[0])

    assert p.measure_approach(waist).distance == 0.0 and len(calls) == len(p.t)

    class Bad:
        def __call__(self, q):
            return 0.0

        def many(self, q):
            return np.zeros(3)

    with pytest.raises(ValueError, match="shape"):
        p.measure_approach(Bad())
    with pytest.raises(ValueError, match="non-finite"):
        p.measure_approach(lambda q: math.nan)


def test_tick_velocity_is_velocity_at_and_remembers_only_successes():
    parsed = parse_dance({"joints": ["a", "b"], "rate_hz": 10, "segments": [
        {"name": "ok", "duration": 1.0, "velocity": ["sin(3*t)", 0.5]},
        {"name": "bad", "duration": 1.0, "velocity": [0, 0]}]})
    # built directly: parsing would refuse an expression that fails at a tick (here from s = 0.6 s)
    bad = dataclasses.replace(parsed.segments[1], expressions=(parse_expression("sqrt(0.55 - s)"),
                                                               parsed.segments[1].expressions[1]))
    dance = dataclasses.replace(parsed, segments=(parsed.segments[0], bad))
    times = command_times(dance)
    for k, t in enumerate(times[:15]):
        expected = dance.velocity_at(float(t)).qdot
        first, again = dance.tick_velocity(k), dance.tick_velocity(k)
        assert np.array_equal(first, expected) and np.array_equal(again, expected)
        first[0] = 99.0  # a fresh array: the remembered command is not changed through it
        assert np.array_equal(dance.tick_velocity(k), expected)
    with pytest.raises(DanceError) as direct:
        dance.velocity_at(float(times[16]))
    for _ in range(2):  # raised each time, with velocity_at's message
        with pytest.raises(DanceError) as remembered:
            dance.tick_velocity(16)
        assert str(remembered.value) == str(direct.value)
    with pytest.raises(DanceError):
        command_schedule(dance)
    for bad in (-1, 20):
        with pytest.raises(ValueError, match="outside"):
            dance.tick_velocity(bad)
    good = parse_dance({"joints": ["a"], "rate_hz": 7, "segments": [{"duration": 1.3, "velocity": ["cos(t)"]}]})
    assert np.array_equal(command_schedule(good), np.array([good.velocity_at(float(t)).qdot for t in command_times(good)]))


def test_tracker_task_rows_and_remembered_displacements_are_the_plain_maths():
    rng = np.random.default_rng(6)
    for q in rng.uniform(-3.0, 3.0, (500, 4)):
        T_base_ee, J_base = fk_and_jacobian_space(MODEL, q)
        expected = J_base[3:, :] - np.cross(T_base_ee[:3, 3], J_base[:3, :].T).T  # ṗ rows, np.cross
        J_pdot_world = _pose_and_jacobian(MODEL, q)[1]
        assert np.array_equal(J_pdot_world, MODEL.T_world_base[:3, :3] @ expected)
    dance = load_dance(data_path("dances", "circle.yaml"), joint_names=NAMES)
    segment = next(s for s in dance.segments if s.is_twist)
    path = segment.twist.build_path()

    class Uncached(TwistTracker):
        def _displacement(self, t):
            return self.reference.displacement(t)

    a = TwistTracker(MODEL, path, period_s=0.02, servo_lag_s=0.3)
    b = Uncached(MODEL, path, period_s=0.02, servo_lag_s=0.3)
    q = np.array([0.0, 0.0796, 1.0402, -1.1198])
    for k in range(300):
        sa, sb = a.step(k * 0.02, q), b.step(k * 0.02, q)
        assert np.array_equal(sa.qdot, sb.qdot) and np.array_equal(sa.x_reference, sb.x_reference)
        q = q + 0.02 * sa.qdot
