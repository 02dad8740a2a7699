"""What a blind gain rule knows about an arm: :class:`GainScales`, and the shared rule.

The gain rule (``fsmc_pin.suggest_gains``, docs/tuning.md "The blind gain
rule") gives every controller family its gains from the same few numbers of
the arm, measured on the arm's own model (the bounds ``fsmc-pin check``
estimates), and one closed-loop bandwidth. A controller class takes part by
defining the classmethod ``suggest_params(scales) -> dict`` (parameter name
-> value, in the units of its constructor, ``dt`` excluded); a controller
without it is run with its scenario gains only.

The helpers below are the rule's pieces, so that every family states its
``suggest_params`` in the same terms:

* :func:`error_gains`: ``kp = omega^2``, ``kd = 2 omega`` [1/s^2, 1/s], for
  gains of the error dynamics ``E'' + kd E' + kp E = 0`` (computed torque);
* :func:`torque_gains`: ``kp = I_max omega^2``, ``kd = 2 I_max omega``
  [N m/rad, N m s/rad], the same error dynamics on the largest inertia a
  joint sees, for gains that multiply the error into a torque (PD, the
  FSMC, the SMC whose ``C = kp / kd`` is then ``omega / 2`` [1/s]);
* :func:`model_free_bound` and :func:`model_based_bound`: the switching
  gain, a bound on what the controller does not model;
* :func:`boundary_layer`: a boundary-layer width ``0.2 k / kd``, the FSMC's
  (its layer then acts at :data:`LAYER_RATE_PER_OMEGA` times omega), never
  narrower than the sample time holds;
* :func:`derivative_cutoff_hz`: the cut-off of a low-pass on a
  differentiated signal (the FSMC's ``s'``), :data:`DS_CUTOFF_PER_BANDWIDTH`
  times the bandwidth, chosen by ``fsmc-pin tune --stage time_constants``
  (docs/tuning.md), which never looks at which controller wins.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

__all__ = [
    "GainScales",
    "DEFAULT_BANDWIDTH_HZ",
    "OMEGA_DT_MAX",
    "MODEL_ERROR",
    "BOUNDARY_LAYER_RHO",
    "error_gains",
    "torque_gains",
    "model_free_bound",
    "model_based_bound",
    "LAYER_WIDTH_PER_GAIN",
    "LAYER_RATE_PER_OMEGA",
    "DS_CUTOFF_PER_BANDWIDTH",
    "boundary_layer",
    "derivative_cutoff_hz",
]

#: The default closed-loop bandwidth [Hz], chosen by the study of
#: ``fsmc-pin tune --stage gain_rule`` (docs/tuning.md): the largest
#: bandwidth of its grid that is well resolved at 1 kHz and keeps the PD's and
#: the computed torque's torque within the effort limits of the paper's arms
#: and the ur5.
DEFAULT_BANDWIDTH_HZ = 3.0
#: The largest omega dt at which the sampled (zero-order hold) critically damped
#: loop keeps the poles it was designed for (docs/tuning.md, the study's first part).
OMEGA_DT_MAX = 0.1
#: The fraction of the rigid-body terms (gravity, Coriolis) a model-based
#: controller's switching gain covers: the paper's "changed by 15 %".
MODEL_ERROR = 0.15
#: phi = rho k dt / inertia_min with this rho: the smc_bl study's choice (docs/tuning.md),
#: the narrowest layer the sampled loop holds (the floor of :func:`boundary_layer`).
BOUNDARY_LAYER_RHO = 0.7
#: A boundary layer's width per switching gain and kd [1]: ``phi = 0.2 k / kd``, the
#: FSMC's normalization of s (its ``s_scale = 0.2 k / kd``, chosen by the FSMC study),
#: so that inside its layer every sliding family has the FSMC's gain on s, ``5 kd``.
LAYER_WIDTH_PER_GAIN = 0.2
#: The layer's rate on s, ``k / (phi inertia_max)``, as a multiple of omega [1]: with
#: ``kd = 2 inertia_max omega``, ``2 / LAYER_WIDTH_PER_GAIN`` = 10.
LAYER_RATE_PER_OMEGA = 2.0 / LAYER_WIDTH_PER_GAIN
#: The cut-off of the FSMC's low-pass on s' as a multiple of the bandwidth [1]: the
#: choice of ``fsmc-pin tune --stage time_constants`` (docs/tuning.md).
DS_CUTOFF_PER_BANDWIDTH = 1.5


@dataclass(frozen=True)
class GainScales:
    """The arm's scales that a blind gain rule may use, one entry per joint.

    Measured by :func:`fsmc_pin.analysis.gains.gain_scales`; a controller's
    ``suggest_params(scales)`` reads them. Units: the first of each pair is
    for a revolute joint, the second for a prismatic one.

    Attributes
    ----------
    bandwidth_rad_s : float
        The closed-loop bandwidth asked for as an angular frequency, omega
        [rad/s]: ``2 pi`` times the bandwidth in Hz of ``--bandwidth`` and
        of ``gain_scales(bandwidth=...)`` (3 Hz gives 18.85 rad/s). The
        rule's formulas (docs/tuning.md) use it as omega: ``kp = omega^2``.
    inertia_max, inertia_min : ndarray, shape (nv,)
        Largest and smallest diagonal entry M_ii(q) over the sampled
        workspace [kg m^2 or kg].
    gravity_max : ndarray, shape (nv,)
        Largest |G_i(q)| over the sampled workspace [N m or N].
    friction_max : ndarray, shape (nv,)
        Largest |H_i(q')| over the sampled velocities [N m or N].
    coriolis_max : ndarray, shape (nv,)
        Largest |(N(q, q') q')_i| over the sampled states [N m or N].
    dt : float
        Controller sample time [s].
    effort_limit : ndarray or None, shape (nv,)
        The joints' effort limits [N m or N] (inf: none), if known.
    velocity_limit : ndarray or None, shape (nv,)
        The velocity box the scales were sampled over [rad/s or m/s].
    model_error : float
        Fraction of the rigid-body terms a model-based switching gain covers
        (:data:`MODEL_ERROR`) [1].
    eig_min : float or None
        Smallest eigenvalue of M(q) over the sampled workspace [kg m^2 or
        kg]: the lightest direction of the arm, which the sampled loop of a
        boundary layer sees (at most ``min(inertia_min)``).
    coupling_range : tuple of float or None
        ``(lambda_min, lambda_max)``: the extreme eigenvalues of
        ``M(q)^-1 diag(inertia_min)`` over the sampled workspace [1] (real and
        positive). 1 and 1 for an arm whose M is diagonal and constant; the
        wider the range, the more the joints couple and the more M varies.
    layer_inertia : ndarray or None, shape (nv,)
        The inertia scale of a boundary layer per joint [kg m^2 or kg]
        (:func:`boundary_layer`): the larger of ``eig_min`` and ``inertia_min
        / lambda_max`` (``coupling_range``), scaled so that every eigenvalue
        of ``M(q)^-1 diag(layer_inertia)`` stays at most 1 over the sampled
        (and, from ``checked_gains``, searched) poses.
    disturbance_max : ndarray or None, shape (nv,)
        A bound on the external disturbance torque per joint [N m or N]
        that the switching gains must also cover (None: none declared).
        ``fsmc-pin init`` passes the disturbance it writes; ``fsmc-pin
        gains --disturbance-bound D`` one of the user's.
    """

    bandwidth_rad_s: float
    inertia_max: np.ndarray
    inertia_min: np.ndarray
    gravity_max: np.ndarray
    friction_max: np.ndarray
    coriolis_max: np.ndarray
    dt: float
    effort_limit: np.ndarray | None = None
    velocity_limit: np.ndarray | None = None
    model_error: float = MODEL_ERROR
    eig_min: float | None = None
    coupling_range: tuple[float, float] | None = None
    disturbance_max: np.ndarray | None = None
    layer_inertia: np.ndarray | None = None

    @property
    def nv(self) -> int:
        """The joint count."""
        return int(np.size(self.inertia_max))

    @property
    def bandwidth(self) -> float:
        """Deprecated alias of :attr:`bandwidth_rad_s`: omega [rad/s], not the bandwidth in Hz.

        The old name read like the ``--bandwidth`` option, which is in Hz;
        it returns the same rad/s value as before, with a DeprecationWarning
        (once per process).
        """
        global _BANDWIDTH_WARNED
        if not _BANDWIDTH_WARNED:
            _BANDWIDTH_WARNED = True
            warnings.warn(
                "GainScales.bandwidth is deprecated: use GainScales.bandwidth_rad_s "
                "(the same value, omega in rad/s; the --bandwidth option is in Hz)",
                DeprecationWarning,
                stacklevel=2,
            )
        return self.bandwidth_rad_s


#: Whether :attr:`GainScales.bandwidth` has warned in this process.
_BANDWIDTH_WARNED = False


def error_gains(scales: GainScales) -> tuple[np.ndarray, np.ndarray]:
    """``(kp, kd) = (omega^2, 2 omega)`` per joint [1/s^2, 1/s]: critically damped at omega."""
    w = float(scales.bandwidth_rad_s)
    ones = np.ones(scales.nv)
    return w * w * ones, 2.0 * w * ones


def torque_gains(scales: GainScales) -> tuple[np.ndarray, np.ndarray]:
    """``(kp, kd) = (I_max omega^2, 2 I_max omega)`` per joint [N m/rad, N m s/rad].

    On a joint of inertia I the loop ``I E'' + kd E' + kp E = 0`` has its
    poles at ``-omega (I_max / I)^(1/2)`` with damping ``(I_max / I)^(1/2)
    >= 1``: the bandwidth asked for at the joint's largest inertia, never
    underdamped elsewhere.
    """
    kp, kd = error_gains(scales)
    inertia = np.asarray(scales.inertia_max, dtype=float)
    return inertia * kp, inertia * kd


def _disturbance(scales: GainScales):
    d = scales.disturbance_max
    return 0.0 if d is None else np.asarray(d, dtype=float)


def model_free_bound(scales: GainScales) -> np.ndarray:
    """Switching gain of a model-free controller: ``gravity_max + friction_max + coriolis_max``.

    It models none of G, H, N q', so its robust term must be able to
    overcome all three [N m or N], plus ``disturbance_max`` where declared.
    """
    return (
        np.asarray(scales.gravity_max, dtype=float)
        + np.asarray(scales.friction_max, dtype=float)
        + np.asarray(scales.coriolis_max, dtype=float)
        + _disturbance(scales)
    )


def model_based_bound(scales: GainScales) -> np.ndarray:
    """A model-based controller's switching gain: ``friction_max + e (gravity_max + coriolis_max)``.

    The nominal rigid-body terms are trusted to the fraction ``e =
    scales.model_error``; friction (Coulomb's switch at every velocity
    reversal, coefficients rarely known) and ``disturbance_max`` where
    declared are covered whole [N m or N]: a switching gain below the
    disturbance lets the surface drift, and the error with it.
    """
    e = float(scales.model_error)
    return (
        np.asarray(scales.friction_max, dtype=float)
        + e
        * (
            np.asarray(scales.gravity_max, dtype=float)
            + np.asarray(scales.coriolis_max, dtype=float)
        )
        + _disturbance(scales)
    )


def boundary_layer(
    k,
    scales: GainScales,
    rho: float = BOUNDARY_LAYER_RHO,
    rate_per_omega: float | None = LAYER_RATE_PER_OMEGA,
) -> np.ndarray:
    """Boundary-layer width per joint [rad/s or m/s]: the layer's rate from omega, floored.

    Inside the layer ``k sat(s / phi)`` is a gain ``k / phi`` on ``s``, and
    ``M s' = -(k / phi) s + ...``: in a direction of inertia ``m`` the layer
    pulls ``s`` in at the rate ``k / (phi m)`` [1/s]. The width is the wider of

    * ``phi_i = k_i / (n omega inertia_max_i)``, ``n = rate_per_omega``: the
      layer's rate at ``n omega`` on the joint's heaviest inertia (faster
      where the arm is lighter), so the layer's time constant follows the
      bandwidth like every other gain of the rule. The default ``n = 10``
      is ``phi = 0.2 k / kd`` with the torque gains' ``kd = 2 inertia_max
      omega``: the FSMC's own layer (with ``s' = 0`` its Table 1 is exactly
      ``sat(s / s_scale)``, ``s_scale = 0.2 k / kd``), so inside their
      layers the boundary-layer SMCs and ``fuzzy_smc`` have the same gain
      on ``s``, ``k / phi = 5 kd`` (the adaptive FSMC that times its
      supervisor's ``kf <= 8/9``), each with its own switching gain ``k``;
    * ``phi_i = rho k_i dt / m_i``: the narrowest layer the sampled loop
      holds (the smc_bl study). One sample changes ``s`` by about ``dt M^-1
      K s`` with ``K = diag(k / phi)``, so ``rho`` below 1 over-corrects
      each sample in the lightest direction (docs/tuning.md). With ``m =
      scales.layer_inertia`` every eigenvalue of ``M(q)^-1 diag(m)`` is at
      most 1, so every eigenvalue of ``dt M^-1 K`` is at most ``1 / rho``;
      a heavy joint's floor follows its own inertia. Without
      ``layer_inertia``: ``inertia_min / lambda_max``
      (``scales.coupling_range``), else ``scales.eig_min``, else the
      joint's ``inertia_min``.

    ``rate_per_omega=None`` gives the floor alone: the sample-time rule the
    benchmark used before the time-constant study.
    """
    k = np.asarray(k, dtype=float)
    if scales.layer_inertia is not None:
        m = np.asarray(scales.layer_inertia, dtype=float)
    elif scales.coupling_range is not None:
        m = np.asarray(scales.inertia_min, dtype=float) / float(scales.coupling_range[1])
    elif scales.eig_min is not None:
        m = float(scales.eig_min)
    else:
        m = np.asarray(scales.inertia_min, dtype=float)
    floor = rho * k * float(scales.dt) / m
    if rate_per_omega is None:
        return floor
    rate = float(rate_per_omega) * float(scales.bandwidth_rad_s)
    return np.maximum(floor, k / (rate * np.asarray(scales.inertia_max, dtype=float)))


def derivative_cutoff_hz(
    scales: GainScales, per_bandwidth: float = DS_CUTOFF_PER_BANDWIDTH
) -> float:
    """Cut-off [Hz] of a first-order low-pass on a differentiated signal: ``n omega / (2 pi)``.

    ``n = per_bandwidth`` times the bandwidth asked for, so the filter's
    time constant ``1 / (n omega)`` follows the loop's; capped at 0.45 of the
    sample rate (the filter is discretized exactly, but above the Nyquist
    frequency it filters nothing).
    """
    fc = float(per_bandwidth) * float(scales.bandwidth_rad_s) / (2.0 * np.pi)
    return float(min(fc, 0.45 / float(scales.dt)))
