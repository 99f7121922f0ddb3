"""Helpers shared by the core tests (imported by conftest.py and test modules).

Named uniquely (not ``helpers``) because tests/ folders have no ``__init__.py``: pytest puts each
test folder on sys.path, so module names must not clash across folders.
"""

from __future__ import annotations

import math

import numpy as np

from xsarm_twist.core.kinematics import fk_and_jacobian_space


def random_q(model, rng, n: int, margin: float = 0.0) -> np.ndarray:
    """n configurations uniformly inside the joint limits (shrunk by ``margin`` [rad])."""
    return rng.uniform(model.lower + margin, model.upper - margin, size=(n, model.n))


class SineTrajectory:
    """q_i(t) = q0_i + A_i sin(2π f_i t + φ_i), with the exact spatial twist V(t) = J_s(q) q̇.

    ``V`` is evaluated analytically; its time derivatives (for the estimators' error predictions)
    by central differences of that analytic function, accurate to ~1e-6 relative (h² terms), far
    below any tolerance that uses them.
    """

    def __init__(self, model, q0, amplitude, freq, phase):
        self.model = model
        self.q0, self.A, self.f, self.phi = (np.asarray(x, dtype=float) for x in (q0, amplitude, freq, phase))

    def q(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        return self.q0 + self.A * np.sin(2 * math.pi * self.f * t + self.phi)

    def qdot(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        w = 2 * math.pi * self.f
        return self.A * w * np.cos(w * t + self.phi)

    def poses(self, t):
        """T_world_ee(t) = T_world_base · FK(q(t)), shape (N, 4, 4)."""
        T, _ = fk_and_jacobian_space(self.model, self.q(t))
        return self.model.T_world_base @ T

    def V(self, t):
        """Exact spatial twist (ω, v) in the base (= world) frame, shape (N, 6)."""
        _, J = fk_and_jacobian_space(self.model, self.q(t))
        return np.einsum("nij,nj->ni", J, self.qdot(t))

    def V_dot(self, t, h=1e-4):
        t = np.asarray(t, dtype=float)
        return (self.V(t + h) - self.V(t - h)) / (2 * h)

    def V_ddot(self, t, h=1e-3):
        t = np.asarray(t, dtype=float)
        return (self.V(t + h) - 2 * self.V(t) + self.V(t - h)) / (h * h)
