"""The walker's equations written plainly and integrated with scipy (second method).

Same model as :mod:`ipmc.walker.dynamics` — swing-phase ODE, heel-strike impact, the
actuator coupling — in plain NumPy, integrated with ``scipy.integrate.solve_ivp`` (DOP853)
with terminal events for the heel strike, the stance-angle switch and the falls, restarting
at every voltage switch. It serves three purposes: the baseline of ``bench/walker.py``, the
independent check in the tests, and the integrator for user-supplied callable drives.

Nothing here calls the compiled kernels: the contact force, the impact and the energies are
derived again, by other routes than the kernel's hand-expanded terms.

* :func:`mass_positions` — the positions of the three point masses and of the feet as
  functions of (θ1, θ2) (the stance foot's arc centre rolls ``r_f θ1`` along the ground);
* :func:`plain_normal_force` — Newton's second law for the whole robot,
  ``F = Σ m_i a_i + M g e_y``, with each mass's acceleration taken as the central second
  difference of its *position* along the trajectory ``q(±ε) = q ± ε q̇ + ½ ε² q̈``
  (Richardson-extrapolated to O(ε⁴); no differentiated kinematics);
* :func:`plain_impact` — Goswami, Thuilot & Espiau (1998)'s impact law generalised to
  round feet and to the actuator's effective inertia ``α r_h²`` on φ: across the
  instantaneous impulse at the new contact point P, (i) the angular momentum of the whole
  robot about P and (ii) the generalised momentum of the old stance leg's rotation about the
  hip (its mass's angular momentum about the hip plus ``α r_h² φ̇``) are conserved; after the
  impact the new stance foot rolls without slip. Two linear equations in (θ̇1⁺, θ̇2⁺);
* :func:`plain_kinetic_energy` — ½ Σ m v² + ½ α r_h² φ̇² from the mass velocities.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ipmc.walker import dynamics as dyn
from ipmc.walker._model import result_from_kernel
from ipmc.walker.drives import KIND_CALLABLE, KIND_SQUARE, KIND_SWITCH

__all__ = [
    "mass_positions",
    "plain_impact",
    "plain_kinetic_energy",
    "plain_normal_force",
    "plain_rhs",
    "simulate_reference",
]

# index of the switching angle in a StanceAngleSwitch's parameter vector (drives.encode)
_DP_PERIOD, _DP_AMP, _DP_DUTY, _DP_BIAS, _DP_PHASE, _DP_ANGLE = range(6)


def _geometry(mech: np.ndarray) -> tuple[float, float, float, float, float, float]:
    m, mh, b, rf, gam = (mech[k] for k in (dyn.M_LEG, dyn.M_HIP, dyn.B_, dyn.RF, dyn.SLOPE))
    return m, mh, b, rf, gam, mech[dyn.L_] - rf


def _tangent_normal(gam: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors along the ground (downhill, forward) and normal to it (up)."""
    return np.array([math.cos(gam), -math.sin(gam)]), np.array([math.sin(gam), math.cos(gam)])


def _along(th: float) -> np.ndarray:
    """Unit vector from a foot's arc centre to the hip of a leg at angle θ (x forward, y up)."""
    return np.array([math.sin(th), math.cos(th)])


def mass_positions(th1: float, th2: float, mech: np.ndarray) -> dict[str, np.ndarray]:
    """Positions [m] of the hip, the two leg masses, the swing foot's arc centre and contact.

    Origin: the stance foot's arc centre at θ1 = 0; it rolls ``r_f θ1`` along the ground
    (x forward, y up; a leg at angle θ points from its foot to the hip along (sin θ, cos θ)).
    """
    _m, _mh, b, rf, gam, d = _geometry(mech)
    et, en = _tangent_normal(gam)
    c1 = rf * th1 * et
    hip = c1 + d * _along(th1)
    c2 = hip - d * _along(th2)
    return {
        "hip": hip,
        "stance": c1 + (d - b) * _along(th1),
        "swing": hip - b * _along(th2),
        "swing_centre": c2,
        "swing_contact": c2 - rf * en,
    }


