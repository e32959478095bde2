"""Whole-clip trajectory optimisation with CasADi + IPOPT.

Variables: ``q`` for every frame, ``(nq, T)``. Objective: the per-frame residuals of
:mod:`retarget.objective` summed over frames, plus ``acceleration * |q[t+1] - 2 q[t] + q[t-1]|²``.
Hard constraints: joint limits (variable bounds) and ``|q[t+1] - q[t]| <= v_max / fps``. Frames
without a hand have no tracking terms; the smoothness term bridges them. One IPOPT solver is built per
clip length and reused, the targets being parameters.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from retarget.errors import RetargetError
from retarget.objective import FrameObjective
from retarget.targets import HandTargets


def _second_difference(T: int) -> np.ndarray:
    """``(max(T - 2, 0), T)`` matrix whose rows take ``q[t+1] - 2 q[t] + q[t-1]``."""
    D = np.zeros((max(T - 2, 0), T))
    for t in range(T - 2):
        D[t, t:t + 3] = (1.0, -2.0, 1.0)
    return D


class TrajectorySolver:
    """Caches one IPOPT solver per clip length; ``solve`` returns ``q (T, nq)``."""

    def __init__(self, objective: FrameObjective):
        self.objective = objective
        self._solvers: dict[int, ca.Function] = {}

    def _solver(self, T: int) -> ca.Function:
        if T not in self._solvers:
            obj, cfg = self.objective, self.objective.config
            nq = obj.spec.nq
            X = ca.MX.sym("q", nq, T)
            P = ca.MX.sym("params", obj.num_params, T)
            f = ca.sumsqr(obj.residual.map(T)(X, P))
            D = _second_difference(T) * np.sqrt(cfg.acceleration)  # (T-2, T) acceleration operator
            f += ca.sumsqr(X @ D.T)
            x, p = ca.vec(X), ca.vec(P)
            g = ca.vec(X[:, 1:] - X[:, :-1]) if T > 1 else ca.MX(0, 1)
            nlp = {"x": x, "p": p, "f": f, "g": g}
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
            # Exact Hessian, assembled: frame blocks of the tracking terms plus the constant smoothness part.
            blocks = obj.hessian.map(T)(X, P)  # (nq, nq * T)
            H_track = ca.diagcat(*ca.horzsplit(blocks, nq))
            H_smooth = ca.kron(ca.sparsify(ca.DM(2 * D.T @ D)), ca.DM.eye(nq))
            hess_lag = ca.Function("hess_lag", [x, p, lam_f, lam_g], [ca.triu(lam_f * (H_track + H_smooth))],
                                   ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
            options = {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                       "ipopt.max_iter": cfg.max_iterations, "ipopt.tol": cfg.tolerance,
                       # Started from the per-frame solution, near the optimum: a small fixed barrier, and stop
                       # once the objective stalls (the arm's null space is flat and crawls otherwise).
                       "ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-3, "ipopt.acceptable_tol": 1.0,
                       "ipopt.acceptable_obj_change_tol": 1e-4, "ipopt.acceptable_iter": 2,
                       "ipopt.bound_relax_factor": 0.0, "hess_lag": hess_lag}
            self._solvers[T] = ca.nlpsol("retarget_trajectory", "ipopt", nlp, options)
        return self._solvers[T]

    def solve(self, targets: HandTargets, fps: float, q_init: np.ndarray) -> tuple[np.ndarray, str]:
        """``(q (T, nq), IPOPT return status)`` starting from ``q_init (T, nq)``."""
        spec, cfg = self.objective.spec, self.objective.config
        T, nq = targets.num_frames, spec.nq
        params = self.objective.params(targets)
        step = spec.v_max / fps if cfg.velocity_limits else np.full(nq, np.inf)
        solver = self._solver(T)
        result = solver(x0=q_init.ravel(), p=params.T.ravel(),
                        lbx=np.tile(spec.q_lower, T), ubx=np.tile(spec.q_upper, T),
                        lbg=-np.tile(step, T - 1), ubg=np.tile(step, T - 1))
        status = solver.stats()["return_status"]
        if status in ("Invalid_Number_Detected", "Error_In_Step_Computation"):
            raise RetargetError(f"IPOPT failed ({status}); try --mode per-frame or check the clip for outliers")
        q = np.array(result["x"]).reshape(T, nq)
        return np.clip(q, spec.q_lower, spec.q_upper), status
