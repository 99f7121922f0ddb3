"""The prediction's bounded-memory bookkeeping (issue 19, item 5) against what it replaced.

Oracles: :func:`reference_prediction.reference_predict_trajectory` (the predictor that stepped
and read the servo bank sample by sample and kept every tick's full ``TickCommand``) through
``test_prediction_vectorised.assert_same_verdict`` (exact comparison of every array, twist tick,
violation and closest approach); the general task-row path of :mod:`xsarm_twist.core.resolved_rate`
(PoE-free closed form in arrays, checked SVD solve) for its float path. Chunks are made tiny here
so that every shipped dance crosses many chunk boundaries.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_prediction_vectorised import MODEL, NAMES, SHIPPED, assert_same_verdict

from xsarm_twist.core import resolved_rate
from xsarm_twist.core.dance import (
    default_servo,
    load_dance,
    parse_dance,
    predict_trajectory,
    prediction,
    streaming,
)
from xsarm_twist.core.dance.player import DancePlayer
from xsarm_twist.core.model import SLEEP_POSITIONS
from xsarm_twist.core.resolved_rate import DampedLeastSquares, TwistTracker
from xsarm_twist.core.safety import ServoRamp
from xsarm_twist.resources import data_path

pytestmark = pytest.mark.timeout(180)


@pytest.fixture
def tiny_chunks(monkeypatch):
    monkeypatch.setattr(streaming, "CHUNK_TICKS", 7)
    monkeypatch.setattr(prediction, "MEASURE_CHUNK_ROWS", 13)


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("servo", [default_servo(), None, ServoRamp.xs_sdk("velocity", 15)],
                         ids=["xs_sdk-time-300", "no-ramp", "xs_sdk-velocity-15"])
def test_chunked_prediction_and_check_are_the_same_floats(tiny_chunks, name, servo):
    dance = load_dance(data_path("dances", name + ".yaml"), joint_names=NAMES)
    assert_same_verdict(dance, SLEEP_POSITIONS, servo)


def test_a_chunk_boundary_at_every_tick_and_a_dance_of_one_tick(monkeypatch):
    monkeypatch.setattr(streaming, "CHUNK_TICKS", 1)
    dance = load_dance(data_path("dances", "circle.yaml"), joint_names=NAMES)
    assert_same_verdict(dance, SLEEP_POSITIONS, default_servo())
    one = parse_dance({"joints": ["elbow"], "rate_hz": 2, "segments": [{"duration": 0.3, "velocity": [2.5]}]})
    for servo in (None, default_servo()):
        p = predict_trajectory(one, [0.1], servo=servo)
        q = predict_trajectory(one, [0.1], servo=servo)
        assert np.array_equal(p.q, q.q) and p.q.shape[0] >= 2


def test_the_twist_tick_log_gives_back_what_the_player_commanded():
    dance = load_dance(data_path("dances", "circle.yaml"), joint_names=NAMES)
    player = DancePlayer(dance, MODEL)
    log = streaming.TwistTickLog(4, capacity=16)
    kept = []
    k0 = next(k for k in range(10_000) if dance.segment_index(k / dance.rate_hz) == 2)  # the circle
    q = np.array(SLEEP_POSITIONS, dtype=float)
    for k in range(k0, k0 + 500):  # past several growths
        tick = player.command(k, q)
        log.append(tick)
        kept.append(tick)
        q = q + 0.02 * tick.qdot
    assert len(log) == len(kept) == 500
    for rec, tick in zip(log, kept):
        assert (rec.k, rec.t, rec.segment_index) == (tick.k, tick.t, tick.segment_index)
        assert np.array_equal(rec.qdot, tick.qdot)
        assert np.array_equal(rec.twist.x_reference, tick.twist.x_reference)
        assert np.array_equal(rec.twist.path_error, tick.twist.path_error)
        assert rec.twist.position_error_m == tick.twist.position_error_m
        assert rec.twist.pitch_error_rad == tick.twist.pitch_error_rad
    assert log[-1].k == log[499].k == kept[-1].k and [r.k for r in log[3:6]] == [kept[i].k for i in range(3, 6)]
    with pytest.raises(IndexError, match="out of range"):
        log[500]
    with pytest.raises(ValueError, match="not a twist tick"):
        log.append(player.command(0, q))


def test_the_float_task_rows_are_the_array_path_floats():
    g = resolved_rate._planar_geometry_at_identity(MODEL)
    assert g is not None
    rng = np.random.default_rng(19)
    for q in rng.uniform(-4.0, 4.0, size=(500, 4)):
        fast = resolved_rate._task_rows(MODEL, g, q)
        general = resolved_rate._task_rows(MODEL, None, q)
        for a, b in zip(fast, general):
            assert a.shape == b.shape and np.array_equal(a, b)
        assert np.array_equal(resolved_rate._task_jacobian_fast(MODEL, g, q),
                              resolved_rate._task_jacobian_fast(MODEL, None, q))


def test_the_factored_solve_is_the_checked_solve():
    solver = DampedLeastSquares()
    rng = np.random.default_rng(5)
    for q in rng.uniform(-2.0, 2.0, size=(300, 4)):
        q[2] = -1.2341 + rng.uniform(-0.3, 0.3)  # near the straight arm too: damping on
        J = resolved_rate.task_jacobian(MODEL, q)
        x = rng.normal(0.0, 0.03, 4)
        a = solver.solve(J, x)
        b = solver._solve_factored(J, solver._factor(J), x, "world")
        for field in ("qdot", "task_velocity_achieved", "residual", "singular_values"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
        assert (a.damping, a.scale, a.frame) == (b.damping, b.scale, b.frame)


@pytest.mark.parametrize("lag", [0.0, 0.3])
def test_the_tracker_steps_are_those_of_the_general_path(lag):
    path = load_dance(data_path("dances", "circle.yaml"), joint_names=NAMES).segments[2].twist.build_path()
    fast = TwistTracker(MODEL, path, period_s=0.02, servo_lag_s=lag)
    general = TwistTracker(MODEL, path, period_s=0.02, servo_lag_s=lag)
    general._planar = None  # the array path (_pose_and_jacobian), as before the float path
    assert fast._planar is not None
    q = np.array([0.0, 0.0796, 1.0402, -1.1198])
    for k in range(300):
        a, b = fast.step(0.02 * k, q), general.step(0.02 * k, q)
        for field in ("qdot", "x_reference", "x_measured", "path_error", "task_velocity_feedforward",
                      "task_velocity_commanded", "angular_velocity_world"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), (k, field)
        assert np.array_equal(a.solution.singular_values, b.solution.singular_values)
        q = q + 0.02 * a.qdot


def _long_circle(turns: float, rate_hz: int = 1000):
    """The shipped circle dance with ``turns`` turns of 10 s at ``rate_hz`` (a legal dance up to
    58.7 turns at 1 kHz: 600 s)."""
    from xsarm_twist.core.dance import parse_dance
    from xsarm_twist.core.safe_yaml import load_yaml

    mapping = load_yaml(data_path("dances", "circle.yaml").read_text())
    mapping["rate_hz"] = rate_hz
    seg = mapping["segments"][2]
    seg["twist"]["path"]["circle"]["turns"] = turns
    seg["duration"] = round(10.0 * turns + 3.0, 9)
    return parse_dance(mapping, joint_names=NAMES)


#: What the check of a 1 kHz twist dance may keep per tick, both predictions together [bytes]:
#: per prediction a sample (t, q, q̇, command, segment: 14 numbers) and a twist tick (15 numbers)
#: are 232 bytes; the temporaries of the sample assembly and the per-joint episode masks of the
#: check add as much again. 1000 bytes per tick bound the longest legal dance (600 000 ticks)
#: by 600 MB; before, the servo plans and the full TickCommands took about 3 kB per tick.
MAX_BYTES_PER_TICK = 1000

#: What the check may take whatever the dance's length (the model, the parsed dance, caches) [bytes].
FIXED_BYTES = 8 * 2**20


@pytest.mark.timeout(300)
def test_a_1khz_twist_dance_is_checked_in_a_bounded_memory_per_tick():
    """Issue 19: a legal 592 s twist dance at 1 kHz ran into MemoryError at 2 GB."""
    import tracemalloc

    from xsarm_twist.core.dance import check_dance_on_arm, default_servo

    def peak(turns: float) -> tuple[int, int]:
        dance = _long_circle(turns)
        tracemalloc.start()
        try:
            verdict = check_dance_on_arm(dance, MODEL, SLEEP_POSITIONS, servo=default_servo())
            _, top = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert verdict.accepted, verdict.message
        assert isinstance(verdict.prediction.twist_ticks, streaming.TwistTickLog)
        return len(verdict.prediction.t), top

    peak(0.1)  # warm-up: imports and caches
    n_short, short = peak(0.2)  # 15 s, 15 000 ticks
    n_long, long = peak(0.5)  # 3 s more of circle: 3000 more ticks
    per_tick = (long - short) / (n_long - n_short)
    assert 0 < per_tick < MAX_BYTES_PER_TICK, per_tick
    assert long < FIXED_BYTES + MAX_BYTES_PER_TICK * n_long, long