def plain_normal_force(s: np.ndarray, a1: float, a2: float, mech: np.ndarray) -> float:
    """Ground reaction on the stance foot normal to the slope [N] (Newton's law, see module).

    The second differences with steps ε and 2ε (ε = 10⁻³·√(l/g)) are combined by Richardson
    extrapolation, (4 D(ε) − D(2ε))/3, which cancels the O(ε²) error term.
    """
    m, mh, _b, _rf, gam, _d = _geometry(mech)
    th1, th2, w1, w2 = (float(x) for x in s[:4])

    def reaction(eps: float) -> np.ndarray:
        pts = [
            mass_positions(
                th1 + sg * eps * w1 + 0.5 * sg * sg * eps * eps * a1,
                th2 + sg * eps * w2 + 0.5 * sg * sg * eps * eps * a2,
                mech,
            )
            for sg in (-1.0, 0.0, 1.0)
        ]
        f = np.array([0.0, (mh + 2.0 * m) * mech[dyn.G_]])
        for name, mk in (("hip", mh), ("stance", m), ("swing", m)):
            f += mk * (pts[0][name] - 2.0 * pts[1][name] + pts[2][name]) / (eps * eps)
        return f

    eps = 1e-3 * math.sqrt(mech[dyn.L_] / mech[dyn.G_])
    f = (4.0 * reaction(eps) - reaction(2.0 * eps)) / 3.0
    return float(f @ _tangent_normal(gam)[1])


def _velocities(th1, th2, w1, w2, mech, stance):
    """Velocities [m/s] of the three masses with foot ``stance`` (1 or 2) rolling on the ground.

    ``w1``, ``w2`` are θ̇1, θ̇2 (old labels); the rolling foot's arc centre moves r_f θ̇ e_t.
    """
    _m, _mh, b, rf, gam, d = _geometry(mech)
    et, _en = _tangent_normal(gam)

    def rate(th, w):  # d/dt of a unit vector (sin θ, cos θ)
        return w * np.array([math.cos(th), -math.sin(th)])

    if stance == 1:
        vhip = rf * w1 * et + d * rate(th1, w1)
        return {
            "hip": vhip,
            "stance": rf * w1 * et + (d - b) * rate(th1, w1),
            "swing": vhip - b * rate(th2, w2),
        }
    vhip = rf * w2 * et + d * rate(th2, w2)
    return {
        "hip": vhip,
        "swing": rf * w2 * et + (d - b) * rate(th2, w2),
        "stance": vhip - b * rate(th1, w1),
    }


def _masses(mech):
    return {"hip": mech[dyn.M_HIP], "stance": mech[dyn.M_LEG], "swing": mech[dyn.M_LEG]}


def _rot(r: np.ndarray) -> np.ndarray:
    """The displacement direction of point r when rotated in the θ-increasing sense."""
    return np.array([r[1], -r[0]])


def _momenta(th1, th2, w1, w2, mech, stance):
    """(whole-robot angular momentum about P, old-stance-leg momentum about the hip)."""
    pos = mass_positions(th1, th2, mech)
    vel = _velocities(th1, th2, w1, w2, mech, stance)
    mass = _masses(mech)
    ia = mech[dyn.ALPHA] * mech[dyn.RH] ** 2
    P = pos["swing_contact"]
    h_p = sum(mass[k] * (_rot(pos[k] - P) @ vel[k]) for k in mass)
    h_hip = mass["stance"] * (_rot(pos["stance"] - pos["hip"]) @ vel["stance"]) + ia * (w1 - w2)
    return np.array([h_p, h_hip])


def plain_impact(th1, th2, w1, w2, mech) -> tuple[float, float, float]:
    """Post-impact rates (θ̇1⁺, θ̇2⁺) (old labels) and the normal impulse [N·s] (see module).

    The normal impulse is the change of the robot's linear momentum, normal to the ground.
    """
    pre = _momenta(th1, th2, w1, w2, mech, 1)
    # the post-impact momenta are linear in (θ̇1⁺, θ̇2⁺): columns from unit rates
    Q = np.column_stack(
        [_momenta(th1, th2, 1.0, 0.0, mech, 2), _momenta(th1, th2, 0.0, 1.0, mech, 2)]
    )
    w1p, w2p = np.linalg.solve(Q, pre)
    mass = _masses(mech)
    v0 = _velocities(th1, th2, w1, w2, mech, 1)
    v1 = _velocities(th1, th2, w1p, w2p, mech, 2)
    imp = sum(mass[k] * (v1[k] - v0[k]) for k in mass)
    return float(w1p), float(w2p), float(imp @ _tangent_normal(mech[dyn.SLOPE])[1])


def plain_kinetic_energy(th1, th2, w1, w2, mech, stance: int = 1) -> float:
    """½ Σ m v² + ½ α r_h² (θ̇1 − θ̇2)² [J] with foot ``stance`` rolling (1: θ1's leg)."""
    vel = _velocities(th1, th2, w1, w2, mech, stance)
    mass = _masses(mech)
    ia = mech[dyn.ALPHA] * mech[dyn.RH] ** 2
    return float(0.5 * sum(mass[k] * (vel[k] @ vel[k]) for k in mass) + 0.5 * ia * (w1 - w2) ** 2)


def _plain_hip_height(th1: float, mech: np.ndarray) -> float:
    """Height of the hip above the ground line through the stance contact [m]."""
    _m, _mh, _b, rf, gam, d = _geometry(mech)
    return float(rf + d * math.cos(th1 - gam))


