"""LQ servo design with integral action and a state observer (chapter §8.3.4, Fig. 8.10).

The controller is designed, as the chapter does, for the LTI part ``P`` of the (Hammerstein)
actuator model, in discrete time at the sample time ``dt`` (zero-order hold of ``P``):

.. math::

   x_{k+1} = A_d x_k + B_d w_k,\\quad y_k = C_d x_k,\\qquad
   z_{k+1} = z_k + \\Delta t\\,(y_k - r_k)

with the integral ``z`` [m·s] of the tracking error. The LQ gain ``[K, k_i]`` minimises
``Σ (q_y y² + q_i z² + ρ w²) Δt`` (the continuous cost sampled with the rectangle rule), from
:func:`control.lqr` on the discrete model with ``integral_action`` (python-control augments
the state with the integrator and calls ``dlqr``). The control law is

.. math:: w_k = -K(\\hat x_k - N_x r_k) + N_u r_k - k_i z_k

where ``(N_x, N_u)`` is the steady state per unit reference (``feedforward=True``; with it off
the servo is the classic type-1 LQ servo, reference only through the integrator). The state
estimate comes from a predictor observer ``x̂⁺ = A_d x̂ + B_d w + L (y − C_d x̂)`` with ``L`` the
steady-state Kalman gain (:func:`control.dlqe`) or placed poles (:func:`control.place`).
Before the plant, ``w`` goes through ``N⁻¹`` (Fig. 8.10) when the plant has a static map ``N``;
the saturation at the electrolysis limit is applied in ``w`` space at ``N(±3 V)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np
from scipy.optimize import brentq

from ipmc._validate import ELECTROLYSIS_LIMIT_V, check_positive, check_range
from ipmc.errors import ParameterError
from ipmc.servo.compensation import Compensation
from ipmc.servo.plant import ServoPlant, as_plant

__all__ = ["ServoDesign", "design_lq_servo"]

#: Default weights (Bryson's rule, **estimates**): 1 mm of tracking error costs as much as
#: 3 V of input; the integral weight sets an integrator time scale of ≈ 0.5 s.
DEFAULT_OUTPUT_WEIGHT = 1.0 / (1e-3) ** 2  # [1/m²]
DEFAULT_INPUT_WEIGHT = 1.0 / ELECTROLYSIS_LIMIT_V**2  # [1/V²]
DEFAULT_INTEGRAL_WEIGHT = 4.0 / (1e-3) ** 2  # [1/(m² s²)]


@dataclass(frozen=True, slots=True, kw_only=True)
class ServoDesign:
    """A discrete LQ servo with observer, from :func:`design_lq_servo`.

    Attributes
    ----------
    dt : float
        Sample time [s].
    model : control.StateSpace
        Design model (LTI part, volt-equivalent → m), balanced coordinates; continuous, or
        discrete at ``dt`` for an identified block without continuous equivalent.
    model_d : control.StateSpace
        Its zero-order-hold discretisation at ``dt``.
    K : ndarray, shape (n,)
        State-feedback gain [V per state unit].
    Ki : float
        Integral gain [V/(m·s)].
    L : ndarray, shape (n,)
        Predictor-observer gain.
    Nx, Nu : ndarray (n,), float
        Steady state and input per metre of reference (used if ``feedforward``).
    feedforward : bool
        Whether the reference enters through ``(Nx, Nu)`` as well as the integrator.
    compensation : Compensation or None
        ``N⁻¹`` in front of the plant (None for a linear plant).
    plant : ServoPlant
        The plant the design was made for (the nominal plant for simulations).
    voltage_limit : float
        Saturation [V] (electrolysis limit).
    observer : str
        ``"kalman"`` or ``"poles"``.
    Q, R : ndarray, float
        The discrete weights used (``Q`` on the augmented state [x, z]).
    regulator_poles, observer_poles : ndarray
        Discrete closed-loop poles of the state feedback (n + 1) and of the observer (n).
    gain_margin, phase_margin_deg, crossover_rad_s : float
        Loop margins at the plant input (loop broken at ``w``, no saturation); the gain margin
        is the smallest factor > 1 that destabilises, the phase margin the smallest over all
        gain crossovers, the crossover the first one.
    return_difference : float
        ``min_ω |1 + L(e^{jωΔt})|`` (the inverse of the peak sensitivity).

    Examples
    --------
    >>> d = design_lq_servo("Na")
    >>> d.controller().ninputs, d.closed_loop().nstates == 2 * d.n_states + 1
    (2, True)
    >>> round(float(d.closed_loop().dcgain()), 9)  # integral action: unit static gain
    1.0
    >>> round(d.summary()["gain_margin"], 1)
    4.0
    """

    dt: float
    model: control.StateSpace
    model_d: control.StateSpace
    K: np.ndarray
    Ki: float
    L: np.ndarray
    Nx: np.ndarray
    Nu: float
    feedforward: bool
    compensation: Compensation | None
    plant: ServoPlant
    voltage_limit: float
    observer: str
    Q: np.ndarray
    R: float
    regulator_poles: np.ndarray
    observer_poles: np.ndarray
    gain_margin: float = field(default=np.nan)
    phase_margin_deg: float = field(default=np.nan)
    crossover_rad_s: float = field(default=np.nan)
    return_difference: float = field(default=np.nan)

    @property
    def n_states(self) -> int:
        """Order of the design model."""
        return int(self.model.nstates)

    @property
    def dc_gain(self) -> float:
        """Static gain of the design model [m per volt-equivalent]."""
        return float(self.model.dcgain())

    @property
    def input_range(self) -> tuple[float, float]:
        """Limits of the controller output ``w`` (volt-equivalents): ``N(±limit)`` or ±limit."""
        if self.compensation is None:
            return (-self.voltage_limit, self.voltage_limit)
        return (self.compensation.lower, self.compensation.upper)

    @property
    def output_range(self) -> tuple[float, float]:
        """Static displacements [m] the design model reaches within the voltage limit."""
        lo, hi = self.input_range
        a, b = self.dc_gain * lo, self.dc_gain * hi
        return (min(a, b), max(a, b))

    def controller(self) -> control.StateSpace:
        """The linear discrete controller (no saturation): inputs [r, y] [m], output w.

        States are ``[x̂, z]``.
        """
        Ad, Bd, Cd = self.model_d.A, self.model_d.B, self.model_d.C
        n = self.n_states
        K = self.K[None, :]
        kr = float(self.K @ self.Nx + self.Nu) if self.feedforward else 0.0
        A = np.block(
            [
                [Ad - Bd @ K - self.L[:, None] @ Cd, -Bd * self.Ki],
                [np.zeros((1, n)), np.ones((1, 1))],
            ]
        )
        B = np.block([[Bd * kr, self.L[:, None]], [np.array([[-self.dt, self.dt]])]])
        C = np.hstack([-K, [[-self.Ki]]])
        D = np.array([[kr, 0.0]])
        return control.ss(A, B, C, D, self.dt, inputs=["r", "y"], outputs=["w"])

    def closed_loop(self) -> control.StateSpace:
        """Discrete closed loop with the design model, r → y (no saturation)."""
        Ad, Bd, Cd = self.model_d.A, self.model_d.B, self.model_d.C
        c = self.controller()
        nc = c.nstates
        Bc_r, Bc_y = c.B[:, :1], c.B[:, 1:]
        Dc_r = c.D[:, :1]
        A = np.block([[Ad, Bd @ c.C], [Bc_y @ Cd, c.A]])
        B = np.vstack([Bd @ Dc_r, Bc_r])
        C = np.hstack([Cd, np.zeros((1, nc))])
        return control.ss(A, B, C, np.zeros((1, 1)), self.dt)

    def loop(self) -> control.StateSpace:
        """Loop transfer at the plant input, ``−C_yw(z)·P(z)`` (negative feedback convention)."""
        c = self.controller()
        cy = control.ss(c.A, c.B[:, 1:], c.C, c.D[:, 1:], self.dt)
        return -cy * self.model_d

    def summary(self) -> dict[str, float]:
        """Scalars: sample time, largest pole radii, margins, static output range."""
        lo, hi = self.output_range
        return {
            "dt_s": self.dt,
            "n_states": int(self.n_states),
            "max_regulator_pole_radius": float(np.max(np.abs(self.regulator_poles))),
            "max_observer_pole_radius": float(np.max(np.abs(self.observer_poles))),
            "integral_gain_v_per_m_s": float(self.Ki),
            "gain_margin": float(self.gain_margin),
            "phase_margin_deg": float(self.phase_margin_deg),
            "crossover_rad_s": float(self.crossover_rad_s),
            "return_difference": float(self.return_difference),
            "dc_gain_m_per_v": self.dc_gain,
            "output_min_m": lo,
            "output_max_m": hi,
        }


def design_lq_servo(
    plant: object = "Na",
    Q: object = None,
    R: float | None = None,
    integral_weight: float | None = None,
    *,
    dt: float = 1e-3,
    observer: str = "kalman",
    observer_poles: object = None,
    process_noise: float = 0.1,
    measurement_noise: float = 1e-5,
    feedforward: bool = True,
    compensation: object = None,
    voltage_limit: float = ELECTROLYSIS_LIMIT_V,
) -> ServoDesign:
    """Design a discrete LQ servo with integral action and an observer (§8.3.4).

    Parameters
    ----------
    plant : LinearActuator, str, LTI system, Hammerstein model or ServoPlant
        The model to design for; for a Hammerstein model the controller is designed for its
        ``.linear`` part and its ``inverse`` becomes the compensation ``N⁻¹`` (Fig. 8.10).
    Q : None, float or ndarray (n, n)
        State weight. None: ``q_y CᵀC`` with ``q_y = 1/(1 mm)²``; a float: ``q_y`` [1/m²];
        a matrix: the weight in the design model's (balanced) state coordinates.
    R : float, optional
        Input weight ρ [1/V²] > 0; default ``1/(3 V)²``.
    integral_weight : float, optional
        Weight ``q_i`` [1/(m² s²)] > 0 on the error integral; default ``4/(1 mm)²``. (Zero
        would leave the integrator's pole on the unit circle.)
    dt : float
        Controller sample time [s], in [1e-5, 0.1]; default 1 ms (the 40.5 Hz mode of P2 is
        then sampled 25 times per period).
    observer : {"kalman", "poles"}
        Steady-state Kalman gain (``control.dlqe``) or pole placement (``control.place``).
    observer_poles : array_like, optional
        Continuous-time observer poles [rad/s] for ``observer="poles"`` (mapped by
        ``z = exp(s dt)``); default: the regulator's poles with real parts ×3.
    process_noise : float
        Kalman design: standard deviation of an input disturbance [V] per sample, > 0.
    measurement_noise : float
        Kalman design: standard deviation of the displacement measurement [m], > 0.
    feedforward : bool
        Add the model-based steady-state feedforward ``(N_x, N_u)`` of the reference.
    compensation : StaticNonlinearity or Compensation, optional
        ``N⁻¹`` in front of the plant; taken from ``plant`` when it is a Hammerstein model.
    voltage_limit : float
        Saturation [V], in (0, 3.0]; the electrolysis limit by default.

    Returns
    -------
    ServoDesign

    Raises
    ------
    ParameterError
        Bad weights or options; a non-strictly-proper design model.
    IdentificationError
        The compensation's ``N`` is not invertible on the operating range.

    Examples
    --------
    >>> d = design_lq_servo("Na", dt=1e-3)
    >>> bool(d.summary()["max_regulator_pole_radius"] < 1.0)
    True
    >>> round(d.output_range[1] * 1e3, 2)  # 3 V × 1.581 mm/V
    4.74
    """
    dt = check_range("dt", dt, 1e-5, 0.1, "s")
    voltage_limit = check_range(
        "voltage_limit", voltage_limit, 0.0, ELECTROLYSIS_LIMIT_V, "V", low_open=True
    )
    if observer not in ("kalman", "poles"):
        raise ParameterError(f"observer must be 'kalman' or 'poles', got {observer!r}")
    sp = as_plant(plant)
    if sp.pre is not None:
        raise ParameterError(
            "cannot design for a plant with an LTI block before its static map (ServoPlant.pre); "
            "design for its Hammerstein model (N in front of the LTI part) or its LTI part"
        )
    if compensation is None and sp.nonlinearity is not None:
        if callable(getattr(plant, "inverse", None)):
            compensation = plant
        else:
            raise ParameterError(
                "the plant has a static nonlinearity but no inverse: pass compensation= (an "
                "object with nonlinearity(x) and inverse(y))"
            )
    comp = None
    if compensation is not None:
        comp = (
            compensation
            if isinstance(compensation, Compensation)
            else Compensation(map=compensation, voltage_limit=voltage_limit)
        )
    sysc = sp.state_space()
    if np.any(np.asarray(sysc.D) != 0):
        raise ParameterError(
            "the design model must be strictly proper (no direct feedthrough V → m); the "
            "actuator's displacement model is"
        )
    n = sysc.nstates
    if sysc.dt:  # a discrete block without continuous equivalent: design at its dt
        if abs(float(sysc.dt) - dt) > 1e-9 * dt:
            raise ParameterError(
                f"the design model is discrete-time at dt = {float(sysc.dt):g} s (it has no "
                f"continuous equivalent); design with dt = {float(sysc.dt):g} s"
            )
        sysd = sysc
    else:
        sysd = control.sample_system(sysc, dt, method="zoh")
    Ad, Bd, Cd = (np.asarray(m, dtype=float) for m in (sysd.A, sysd.B, sysd.C))

    # Weights (continuous cost sampled with the rectangle rule: × dt).
    if Q is None:
        Qx = DEFAULT_OUTPUT_WEIGHT * Cd.T @ Cd
    elif np.ndim(Q) == 0:
        Qx = check_positive("Q", Q, "1/m²") * Cd.T @ Cd
    else:
        Qx = np.asarray(Q, dtype=float)
        if Qx.shape != (n, n) or not np.all(np.isfinite(Qx)):
            raise ParameterError(f"Q must be a scalar or a finite {n}×{n} matrix, got {Qx.shape}")
        # semi-definite up to rounding: eigenvalues of a rank-deficient Q come out at about
        # ±eps·‖Q‖ (seen: −1.3e-12 beside 7.1e3), so the bound is relative to the largest one
        lam = np.linalg.eigvalsh((Qx + Qx.T) / 2)
        if not np.allclose(Qx, Qx.T) or lam.min() < -1e-12 * max(1.0, np.abs(lam).max()):
            raise ParameterError("Q must be symmetric positive semi-definite")
    rho = DEFAULT_INPUT_WEIGHT if R is None else check_positive("R", R, "1/V²")
    qi = (
        DEFAULT_INTEGRAL_WEIGHT
        if integral_weight is None
        else check_positive("integral_weight", integral_weight, "1/(m² s²)")
    )
    Qa = np.zeros((n + 1, n + 1))
    Qa[:n, :n] = Qx * dt
    Qa[n, n] = qi * dt
    Qa = 0.5 * (Qa + Qa.T)  # exactly symmetric (python-control checks to machine epsilon)
    Rd = rho * dt
    Kaug, _, reg_poles = control.lqr(sysd, Qa, Rd, integral_action=dt * Cd, method="scipy")
    K = np.asarray(Kaug[0, :n], dtype=float)
    Ki = float(Kaug[0, n])

    if observer == "kalman":
        qn = check_positive("process_noise", process_noise, "V") ** 2
        rn = check_positive("measurement_noise", measurement_noise, "m") ** 2
        Lm, _, obs_poles = control.dlqe(Ad, Bd, Cd, [[qn]], [[rn]], method="scipy")
    else:
        if observer_poles is None:
            s_open = np.linalg.eigvals(np.asarray(sysc.A, dtype=float))
            sp_poles = 4.0 * s_open.real + 1j * s_open.imag
        else:
            sp_poles = np.atleast_1d(np.asarray(observer_poles, dtype=complex))
            if sp_poles.size != n:
                raise ParameterError(
                    f"observer_poles needs {n} poles (the model order), got {sp_poles.size}"
                )
            if np.any(sp_poles.real >= 0):
                raise ParameterError("observer_poles must have negative real parts [rad/s]")
        zp = np.exp(sp_poles * dt)
        Lm = control.place(Ad.T, Cd.T, zp).T
        obs_poles = np.linalg.eigvals(Ad - Lm @ Cd)
    L = np.asarray(Lm, dtype=float).reshape(-1)

    # Steady state per unit reference: (Ad − I) x + Bd u = 0, Cd x = 1.
    M = np.block([[Ad - np.eye(n), Bd], [Cd, np.zeros((1, 1))]])
    try:
        sol = np.linalg.solve(M, np.r_[np.zeros(n), 1.0])
    except np.linalg.LinAlgError:
        raise ParameterError(
            "the design model has a zero at s = 0 (no static gain); it cannot track a constant "
            "reference"
        ) from None
    design = ServoDesign(
        dt=dt,
        model=sysc,
        model_d=sysd,
        K=K,
        Ki=Ki,
        L=L,
        Nx=sol[:n],
        Nu=float(sol[n]),
        feedforward=bool(feedforward),
        compensation=comp,
        plant=sp,
        voltage_limit=voltage_limit,
        observer=observer,
        Q=Qa,
        R=Rd,
        regulator_poles=np.asarray(reg_poles),
        observer_poles=np.asarray(obs_poles),
    )
    gm, pm, wc, rd = _margins(design)
    return _replace(
        design, gain_margin=gm, phase_margin_deg=pm, crossover_rad_s=wc, return_difference=rd
    )


def _margins(design: ServoDesign) -> tuple[float, float, float, float]:
    """Gain margin, phase margin [deg], gain-crossover frequency [rad/s] and the smallest
    return difference ``min |1 + L|`` of the sampled loop, on a dense log grid up to Nyquist.

    (python-control's ``stability_margins`` falls back to a coarse grid for this loop, whose
    integrator and 40.5 Hz resonance are 3 decades apart; a dense grid is reliable here.)
    """
    loop = design.loop()

    def H(om: float) -> complex:
        return complex(np.asarray(loop.frequency_response([om]).complex).ravel()[0])

    w = np.logspace(-3, np.log10(np.pi / design.dt) - 1e-9, 4000)
    Hw = np.asarray(loop.frequency_response(w).complex, dtype=complex).reshape(-1)
    mag = np.abs(Hw)
    # Gain crossovers |L| = 1 and phase crossovers Im L = 0 with Re L < 0, refined by brentq.
    ig = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    wg = [brentq(lambda om: abs(H(om)) - 1.0, w[i], w[i + 1], xtol=1e-12) for i in ig]
    ip = np.nonzero((np.diff(np.sign(Hw.imag)) != 0) & (Hw.real[:-1] < 0))[0]
    wp = [brentq(lambda om: H(om).imag, w[i], w[i + 1], xtol=1e-12) for i in ip]
    pm = min((180.0 - abs(np.degrees(np.angle(H(om)))) for om in wg), default=np.inf)
    below = [abs(H(om)) for om in wp if abs(H(om)) < 1.0]
    gm = 1.0 / max(below) if below else np.inf
    wc = float(wg[0]) if wg else np.nan
    return float(gm), float(pm), wc, float(np.min(np.abs(1.0 + Hw)))


def _replace(d: ServoDesign, **changes: object) -> ServoDesign:
    from dataclasses import replace

    return replace(d, **changes)
