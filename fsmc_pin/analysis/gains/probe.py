"""The poses the gain rule's checks look at (:class:`ArmProbe`), and the extremes over them.

The draws of :func:`~fsmc_pin.analysis.gains.gain_scales` (the same seed),
the neutral pose, and a compass search from the most extreme draws: the
extremes of ``M(q)^-1 D`` (a diagonal D: Kd, Mbar, F_v) and of gravity's
stiffness relative to Kp that :mod:`fsmc_pin.analysis.gains.checks` needs.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .._dynamics import RobotDynamics

__all__ = ["ArmProbe"]

#: Draws the compass search starts from, its step halvings, and its sweeps at most.
_SEARCH_STARTS, _SEARCH_HALVINGS, _SEARCH_SWEEPS = 3, 8, 30


def _sym(diag: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """``S M^-1 S`` with ``S = diag(diag)^(1/2)``: similar to ``M^-1 diag`` (real eigenvalues)."""
    s = np.sqrt(np.asarray(diag, dtype=float))
    a = s[None, :, None] * np.linalg.inv(masses) * s[None, None, :]
    return 0.5 * (a + np.swapaxes(a, 1, 2))


class ArmProbe:
    """The poses the checks look at, and the extremes of ``M(q)^-1 D`` over them.

    Parameters
    ----------
    robot : Robot
        The nominal model.
    samples, seed, velocity_limits
        As given to :func:`~fsmc_pin.analysis.gains.gain_scales` (the same draws).
    """

    def __init__(self, robot, samples: int, seed: int, velocity_limits=None):
        self.dyn = dyn = RobotDynamics(robot, velocity_limits)
        self.names = list(robot.joint_names)
        rng = np.random.default_rng(seed)
        draws = rng.uniform(dyn.lo, dyn.hi, (int(samples), dyn.nv))
        neutral = np.clip(np.zeros(dyn.nv), dyn.lo, dyn.hi)
        self.poses = np.vstack([neutral, draws])
        self.masses = np.array([dyn.M(th) for th in self.poses])
        self._found: dict = {}
        self._stiff = None

    def extreme(self, diag, largest: bool = True):
        """``(value, pose, joint)``: the largest (or smallest) eigenvalue of ``M(q)^-1 diag``.

        Over the poses, then refined by a compass search (:meth:`_search`)
        from the :data:`_SEARCH_STARTS` most extreme of them. ``joint`` is
        the largest entry of that mode. The eigenvalues scale with ``diag``:
        the search is done once per direction of ``diag`` and scaled.
        """
        diag = np.asarray(diag, dtype=float)
        scale = float(np.max(diag))
        key = ("mass", tuple(np.round(diag / scale, 12)), bool(largest))
        if key not in self._found:
            sign, d = (1.0 if largest else -1.0), diag / scale

            def f(masses):
                e = np.linalg.eigh(_sym(d, masses))
                return sign * e[0][:, -1 if largest else 0], e[1][:, :, -1 if largest else 0]

            self._found[key] = self._maximize(f, self.masses, self.dyn.M, sign)
        value, pose, joint = self._found[key]
        return scale * value, pose, joint

    def gravity_stiffness(self, kp):
        """``(value, pose, joint)``: the largest eigenvalue of ``Kp^-1/2 (-dG/dq) Kp^-1/2``.

        Above 1 the PD's equilibrium at that pose is unstable (gravity's
        negative stiffness wins: an arm held upright falls). Searched as
        :meth:`extreme`; the value scales as ``1 / kp``.
        """
        kp = np.asarray(kp, dtype=float)
        scale = float(np.max(kp))
        key = ("gravity", tuple(np.round(kp / scale, 12)))
        if key not in self._found:
            if self._stiff is None:
                self._stiff = np.array([self._dgdq(th) for th in self.poses])
            inv = 1.0 / np.sqrt(kp / scale)

            def f(stiff):
                a = -inv[None, :, None] * stiff * inv[None, None, :]
                e = np.linalg.eigh(0.5 * (a + np.swapaxes(a, 1, 2)))
                return e[0][:, -1], e[1][:, :, -1]

            self._found[key] = self._maximize(f, self._stiff, self._dgdq, 1.0)
        value, pose, joint = self._found[key]
        return value / scale, pose, joint

    def pose_values(self, diag=None, kp=None) -> np.ndarray:
        """At each pose (no search): the largest eigenvalue of ``M^-1 diag``, or of
        ``Kp^-1/2 (-dG/dq) Kp^-1/2`` if ``kp`` is given."""
        if kp is None:
            return np.linalg.eigvalsh(_sym(diag, self.masses))[:, -1]
        if self._stiff is None:
            self._stiff = np.array([self._dgdq(th) for th in self.poses])
        inv = 1.0 / np.sqrt(np.asarray(kp, dtype=float))
        a = -inv[None, :, None] * self._stiff * inv[None, None, :]
        return np.linalg.eigvalsh(0.5 * (a + np.swapaxes(a, 1, 2)))[:, -1]

    def _dgdq(self, theta) -> np.ndarray:
        d = self.dyn
        return pin.computeGeneralizedGravityDerivatives(d.model, d.data, d.conf(theta)).copy()

    def _maximize(self, f, stack, at, sign):
        """The extreme of ``f`` (of a stack of matrices): over the poses, then searched."""
        score = f(stack)[0]
        best = (-math.inf, None)
        for i in np.argsort(score)[-_SEARCH_STARTS:]:
            found = self._search(lambda q: float(f(at(q)[None])[0][0]), self.poses[i])
            best = max(best, found, key=lambda x: x[0])
        value, pose = best
        mode = f(at(pose)[None])[1][0]
        joint = self.names[int(np.argmax(abs(mode)))]
        return float(sign * value), tuple(float(x) for x in pose), joint

    def _search(self, f, start):
        """Compass search for the largest ``f``: steps of a quarter of the box, halved
        :data:`_SEARCH_HALVINGS` times, at most :data:`_SEARCH_SWEEPS` sweeps of the joints."""
        lo, hi = self.dyn.lo, self.dyn.hi
        q, fq = start.copy(), f(start)
        step = 0.25 * (hi - lo)
        halvings = sweeps = 0
        while halvings < _SEARCH_HALVINGS and sweeps < _SEARCH_SWEEPS:
            moved, sweeps = False, sweeps + 1
            for i in range(q.size):
                for d in (1.0, -1.0):
                    t = q.copy()
                    t[i] = min(max(t[i] + d * step[i], lo[i]), hi[i])
                    ft = f(t)
                    if ft > fq:
                        q, fq, moved = t, ft, True
            if not moved:
                step, halvings = 0.5 * step, halvings + 1
        return fq, q