def _square_level(t: float, dp: np.ndarray, amp: float) -> tuple[float, float]:
    """Level of the square wave just after t and the next switching time (drives.SquareWave)."""
    T, duty, bias, ph = dp[_DP_PERIOD], dp[_DP_DUTY], dp[_DP_BIAS], dp[_DP_PHASE]
    c_abs = (t + 1e-9 * T) / T + ph
    n = math.floor(c_abs)
    if c_abs - n < duty:
        return bias + amp, (n + duty - ph) * T
    return bias - amp, (n + 1.0 - ph) * T


def plain_rhs(s: np.ndarray, v: float, model) -> np.ndarray:
    """Time derivative of the kernel state (see ``dynamics.rhs``), plain NumPy."""
    p = model.mech
    cp = model.coupling
    m, mh, b, rf, gam, g = p[dyn.M_LEG], p[dyn.M_HIP], p[dyn.B_], p[dyn.RF], p[dyn.SLOPE], p[dyn.G_]
    rh = p[dyn.RH]
    d = p[dyn.L_] - rf
    th1, th2, w1, w2 = s[0], s[1], s[2], s[3]
    n = cp.n
    x = s[4 : 4 + n]
    e = d - b
    ia = p[dyn.ALPHA] * rh * rh
    w2sq = rf * rf + d * d + 2 * rf * d * math.cos(th1 - gam)
    M = np.array(
        [
            [
                (mh + m) * w2sq + m * (rf * rf + e * e + 2 * rf * e * math.cos(th1 - gam)) + ia,
                -m * b * (rf * math.cos(th2 - gam) + d * math.cos(th1 - th2)) - ia,
            ],
            [0.0, m * b * b + ia],
        ]
    )
    M[1, 0] = M[0, 1]
    dm11 = -2 * rf * math.sin(th1 - gam) * ((mh + m) * d + m * e)
    dm12_1 = m * b * d * math.sin(th1 - th2)
    dm12_2 = m * b * (rf * math.sin(th2 - gam) - d * math.sin(th1 - th2))
    h = np.array([0.5 * dm11 * w1**2 + dm12_2 * w2**2, dm12_1 * w1**2])
    G = np.array(
        [
            -g * ((mh + 2 * m) * (rf * math.sin(gam) + d * math.sin(th1)) - m * b * math.sin(th1)),
            m * g * b * math.sin(th2),
        ]
    )
    y = rh * (th1 - th2)
    f = p[dyn.DFV] * v + cp.Cf @ x - p[dyn.BETA] * rh * (w1 - w2) - p[dyn.KSPR] * y
    tau = rh * f
    acc = np.linalg.solve(M, np.array([tau, -tau]) - h - G)
    xdot = cp.A @ x + cp.Bv * v + cp.By * y
    cur = p[dyn.DE] * v + cp.Ce @ x
    pw = tau * (w1 - w2)
    return np.concatenate(([w1, w2, acc[0], acc[1]], xdot, [v * cur, pw, max(pw, 0.0)]))


def _voltage_segments(model, drive, t, sigma, crossed, amp):
    """(v_rel or callable, segment end) for the drive at time t."""
    kind = model.kind
    if kind == KIND_SQUARE:
        level, t_next = _square_level(t, model.dp, amp)
        return sigma * level, t_next
    if kind == KIND_SWITCH:
        return (amp if crossed else -amp), math.inf
    if kind == KIND_CALLABLE:
        return drive, math.inf
    return 0.0, math.inf


