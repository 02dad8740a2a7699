"""Dynamics typed in Python: the closed-form model of eq. (1), e.g. equations from a paper.

:func:`~fsmc_pin.analysis.properties.check_properties` accepts a
:class:`ClosedFormModel` wherever it accepts a Robot, so that printed
equations can be checked with the same tests as a URDF.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..errors import InputError

__all__ = ["ClosedFormModel", "DEFAULT_VELOCITY"]

# Default speed [rad/s or m/s] for joints whose URDF gives no usable
# velocity limit (0 or missing), and the default velocity box of a
# closed-form model.
DEFAULT_VELOCITY = 1.0


class ClosedFormModel:
    """Dynamics given as Python callables, e.g. equations printed in a paper.

    Parameters
    ----------
    M : callable
        ``M(q)`` -> (nv, nv) inertia matrix; q holds nv joint coordinates
        [rad or m].
    N : callable
        ``N(q, v)`` -> (nv, nv) Coriolis/centrifugal matrix (eq. 1).
    G : callable
        ``G(q)`` -> (nv,) gravity torque [N m or N].
    H : callable, optional
        ``H(v)`` -> (nv,) friction torque; omitted means no friction.
    nv : int
        Number of joints.
    position_limits : (array_like, array_like), optional
        Sampling box [rad or m]; default +-pi on every joint.
    velocity_limits : array_like, optional
        Sampling box half-width [rad/s or m/s]; default ``DEFAULT_VELOCITY``.
    name : str
        Shown in reports.
    parameters : array_like, optional
        Nominal parameter vector phi. When given, every callable takes phi as
        its last argument (``M(q, phi)``, ``N(q, v, phi)``, ``G(q, phi)``,
        ``H(v, phi)``) and the linear parameterization of eq. (18) is
        checked in phi.
    parameter_names : sequence of str, optional
        One name per entry of ``parameters``.
    """

    def __init__(
        self,
        M: Callable,
        N: Callable,
        G: Callable,
        H: Callable | None = None,
        *,
        nv: int,
        position_limits=None,
        velocity_limits=None,
        name: str = "closed-form",
        parameters=None,
        parameter_names: Sequence[str] | None = None,
    ):
        for label, fn in (("M", M), ("N", N), ("G", G), ("H", H)):
            if fn is not None and not callable(fn):
                raise InputError(f"closed-form model '{name}': {label} is not callable")
        if not isinstance(nv, (int, np.integer)) or nv < 1:
            raise InputError(f"closed-form model '{name}': nv={nv!r} must be a positive integer")
        self.M, self.N, self.G, self.H = M, N, G, H
        self.nv = int(nv)
        self.name = name
        if position_limits is None:
            lo, hi = np.full(nv, -np.pi), np.full(nv, np.pi)
        else:
            lo, hi = (np.asarray(x, dtype=float) for x in position_limits)
            lo = np.broadcast_to(lo, (nv,)).copy()
            hi = np.broadcast_to(hi, (nv,)).copy()
        self.position_limits = (lo, hi)
        if velocity_limits is None:
            self.velocity_limits = np.full(nv, DEFAULT_VELOCITY)
            self._velocity_given = False
        else:
            self.velocity_limits = np.broadcast_to(
                np.asarray(velocity_limits, dtype=float), (nv,)
            ).copy()
            self._velocity_given = True
        if parameters is None:
            self.parameters = None
            self.parameter_names = None
        else:
            phi = np.asarray(parameters, dtype=float).ravel()
            if phi.size == 0 or not np.all(np.isfinite(phi)):
                raise InputError(
                    f"closed-form model '{name}': parameters must be a non-empty finite vector"
                )
            self.parameters = phi
            if parameter_names is None:
                parameter_names = [f"phi[{i}]" for i in range(phi.size)]
            if len(parameter_names) != phi.size:
                raise InputError(
                    f"closed-form model '{name}': {len(parameter_names)} parameter names "
                    f"for {phi.size} parameters"
                )
            self.parameter_names = list(parameter_names)
        self.joint_names = [f"q{i + 1}" for i in range(nv)]

    def __repr__(self) -> str:
        return f"ClosedFormModel(name={self.name!r}, nv={self.nv})"
