"""The step/stride return map of the walker on the post-impact Poincaré section (§8.4.2.2).

Section Σ: the instant just after a heel strike. Section state (``StrideMap.state_names``):

* ``hip_angle`` [rad] — the inter-leg angle θ_sw − θ_st just after impact (positive: the
  trailing leg behind), the chapter's q1;
* ``stance_rate``, ``swing_rate`` [rad/s] — the chapter's q2, q3 (new stance/swing legs);
* ``drive_phase`` [cycle fraction] — only for a clock drive (:class:`SquareWave`): the
  drive is time-variant, so the clock's phase at the impact is part of the state;
* ``p1_*`` — the states of the actuator's active-force filter P1, and ``compliance_*``
  (coupling="full") — the states of the compliance filter (see
  :mod:`ipmc.walker.coupling`); both in the stance/swing frame (multiplied by σ = ±1),
  in their balanced realisation (N and N·s⁻ᵏ scales).

The chapter's 3×3 Φ uses the first three components only; the actuator states are included
because without them the map is not a function of the state (the force at the next step
depends on them); ``CHAPTER_SLICE`` selects the chapter's part. The electrical states do not
act on the mechanics and are left out; :meth:`StrideMap.periodic_circuit` gives their
settled values on a gait (for its electrical energy per step).

``steps`` = 1 (default for half-wave symmetric drives): one step, legs relabelled
(stance ↔ swing), σ-frame states and the phase shifted by half a cycle. ``steps = 2`` (needed
for asymmetric square waves): one full stride, leg A in stance at the section.

The control input ``u`` of a step is the drive amplitude [V] applied from this heel strike
to the next (for :class:`StanceAngleSwitch`: −u until the switching angle, then +u, in the
frame of the current swing leg). With ``inputs="amplitude+angle"`` (state-switched drive
only) the input is the pair ``u = [amplitude V, switching angle rad]`` of that step: the
switching angle becomes a second per-step control input.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ipmc._validate import as_1d, check_finite, check_int
from ipmc.errors import ParameterError
from ipmc.walker import dynamics as dyn
from ipmc.walker._model import DEFAULT_MIN_STEP_ANGLE, build_model, run_batch, run_kernel
from ipmc.walker.drives import KIND_SQUARE, KIND_SWITCH, as_drive

__all__ = ["CHAPTER_SLICE", "INPUTS", "StrideMap"]

CHAPTER_SLICE = slice(0, 3)

INPUTS = ("amplitude", "amplitude+angle")
"""Per-step control inputs of a :class:`StrideMap`."""

ANGLE_RANGE = (-0.04, 0.04)
"""Default admissible switching angles [rad] as an input: inside the ±0.047 rad the stance
angle of the experimental walker sweeps in a step, so that the switch fires every step."""


class StrideMap:
    """Return map ``q_{k+1} = P(q_k, u_k)`` of the walker (pure function of ``q`` and ``u``).

    Parameters
    ----------
    params : WalkerParams
    actuator : LinearActuator or None
    drive : SquareWave, StanceAngleSwitch or Passive (callables are not supported here)
    steps : int, optional
        Heel strikes per map iteration: 1 or 2; default 1 for symmetric drives, else 2.
    coupling, dt, min_step_angle, max_step_time
        As for :func:`~ipmc.walker.simulate.simulate_walk`.
    inputs : {"amplitude", "amplitude+angle"}
        The per-step control input: the amplitude [V] alone (``u`` a float), or, for a
        :class:`~ipmc.walker.drives.StanceAngleSwitch` drive, the amplitude and the
        switching angle [rad] (``u`` = [V, rad]).
    angle_range : (float, float)
        Admissible switching angles [rad] when the angle is an input.

    Examples
    --------
    >>> import math
    >>> from ipmc.walker import WalkerParams, Passive
    >>> P = StrideMap(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive())
    >>> P.state_names
    ('hip_angle', 'stance_rate', 'swing_rate')
    >>> q1 = P.step([0.5421, 1.0918, 0.3772])  # Goswami et al.'s 3° gait (rounded)
    >>> bool(abs(q1[0] - 0.5421) < 1e-3)
    True
    """

    def __init__(
        self,
        params,
        actuator,
        drive,
        *,
        steps: int | None = None,
        coupling: str = "full",
        dt: float | None = None,
        min_step_angle: float = DEFAULT_MIN_STEP_ANGLE,
        max_step_time: float | None = None,
        inputs: str = "amplitude",
        angle_range: tuple[float, float] = ANGLE_RANGE,
    ) -> None:
        drive = as_drive(drive)
        if inputs not in INPUTS:
            raise ParameterError(f"inputs must be one of {', '.join(INPUTS)}, got {inputs!r}")
        if not hasattr(drive, "encode"):
            raise ParameterError(
                "StrideMap needs a SquareWave, StanceAngleSwitch or Passive drive, got a callable"
            )
        self.params = params
        self.coupling_name = coupling
        self.actuator = actuator
        self.drive = drive
        self.model = build_model(
            params,
            actuator,
            drive,
            coupling=coupling,
            dt=dt,
            min_step_angle=min_step_angle,
            max_step_time=max_step_time,
        )
        if steps is None:
            steps = 1 if drive.symmetric else 2
        check_int("steps", steps, 1, 2)
        if steps == 1 and not drive.symmetric:
            raise ParameterError(
                "steps=1 needs a half-wave symmetric drive (duty 0.5, bias 0); use steps=2"
            )
        self.steps = steps
        self.inputs = inputs
        if inputs == "amplitude+angle":
            if self.model.kind != KIND_SWITCH:
                raise ParameterError(
                    "inputs='amplitude+angle' needs a StanceAngleSwitch drive (the switching "
                    f"angle is its parameter), got {type(drive).__name__}"
                )
            lo, hi = (float(angle_range[0]), float(angle_range[1]))
            if not -math.pi / 2 < lo < hi < math.pi / 2:
                raise ParameterError(
                    f"angle_range = {angle_range!r} rad must satisfy −π/2 < low < high < π/2"
                )
            if not lo <= drive.angle <= hi:
                raise ParameterError(
                    f"the drive's switching angle {drive.angle:g} rad is outside angle_range "
                    f"[{lo:g}, {hi:g}] rad"
                )
            self.angle_range = (lo, hi)
        else:
            self.angle_range = None
        self.clock = self.model.kind == KIND_SQUARE
        cp = self.model.coupling
        names = ["hip_angle", "stance_rate", "swing_rate"]
        if self.clock:
            names.append("drive_phase")
        names += [f"p1_{i}" for i in range(cp.n_p1)]
        names += [f"compliance_{i}" for i in range(cp.n_force - cp.n_p1)]
        self.state_names = tuple(names)
        self._n_mech = 4 if self.clock else 3

    # ------------------------------------------------------------------------------------
    @property
    def nominal_u(self) -> float:
        """The drive's nominal amplitude [V] (0 for a passive drive)."""
        return float(self.drive.nominal_amplitude)

    @property
    def nominal_inputs(self) -> np.ndarray:
        """The nominal per-step input: [amplitude V] or [amplitude V, switching angle rad]."""
        if self.inputs == "amplitude+angle":
            return np.array([self.nominal_u, float(self.drive.angle)])
        return np.array([self.nominal_u])

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names (with units) of the per-step input components."""
        if self.inputs == "amplitude+angle":
            return ("amplitude_v", "switch_angle_rad")
        return ("amplitude_v",)

    @property
    def dim(self) -> int:
        return len(self.state_names)

    @property
    def n_circuit(self) -> int:
        """Number of electrical-circuit states of the actuator (not in the section state)."""
        cp = self.model.coupling
        return int(cp.n - cp.n_force)

    def kernel_state(
        self, q: np.ndarray, circuit: np.ndarray | None = None
    ) -> tuple[np.ndarray, float]:
        """Kernel state vector and start time for the section state ``q``.

        ``circuit``: the actuator's electrical-circuit states (σ frame, :attr:`n_circuit`
        values) at the section; default at rest (zeros).
        """
        q = np.asarray(q, float)
        m = self.model
        cp = m.coupling
        g = self.params.slope
        s = np.zeros(4 + cp.n + 3)
        s[0] = g - 0.5 * q[0]
        s[1] = g + 0.5 * q[0]
        s[2] = q[1]
        s[3] = q[2]
        s[4 : 4 + cp.n_force] = q[self._n_mech :]
        if circuit is not None:
            c = np.asarray(circuit, dtype=float).reshape(-1)
            if c.size != self.n_circuit or not np.all(np.isfinite(c)):
                raise ParameterError(
                    f"circuit must be {self.n_circuit} finite values (the actuator's circuit "
                    f"states), got {c.size}: {c.tolist()}"
                )
            s[4 + cp.n_force : 4 + cp.n] = c
        t0 = 0.0
        if self.clock:
            T = m.dp[0]
            t0 = ((q[3] - m.dp[4]) % 1.0) * T
        return s, t0

    def section_state(self, s: np.ndarray, t: float, sigma: float) -> np.ndarray:
        """Section state from a kernel state just after an impact (σ: stance-leg sign)."""
        cp = self.model.coupling
        q = np.empty(self.dim)
        q[0] = s[1] - s[0]
        q[1] = s[2]
        q[2] = s[3]
        if self.clock:
            dp = self.model.dp
            c = (t / dp[0] + dp[4]) % 1.0
            if sigma < 0:
                c = (c + 0.5) % 1.0
            q[3] = c
        q[self._n_mech :] = s[4 : 4 + cp.n_force]
        return q

    def step(self, q: object, u: float | None = None) -> np.ndarray | None:
        """One map iteration from section state ``q`` with input ``u`` [V]; None on a fall.

        Parameters
        ----------
        q : array_like, shape (dim,)
            Section state (see ``state_names``).
        u : float or array, optional
            Drive amplitude [V] for this step (default ``nominal_u``); ``|u|`` ≤ 3 V. With
            ``inputs="amplitude+angle"``: [amplitude V, switching angle rad] (default
            ``nominal_inputs``), the angle within ``angle_range``.
        """
        out = self._run(q, u)
        if out is None:
            return None
        s, t, sigma = out
        return self.section_state(s, t, sigma)

    def _run(self, q, u, full: bool = False, circuit: np.ndarray | None = None):
        q = as_1d("q", q)
        if q.size != self.dim:
            raise ParameterError(
                f"q must have {self.dim} components {self.state_names}, got {q.size}"
            )
        if not 0.0 < q[0] < math.pi:
            return None
        m = self.model
        if self.inputs == "amplitude+angle":
            uv = self.nominal_inputs if u is None else as_1d("u", u)
            if uv.size != 2:
                raise ParameterError(
                    f"u must be [amplitude V, switching angle rad] (2 values), got {uv.size}"
                )
            u = check_finite("u[0]", float(uv[0]), "V")
            ang = check_finite("u[1]", float(uv[1]), "rad")
            lo, hi = self.angle_range
            if not lo - 1e-12 <= ang <= hi + 1e-12:
                raise ParameterError(
                    f"switching angle u[1] = {ang:g} rad is outside angle_range [{lo:g}, {hi:g}] rad"
                )
            if ang != m.dp[5]:
                dp = m.dp.copy()
                dp[5] = ang
                m = replace(m, dp=dp)
        else:
            u = self.nominal_u if u is None else check_finite("u", u, "V")
        if abs(u) > 3.0 + 1e-12:
            raise ParameterError(f"u = {u:g} V is beyond the electrolysis limit ±3 V (§8.2.2.2)")
        s0, t0 = self.kernel_state(q, circuit)
        amps = np.full(self.steps, u)
        tmax = t0 + self.steps * m.mech[dyn.TMAX] * 1.01
        status, t, s, sigma, k, *_ = run_kernel(m, s0, t0, self.steps, tmax, amps=amps)
        if status != dyn.OK or k < self.steps:
            return None
        if full:
            return s, t, sigma, t0, k, _[0]
        return s, t, sigma

    def step_many(
        self, states: object, inputs: object | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Batch protocol: one map iteration from every row of ``states`` in one compiled call.

        Parameters
        ----------
        states : array_like, shape (n, dim)
            Section states (see ``state_names``).
        inputs : array_like, shape (n, 1) or (n,), optional
            Drive amplitude [V] per row (default ``nominal_u``); ``|u|`` ≤ 3 V. With
            ``inputs="amplitude+angle"``: shape (n, 2), [V, rad] per row (one compiled call
            per distinct switching angle).

        Returns
        -------
        next_states : ndarray, shape (n, dim)
            ``step(states[i], inputs[i])`` row by row (NaN rows where the walker fell).
        fell : ndarray of bool, shape (n,)
            True where :meth:`step` returns None.

        Examples
        --------
        >>> import math
        >>> from ipmc.walker import WalkerParams, Passive
        >>> P = StrideMap(WalkerParams.goswami(slope=math.radians(3.0)), None, Passive())
        >>> q, fell = P.step_many([[0.5421, 1.0918, 0.3772], [0.5, 100.0, 0.0]])
        >>> fell.tolist(), bool(np.allclose(q[0], P.step([0.5421, 1.0918, 0.3772])))
        ([False, True], True)
        """
        Q = np.asarray(states, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.dim:
            raise ParameterError(
                f"states must have shape (n, {self.dim}) {self.state_names}, got {Q.shape}"
            )
        n = Q.shape[0]
        if self.inputs == "amplitude+angle":
            UU = (
                np.tile(self.nominal_inputs, (n, 1))
                if inputs is None
                else np.asarray(inputs, dtype=float).reshape(n, 2)
            )
            lo, hi = self.angle_range
            ang = UU[:, 1]
            if not np.all(np.isfinite(ang)) or np.any(ang < lo - 1e-12) or np.any(ang > hi + 1e-12):
                raise ParameterError(
                    f"switching angles must lie in angle_range [{lo:g}, {hi:g}] rad"
                )
            out = np.full((n, self.dim), np.nan)
            fell = np.ones(n, dtype=bool)
            for a in np.unique(ang):  # one compiled call per switching angle
                rows = ang == a
                m = self.model
                if a != m.dp[5]:
                    dp = m.dp.copy()
                    dp[5] = a
                    m = replace(m, dp=dp)
                out[rows], fell[rows] = self._step_many_amplitude(Q[rows], UU[rows, 0], m)
            return out, fell
        if inputs is None:
            U = np.full(n, self.nominal_u)
        else:
            U = np.asarray(inputs, dtype=float).reshape(n, -1)[:, 0]
            if not np.all(np.isfinite(U)) or np.any(np.abs(U) > 3.0 + 1e-12):
                bad = U[~np.isfinite(U) | (np.abs(U) > 3.0 + 1e-12)][0]
                raise ParameterError(
                    f"inputs contain u = {bad:g} V, beyond the electrolysis limit ±3 V (§8.2.2.2)"
                )
        return self._step_many_amplitude(Q, U, self.model)

    def _step_many_amplitude(
        self, Q: np.ndarray, U: np.ndarray, m: object
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step_many` with amplitudes ``U`` (n,) on the kernel model ``m``."""
        n = Q.shape[0]
        if not np.all(np.isfinite(U)) or np.any(np.abs(U) > 3.0 + 1e-12):
            raise ParameterError("inputs contain amplitudes beyond the electrolysis limit ±3 V")
        out = np.full((n, self.dim), np.nan)
        fell = np.ones(n, dtype=bool)
        ok = np.all(np.isfinite(Q), axis=1) & (Q[:, 0] > 0.0) & (Q[:, 0] < math.pi)
        if not ok.any():
            return out, fell
        cp = m.coupling
        q = Q[ok]
        g = self.params.slope
        s0 = np.zeros((q.shape[0], 4 + cp.n + 3))
        s0[:, 0] = g - 0.5 * q[:, 0]
        s0[:, 1] = g + 0.5 * q[:, 0]
        s0[:, 2] = q[:, 1]
        s0[:, 3] = q[:, 2]
        s0[:, 4 : 4 + cp.n_force] = q[:, self._n_mech :]
        t0 = ((q[:, 3] - m.dp[4]) % 1.0) * m.dp[0] if self.clock else np.zeros(q.shape[0])
        amps = np.repeat(U[ok][:, None], self.steps, axis=1)
        tmax = t0 + self.steps * m.mech[dyn.TMAX] * 1.01
        status, t, s, sigma, k = run_batch(m, s0, t0, self.steps, tmax, amps=amps)
        done = (status == dyn.OK) & (k >= self.steps)
        qn = np.empty((q.shape[0], self.dim))
        qn[:, 0] = s[:, 1] - s[:, 0]
        qn[:, 1] = s[:, 2]
        qn[:, 2] = s[:, 3]
        if self.clock:
            c = (t / m.dp[0] + m.dp[4]) % 1.0
            qn[:, 3] = np.where(sigma < 0, (c + 0.5) % 1.0, c)
        qn[:, self._n_mech :] = s[:, 4 : 4 + cp.n_force]
        qn[~done] = np.nan
        out[ok] = qn
        fell[ok] = ~done
        return out, fell

    def step_info(
        self, q: object, u: float | None = None, *, circuit: object = None
    ) -> dict | None:
        """Like :meth:`step`, plus the map iteration's duration [s], length [m] and energies [J].

        Parameters
        ----------
        q : array_like, shape (dim,)
            Section state (see ``state_names``).
        u : float or array, optional
            Input of the iteration (as for :meth:`step`).
        circuit : array_like or "periodic", optional
            The actuator's electrical-circuit states at the section (σ frame,
            :attr:`n_circuit` values). Default None: at rest, so that a charging transient
            enters ``electrical_energy_j``; ``"periodic"``: the states of the periodic orbit
            through ``q`` (:meth:`periodic_circuit`), as on a settled gait.

        Returns
        -------
        dict or None
            ``state``, ``duration_s``, ``length_m``, ``impact_loss_j``, ``actuator_work_j``,
            ``electrical_energy_j`` (sums over the iteration's ``steps`` steps) and
            ``circuit`` (the circuit states at the next section); None on a fall.
        """
        if isinstance(circuit, str):
            if circuit != "periodic":
                raise ParameterError(
                    f"circuit must be None, 'periodic' or {self.n_circuit} values, got {circuit!r}"
                )
            circuit = self.periodic_circuit(q, u)
            if circuit is None:
                return None
        out = self._run(q, u, full=True, circuit=circuit)
        if out is None:
            return None
        s, t, sigma, t0, k, table = out
        cp = self.model.coupling
        return {
            "circuit": s[4 + cp.n_force : 4 + cp.n].copy(),
            "state": self.section_state(s, t, sigma),
            "duration_s": float(t - t0),
            "length_m": float(table[:k, 3].sum()),
            "impact_loss_j": float(table[:k, 9].sum()),
            "actuator_work_j": float(table[:k, 10].sum()),
            "electrical_energy_j": float(table[:k, 11].sum()),
        }

    def periodic_circuit(self, q: object, u: float | None = None) -> np.ndarray | None:
        """Circuit states at the section on the periodic orbit through ``q``; None on a fall.

        The actuator's electrical circuit ``ẋ_c = A_c x_c + B_c v`` does not act on the
        mechanics (docs/walker.md §3), so it is not part of the section state; over one map
        iteration from ``q`` its end state is an affine function ``F(x_c) = M x_c + c`` of its
        start state (the voltage history is fixed by ``q`` and ``u``; the fixed-step RK4 of
        a linear system is linear). On a gait (``q`` a fixed point) the circuit settles on
        the fixed point ``x_c* = (I − M)⁻¹ c``, found here from ``1 + n_circuit`` map
        iterations (exact up to rounding; ``|eig M| < 1`` because the circuit is stable).

        Parameters
        ----------
        q : array_like, shape (dim,)
            Section state (a gait's, for the result to mean a settled circuit).
        u : float or array, optional
            Input of the iteration (as for :meth:`step`).

        Returns
        -------
        ndarray, shape (n_circuit,) or None
            Circuit states (σ frame; balanced realisation of the admittance).

        Examples
        --------
        >>> from ipmc.actuator import LinearActuator
        >>> from ipmc.walker import WalkerParams, SquareWave, find_gait
        >>> g = find_gait(WalkerParams.chapter(), LinearActuator(n_parallel=4, n_series=3),
        ...               SquareWave(period=0.44, amplitude=2.5))
        >>> xc = g.stride_map.periodic_circuit(g.state)
        >>> bool(np.allclose(g.stride_map.step_info(g.state, circuit=xc)["circuit"], xc))
        True
        """
        n = self.n_circuit
        if n == 0:
            return np.zeros(0)
        cp = self.model.coupling
        sl = slice(4 + cp.n_force, 4 + cp.n)
        out = self._run(q, u)
        if out is None:
            return None
        c = out[0][sl].copy()
        h = max(float(np.max(np.abs(c))), 1e-9)
        M = np.empty((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            out = self._run(q, u, circuit=e)
            if out is None:
                return None
            M[:, j] = (out[0][sl] - c) / h
        return np.linalg.solve(np.eye(n) - M, c)

    def residual(self, q: np.ndarray, q_next: np.ndarray) -> np.ndarray:
        """q_next − q, with the drive phase difference wrapped into [−½, ½)."""
        r = np.asarray(q_next, float) - np.asarray(q, float)
        if self.clock:
            r[3] = (r[3] + 0.5) % 1.0 - 0.5
        return r

    def __repr__(self) -> str:
        return (
            f"StrideMap(steps={self.steps}, state_names={self.state_names}, "
            f"nominal_u={self.nominal_u:g}, inputs={self.inputs!r})"
        )