def simulate_reference(
    model,
    drive,
    s0,
    t0,
    n_steps,
    max_time,
    *,
    rtol=1e-9,
    atol=1e-12,
    record=True,
    amps=None,
    return_raw=False,
):
    """Simulate with scipy's DOP853 and events; returns a WalkResult (or raw tuple)."""
    p = model.mech
    gam = p[dyn.SLOPE]
    phimin = p[dyn.PHIMIN]
    tmax_step = p[dyn.TMAX]
    na = model.coupling.n
    s = np.array(s0, float)
    t = float(t0)
    sigma = 1.0
    crossed = False
    k = 0
    t_start = t
    th1_start = s[0]
    e0, w0 = s[4 + na], s[5 + na]
    table = np.zeros((max(n_steps, 1), dyn.N_STEP_COLS))
    rows = []
    status = dyn.OK
    angle = model.dp[_DP_ANGLE]

    def heel(_t, y, *a):
        return y[0] + y[1] - 2 * gam

    heel.terminal = True
    heel.direction = 1.0

    def switch(_t, y, *a):
        return y[0] - angle

    switch.terminal = True
    switch.direction = 1.0

    def horizontal(_t, y, *a):
        return abs(y[0]) - 0.5 * math.pi

    horizontal.terminal = True
    horizontal.direction = 1.0

    while k < n_steps:
        if t >= max_time - 1e-12:
            status = dyn.MAX_TIME
            break
        amp = amps[k] if amps is not None and k < len(amps) else model.dp[_DP_AMP]
        v, t_seg = _voltage_segments(model, drive, t, sigma, crossed, amp)
        t_end = min(t_seg, t_start + tmax_step, max_time)
        if callable(v):
            fv = v
            sg = sigma

            def fun(tt, y, fv=fv, sg=sg):
                return plain_rhs(
                    y, sg * float(fv(tt, np.array([y[0], y[1], y[2], y[3], sg]))), model
                )
        else:

            def fun(tt, y, vv=v):
                return plain_rhs(y, vv, model)

        events = [heel, horizontal]
        if model.kind == KIND_SWITCH and not crossed:
            events.append(switch)
        sol = solve_ivp(
            fun,
            (t, t_end),
            s,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            events=events,
            dense_output=False,
        )
        if record:
            for tt, yy in zip(sol.t, sol.y.T, strict=True):
                vv = sigma * float(fv(tt, np.r_[yy[:4], sigma])) if callable(v) else v
                d = plain_rhs(yy, vv, model)
                rows.append(
                    [
                        tt,
                        yy[0],
                        yy[1],
                        yy[2],
                        yy[3],
                        sigma,
                        sigma * vv,
                        sigma * (p[dyn.DE] * vv + model.coupling.Ce @ yy[4 : 4 + na]),
                        _tau(yy, vv, model),
                        p[dyn.RH] * (yy[0] - yy[1]),
                        plain_normal_force(yy, d[2], d[3], p),
                    ]
                )
        if not np.all(np.isfinite(sol.y[:4, -1])):
            status = dyn.FALL_NONFINITE
            break
        hit = [i for i, te in enumerate(sol.t_events) if len(te)]
        if not hit:
            t = float(sol.t[-1])
            s = sol.y[:, -1].copy()
            if t >= t_start + tmax_step - 1e-12:
                status = dyn.FALL_NO_STRIKE
                break
            if hip_below(s, p):
                status = dyn.FALL_HIP
                break
            continue
        i = hit[0]
        t = float(sol.t_events[i][0])
        s = sol.y_events[i][0].copy()
        if events[i] is horizontal:
            status = dyn.FALL_HORIZONTAL
            break
        if events[i] is switch:
            crossed = True
            continue
        if s[0] - s[1] <= phimin:
            # scuff: continue through (nudge past the root)
            s = s.copy()
            continue_t = t
            sol2 = solve_ivp(
                fun,
                (continue_t, min(continue_t + 1e-6, t_end)),
                s,
                method="DOP853",
                rtol=rtol,
                atol=atol,
            )
            t = float(sol2.t[-1])
            s = sol2.y[:, -1].copy()
            continue
        th1, th2, w1, w2 = s[:4]
        ke_pre = plain_kinetic_energy(th1, th2, w1, w2, p, stance=1)
        w1p, w2p, _lam = plain_impact(th1, th2, w1, w2, p)
        ke_post = plain_kinetic_energy(th1, th2, w1p, w2p, p, stance=2)
        dd = p[dyn.L_] - p[dyn.RF]
        table[k] = [
            t_start,
            t,
            t - t_start,
            dd * (math.sin(th1 - gam) - math.sin(th2 - gam)) + p[dyn.RF] * (th1 - th1_start),
            th1 - th2,
            w1,
            w2,
            w2p,
            w1p,
            ke_pre - ke_post,
            s[5 + na] - w0,
            s[4 + na] - e0,
            1.0 if crossed else 0.0,
        ]
        s[0], s[1], s[2], s[3] = th2, th1, w2p, w1p
        s[4 : 4 + na] *= -1.0
        sigma = -sigma
        crossed = False
        k += 1
        t_start = t
        th1_start = s[0]
        e0, w0 = s[4 + na], s[5 + na]
    rec = np.array(rows) if rows else np.zeros((0, dyn.N_REC_COLS))
    out = (status, t, s, sigma, k, table, rec, len(rec), crossed)
    if return_raw:
        return out
    return result_from_kernel(model, out)


def hip_below(s, p) -> bool:
    return _plain_hip_height(float(s[0]), p) <= 0.0


def _tau(s, v, model) -> float:
    p = model.mech
    rh = p[dyn.RH]
    f = (
        p[dyn.DFV] * v
        + model.coupling.Cf @ s[4 : 4 + model.coupling.n]
        - p[dyn.BETA] * rh * (s[2] - s[3])
        - p[dyn.KSPR] * rh * (s[0] - s[1])
    )
    return float(rh * f)
