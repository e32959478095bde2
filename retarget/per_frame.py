"""Fast per-frame retargeting: box-constrained Levenberg–Marquardt, warm-started from the previous frame.

Each frame minimises ``|r(q, params)|²`` (see :mod:`retarget.objective`) within the joint limits
intersected with the velocity box ``q_prev ± v_max / fps``. The residual and its Jacobian come from one
compiled-once CasADi function. Frames without a hand keep the previous ``q``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from retarget.objective import FrameObjective
from retarget.targets import HandTargets

FIRST_FRAME_ITERATIONS = 200  # the first frame starts far from its solution ...
FIRST_FRAME_STARTS = 8  # ... from q_rest and seeded random configurations (an arm IK has local minima)


def _box_step(H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Approximately ``argmin ½ dqᵀ H dq + gᵀ dq`` s.t. ``lo <= dq <= hi``, by clamping and re-solving."""
    dq = np.linalg.solve(H, -g)
    if np.all((dq >= lo) & (dq <= hi)):
        return dq
    n = len(g)
    fixed = np.zeros(n, dtype=bool)
    for _ in range(n):
        free = ~fixed
        rhs = -g[free] - H[np.ix_(free, fixed)] @ dq[fixed]
        dq[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        out = free & ((dq < lo) | (dq > hi))
        if not out.any():
            break
        dq[out] = np.clip(dq[out], lo[out], hi[out])
        fixed |= out
    return np.clip(dq, lo, hi)


class PerFrameSolver:
    """Solves frames one after another; ``solve`` returns ``q (T, nq)``."""

    def __init__(self, objective: FrameObjective):
        self.objective = objective
        nq, nr = objective.spec.nq, objective.num_residuals
        q = ca.SX.sym("q", nq)
        p = ca.SX.sym("p", objective.num_params)
        r = objective.residual(q, p)
        rj = ca.Function("residual_jacobian", [q, p], [ca.densify(r), ca.densify(ca.jacobian(r, q))])
        # Evaluate through fixed buffers: a plain call spends most of its time converting to and from DM.
        self._buffer, self._evaluate = rj.buffer()
        self._q, self._p = np.zeros(nq), np.zeros(objective.num_params)
        self._r, self._Jt = np.zeros(nr), np.zeros((nq, nr))  # Jt: the column-major (nr, nq) Jacobian
        for i, array in enumerate((self._q, self._p)):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate((self._r, self._Jt)):
            self._buffer.set_res(i, memoryview(array))

    def evaluate(self, q: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """``(|r|², r (nr,), J (nr, nq))`` at one frame (not thread-safe: it reuses buffers)."""
        self._q[:], self._p[:] = q, p
        self._evaluate()
        r, J = self._r.copy(), self._Jt.T.copy()
        return float(r @ r), r, J

    def solve_frame(self, q0: np.ndarray, p: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                    iterations: int, tolerance: float) -> np.ndarray:
        """One frame: Levenberg–Marquardt from ``q0`` within ``lower <= q <= upper``."""
        q = np.clip(q0, lower, upper)
        cost, r, J = self.evaluate(q, p)
        damping = 1e-6
        for _ in range(iterations):
            H = J.T @ J
            step = _box_step(H + damping * np.diag(np.diag(H) + 1e-9), J.T @ r, lower - q, upper - q)
            new_cost, new_r, new_J = self.evaluate(q + step, p)
            if new_cost < cost:
                q, converged = q + step, cost - new_cost < tolerance * max(cost, 1e-12)
                cost, r, J = new_cost, new_r, new_J
                damping = max(damping / 10, 1e-9)
                if converged or np.abs(step).max() < 1e-10:
                    break
            else:
                damping *= 10
                if damping > 1e8:
                    break
        return q

    def total_cost(self, q: np.ndarray, targets: HandTargets) -> float:
        """Sum over frames of the tracking cost ``|r|²`` of ``q (T, nq)``."""
        params = self.objective.params(targets)
        return float(sum(self.evaluate(q[t], params[:, t])[0] for t in range(len(q))))

    def _solve_first(self, q_init: np.ndarray, p: np.ndarray, tolerance: float, num_starts: int) -> np.ndarray:
        """The best of several starts for a frame with no previous solution."""
        spec = self.objective.spec
        rng = np.random.default_rng(0)
        solutions = [self.solve_frame(q0, p, spec.q_lower, spec.q_upper, FIRST_FRAME_ITERATIONS, tolerance)
                     for q0 in [q_init, *rng.uniform(spec.q_lower, spec.q_upper, (num_starts - 1, spec.nq))]]
        costs = np.array([self.evaluate(q, p)[0] for q in solutions])
        # Several arm branches fit the wrist about equally well; take the one nearest the rest posture.
        good = np.flatnonzero(costs <= costs.min() * (1 + 1e-2) + 1e-6)
        arm = slice(0, len(spec.arm_joints))
        return solutions[min(good, key=lambda i: np.linalg.norm((solutions[i] - spec.q_rest)[arm]))]

    def solve(self, targets: HandTargets, fps: float, velocity_limits: bool, q_init: np.ndarray,
              previous_weight: float, iterations: int, tolerance: float,
              first_frame_starts: int = FIRST_FRAME_STARTS) -> np.ndarray:
        """``q (T, nq)`` solved frame by frame; ``q_init (nq,)`` seeds the first visible frame."""
        spec = self.objective.spec
        T = targets.num_frames
        params = self.objective.params(targets, previous_weight=0.0)
        q_out = np.tile(q_init, (T, 1))
        visible = np.flatnonzero(targets.valid)
        if not len(visible):
            return q_out
        step_max = spec.v_max / fps if velocity_limits else np.full(spec.nq, np.inf)
        first = visible[0]
        q = self._solve_first(q_init, params[:, first], tolerance, first_frame_starts)
        q_out[:first + 1] = q
        for t in range(first + 1, T):
            if targets.valid[t]:
                q = self.step(q, params[:, t], step_max, previous_weight, iterations, tolerance)
            q_out[t] = q
        return q_out

    def step(self, q_prev: np.ndarray, params: np.ndarray, step_max: np.ndarray, previous_weight: float,
             iterations: int, tolerance: float) -> np.ndarray:
        """One streaming step: the next frame's ``q`` from the previous one, within ``q_prev ± step_max``."""
        spec = self.objective.spec
        p = params.copy()
        p[-1 - spec.nq:-1], p[-1] = q_prev, np.sqrt(previous_weight)
        lower = np.maximum(spec.q_lower, q_prev - step_max)
        upper = np.minimum(spec.q_upper, q_prev + step_max)
        return self.solve_frame(q_prev, p, lower, upper, iterations, tolerance)
