"""A DanceSession wired to the servo model without ROS: the arm the faults are injected into.

The arm is :class:`xsarm_twist.core.servo.bank.ServoBank` (joint specs from the URDF, the mode
file's velocity profile). Time advances in 1 ms steps; the bank publishes joint states at its
profile's rate, the session ticks every 20 ms, and every action the session returns is carried
out as the node would: a command goes into the bank, a call is answered from the bank's registers.
The bank's true positions are the oracle: where the arm really is, whatever the session was told.

Faults are switches on the harness (``frozen``, ``stamp_offset_ns``, ``silent``, ``intruder``,
...) that a test or a fault schedule flips at given instants.
"""

from __future__ import annotations

import numpy as np

from tests.servo_specs import urdf_joint_specs
from xsarm_twist.core import contract
from xsarm_twist.core.dance.session import (
    AlignTicks,
    Call,
    DanceSession,
    Finish,
    Log,
    Phase,
    Send,
    SessionConfig,
    TwistOutput,
)
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.core.monitor import JointSample
from xsarm_twist.core.servo.bank import ServoBank, get_profile

ARM = ("waist", "shoulder", "elbow", "wrist_angle")
MS = 1_000_000


class Harness:
    """One session against one simulated arm, stepped in 1 ms steps of a shared clock."""

    def __init__(self, dance, profile: str = "hardware", config: SessionConfig | None = None,
                 q0=SLEEP_POSITIONS, t0_ns: int = 10**9, command_timeout_s: float = 0.0,
                 driver: str = "/px100/xs_sdk_sim", registers_answered=None, **overrides):
        self.model = px100_model()
        self.profile = get_profile(profile, **overrides)
        self.q0 = np.array(q0, dtype=float)
        self.bank = self._new_bank()
        self.now_ns = t0_ns
        self.config = config or SessionConfig(command_persist_s=command_timeout_s or None)
        self.session = DanceSession(dance, self.model, self.config, now_ns=t0_ns, wall_s=t0_ns * 1e-9)
        self.command_timeout_ns = int(command_timeout_s * 1e9)
        self.state_period_ns = int(round(1e9 / self.profile.rate_hz))
        self._next_state_ns = t0_ns + self.state_period_ns
        self.tick_ns = 20 * MS
        self.sent: list[tuple[int, np.ndarray]] = []
        self.logs: list[Log] = []
        self.calls: list[Call] = []
        self.finish: Finish | None = None
        self.true_q: list[np.ndarray] = []
        self._last_cmd_ns = t0_ns
        # faults, switched by tests
        self.frozen_q: np.ndarray | None = None  # joint states repeat these positions, fresh stamps
        self.silent = False  # no joint states at all
        self.stalled = False  # the session gets no input at all (SIGSTOP)
        self.stamp_offset_ns = 0
        self.jump = np.zeros(4)  # added to the reported positions
        self.intruder_cmd: np.ndarray | None = None  # another client's command, sent every tick
        self.intruder_name: str | None = None  # ... and its node on the graph
        self.state_publisher = "/px100/xs_sdk_sim#1"
        self.answer_calls = True
        self.driver_name = driver
        #: the registers the driver answers (None: all; Interbotix's xs_sdk_sim.py: the profile's)
        self.registers_answered = registers_answered
        self._pending_replies: list = []  # answers delivered at the next tick, as a node sees them

    def _new_bank(self) -> ServoBank:
        bank = ServoBank(urdf_joint_specs(), self.profile, [*self.q0, 0.0])
        bank.set_operating_mode(list(ARM), "velocity", "time", 2000, 300)
        return bank

    # ----------------------------------------------------------------- faults
    def restart_driver(self) -> None:
        """The driver restarts: a fresh bank at the start pose, a new publisher identity."""
        self.bank = self._new_bank()
        self.state_publisher = self.state_publisher.split("#")[0] + f"#{self.now_ns}"

    def set_mode(self, mode: str) -> None:
        """Another client switches the arm group (as set_operating_modes does)."""
        self.bank.set_operating_mode(list(ARM), mode, "time", 2000, 300)

    # ----------------------------------------------------------------- the loop
    def _do(self, actions) -> None:
        for a in actions:
            if isinstance(a, Send):
                self.sent.append((self.now_ns, a.qdot.copy()))
                self.bank.command_many(list(ARM), [float(np.float32(v)) for v in a.qdot])
                self._last_cmd_ns = self.now_ns
                if not self.stalled:
                    self._do(self.session.command_seen(None, [float(v) for v in a.qdot], self.now_ns))
            elif isinstance(a, Call):
                self.calls.append(a)
                if self.answer_calls:
                    self._answer(a)
            elif isinstance(a, Log):
                self.logs.append(a)
            elif isinstance(a, Finish):
                self.finish = a
            elif isinstance(a, (Phase, TwistOutput, AlignTicks)):
                pass

    def _answer(self, call: Call) -> None:
        if call.service == contract.GET_ROBOT_INFO:
            self._pending_replies.append(lambda: self.session.robot_info(self.bank.mode("waist"), "time"))
        elif call.service == contract.GET_MOTOR_REGISTERS:
            reg = call.fields["reg"]
            served = self.registers_answered is None or reg in self.registers_answered
            values = [self.bank.read_register(j, reg) for j in ARM] if served else []
            self._pending_replies.append(lambda: self.session.registers(reg, values))
        elif call.service == contract.SET_OPERATING_MODES:
            self.set_mode(call.fields["mode"])
            self._pending_replies.append(lambda: self.session.service_reply(call.service, True))

    def run(self, seconds: float, until=None) -> bool:
        """Advance the shared clock by ``seconds`` (or until ``until()``); True if ``until()`` held."""
        end = self.now_ns + int(seconds * 1e9)
        while self.now_ns < end:
            if until is not None and until():
                return True
            self.now_ns += MS
            state_due = self.now_ns >= self._next_state_ns
            if state_due:
                self._next_state_ns += self.state_period_ns
            if not self.profile.nominal_integration:
                self.bank.step(1e-3)
            elif state_due:  # xs_sdk_sim.py: one tick of 1/rate of motion per publication
                self.bank.step(self.state_period_ns * 1e-9)
            self.true_q.append(self.bank.true_positions()[:4].copy())
            if self.command_timeout_ns and self.now_ns - self._last_cmd_ns > self.command_timeout_ns \
                    and self.bank.mode("waist") == "velocity" and any(self.bank.goals[j] for j in ARM):
                self.bank.command_many(list(ARM), [0.0] * 4)  # the arm's own command timeout
            if self.intruder_cmd is not None and self.now_ns % self.tick_ns == 0:
                self.bank.command_many(list(ARM), list(self.intruder_cmd))
                self._last_cmd_ns = self.now_ns
                if not self.stalled:
                    self._do(self.session.command_seen(None, list(self.intruder_cmd), self.now_ns))
            if self.stalled:
                continue
            if state_due and not self.silent:
                reading = self.bank.read()
                q = reading.positions[:4] if self.frozen_q is None else self.frozen_q
                stamp = self.now_ns + int(reading.stamp_offset_s * 1e9) + self.stamp_offset_ns
                qdot = None if reading.velocities is None or self.frozen_q is not None else reading.velocities[:4]
                self._do(self.session.joint_state(JointSample(stamp, np.array(q) + self.jump, qdot), self.now_ns))
            if self.now_ns % self.tick_ns == 0:
                replies, self._pending_replies = self._pending_replies, []
                for reply in replies:
                    self._do(reply())
                others = [self.intruder_name] if self.intruder_name else []
                self._do(self.session.graph(others, [self.state_publisher]))
                self._do(self.session.driver(self.driver_name))
                self._do(self.session.tick(self.now_ns))
            if self.now_ns % (100 * MS) == 0:
                self._do(self.session.watchdog(self.now_ns * 1e-9, self.now_ns))
        return bool(until()) if until is not None else False

    def run_to_end(self, limit_s: float = 60.0) -> None:
        self.run(limit_s, until=lambda: self.session.finished)

    # ----------------------------------------------------------------- the oracle
    def closest_to_a_limit(self) -> tuple[float, str]:
        """The smallest distance of any joint's TRUE position to its limit over the run [rad]."""
        q = np.array(self.true_q)
        lower, upper = np.asarray(self.model.lower), np.asarray(self.model.upper)
        d = np.minimum(q - lower, upper - q)
        j = int(np.argmin(d.min(axis=0)))
        return float(d[:, j].min()), ARM[j]

    def last_nonzero_command_ns(self) -> int | None:
        times = [t for t, c in self.sent if np.any(c != 0.0)]
        return times[-1] if times else None
