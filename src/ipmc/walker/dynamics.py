"""Hybrid dynamics of the compass gait with hip mass and an IPMC hip actuator (chapter §8.4).

Conventions (docs/walker.md §2): absolute leg angles θ1 (stance) and θ2 (swing) from the
vertical, positive when the leg leans forward (the hip ahead of that leg's foot); gravity is
vertical, the ground has slope γ (downhill forward). φ = θ1 − θ2 is the inter-leg angle in
the stance/swing frame. Swing phase:

.. math:: M(q)\\ddot q + h(q, \\dot q) + G(q) = B\\,τ, \\qquad B = [1, -1]^T,

with (point masses, feet of radius r_f rolling without slip, d = l − r_f)

* M11 = ``(m_h + m)|w|²`` + m[r_f² + (d−b)² + 2 r_f (d−b) cos(θ1−γ)],
  ``|w|²`` = r_f² + d² + 2 r_f d cos(θ1−γ);
  M12 = −m b [r_f cos(θ2−γ) + d cos(θ1−θ2)];  M22 = m b²; plus α r_h² on the φ direction
  (the actuator's effective mass, ``coupling="full"``);
* h1 = ½ ∂M11/∂θ1 θ̇1² + ∂M12/∂θ2 θ̇2²,  h2 = ∂M12/∂θ1 θ̇1²;
* G1 = −g[(m_h + 2m)(r_f sin γ + d sin θ1) − m b sin θ1],  G2 = m g b sin θ2.

With r_f = 0 these are Goswami, Thuilot & Espiau's (1998) equations. Heel strike when
θ1 + θ2 = 2γ with φ > φ_min (the swing foot ahead; the mid-stance scuff at φ ≈ 0 is
ignored, as in Goswami et al. and Garcia et al.). The impact is perfectly inelastic
(no slip, no bounce): an impulse at the new contact point, solved in the extended
coordinates (stance-foot position, θ1, θ2), which for point masses is the same as the
conservation of the whole robot's angular momentum about the new contact and of the old
stance leg's about the hip. The legs then swap roles.

This module holds the compiled (numba) kernels: right-hand side, RK4 step with exact
landing on voltage switches, cubic-Hermite event location refined by re-stepping, impact
map and fall checks. The plain scipy version of the same equations is in
:mod:`ipmc.walker._reference`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ipmc._numba_gc import pause_gc_while_compiling
from ipmc.walker.drives import KIND_SQUARE, KIND_SWITCH

pause_gc_while_compiling()  # see ipmc._numba_gc: a tenth of a cold compile was GC

# every kernel: cached, numpy's float semantics (x/0 gives inf, no exception), and no C-callable
# wrapper (nothing takes a kernel's address; the wrappers cost a cold compile about 3 %)
_OPTIONS = {"cache": True, "error_model": "numpy", "no_cfunc_wrapper": True}
_kernel = njit(**_OPTIONS)
# inlined into its callers' numba IR (its own compilation is used only when called from Python):
# the right-hand side (speed) and the small helpers with one call site, whose compilation as
# functions of their own cost more than their inlined copies (current, hip_height and
# _clock_level_amp: 0.98× the instructions of a cold walk; not so the longer ones)
_inlined = njit(**_OPTIONS, inline="always")

# indices into the mechanical parameter vector
M_LEG, M_HIP, A_, B_, L_, RF, G_, SLOPE, RH, ALPHA, BETA, KSPR, DFV, DE, PHIMIN, TMAX = range(16)
# sin γ and cos γ of the slope, kept beside it so the right-hand side calls no trigonometric
# function of a constant (four of its six calls otherwise)
SIN_SLOPE, COS_SLOPE = 16, 17
N_MECH = 18

# indices into a drive's parameter vector (drives.SquareWave/StanceAngleSwitch.encode)
DP_PERIOD, DP_AMP, DP_DUTY, DP_BIAS, DP_PHASE, DP_ANGLE = range(6)

# status codes
OK = 0
MAX_TIME = 1
FALL_HORIZONTAL = 10
FALL_HIP = 11
FALL_NO_STRIKE = 12
FALL_FLIGHT = 13
FALL_NONFINITE = 14

FALL_REASONS = {
    FALL_HORIZONTAL: "stance leg past horizontal",
    FALL_HIP: "hip at or below ground",
    FALL_NO_STRIKE: "no heel strike within the time bound",
    FALL_FLIGHT: "negative normal force (flight)",
    FALL_NONFINITE: "numerical blow-up",
}

# per-step table columns
STEP_COLS = (
    "t_start_s",
    "t_impact_s",
    "period_s",
    "length_m",
    "hip_angle_rad",
    "stance_rate_pre_rad_per_s",
    "swing_rate_pre_rad_per_s",
    "stance_rate_post_rad_per_s",
    "swing_rate_post_rad_per_s",
    "impact_loss_j",
    "actuator_work_j",
    "electrical_energy_j",
    "switched",
)
N_STEP_COLS = len(STEP_COLS)

# time-series record columns (one row per recorded integrator step; ``_model.result_from_kernel``)
REC_COLS = (
    "time_s",
    "stance_angle_rad",
    "swing_angle_rad",
    "stance_rate_rad_per_s",
    "swing_rate_rad_per_s",
    "stance_sign",
    "voltage_v",
    "current_a",
    "hip_torque_n_m",
    "actuator_displacement_m",  # stance/swing frame (times the stance sign: physical)
    "normal_force_n",
)
N_REC_COLS = len(REC_COLS)


@_inlined
def mass_matrix(th1, th2, mech):
    m = mech[M_LEG]
    mh = mech[M_HIP]
    b = mech[B_]
    rf = mech[RF]
    gam = mech[SLOPE]
    d = mech[L_] - rf
    w2 = rf * rf + d * d + 2.0 * rf * d * math.cos(th1 - gam)
    e = d - b
    m11 = (mh + m) * w2 + m * (rf * rf + e * e + 2.0 * rf * e * math.cos(th1 - gam))
    m12 = -m * b * (rf * math.cos(th2 - gam) + d * math.cos(th1 - th2))
    m22 = m * b * b
    ia = mech[ALPHA] * mech[RH] * mech[RH]
    return m11 + ia, m12 - ia, m22 + ia


@_kernel
def kinetic_energy(th1, th2, w1, w2, mech):
    m11, m12, m22 = mass_matrix(th1, th2, mech)
    return 0.5 * (m11 * w1 * w1 + 2.0 * m12 * w1 * w2 + m22 * w2 * w2)


@_kernel
def potential_energy(th1, th2, mech):
    m = mech[M_LEG]
    mh = mech[M_HIP]
    b = mech[B_]
    rf = mech[RF]
    gam = mech[SLOPE]
    d = mech[L_] - rf
    yh = rf * math.cos(gam) - rf * math.sin(gam) * (th1 - gam) + d * math.cos(th1)
    return mech[G_] * ((mh + 2.0 * m) * yh - m * b * math.cos(th1) - m * b * math.cos(th2))


@_inlined
def hip_height(th1, mech):
    """Height of the hip above the ground, normal to the slope [m]."""
    rf = mech[RF]
    return rf + (mech[L_] - rf) * math.cos(th1 - mech[SLOPE])


@_inlined
def accelerations(th1, th2, w1, w2, tau, mech):
    """(θ̈1, θ̈2) of the swing phase for the hip torque ``tau`` [N·m] (module equations).

    The same M, h and G as :func:`mass_matrix`, with the sines and cosines of the angle
    differences expanded from those of θ1, θ2 and γ (four transcendental calls, not eleven;
    sin γ and cos γ come precomputed in ``mech``).
    """
    m = mech[M_LEG]
    mh = mech[M_HIP]
    b = mech[B_]
    rf = mech[RF]
    g = mech[G_]
    d = mech[L_] - rf
    s1 = math.sin(th1)
    c1 = math.cos(th1)
    s2 = math.sin(th2)
    c2 = math.cos(th2)
    sg = mech[SIN_SLOPE]
    cg = mech[COS_SLOPE]
    c1g = c1 * cg + s1 * sg  # cos(θ1 − γ)
    s1g = s1 * cg - c1 * sg  # sin(θ1 − γ)
    c2g = c2 * cg + s2 * sg  # cos(θ2 − γ)
    s2g = s2 * cg - c2 * sg  # sin(θ2 − γ)
    c12 = c1 * c2 + s1 * s2  # cos(θ1 − θ2)
    s12 = s1 * c2 - c1 * s2  # sin(θ1 − θ2)
    e = d - b
    ia = mech[ALPHA] * mech[RH] * mech[RH]
    m11 = (mh + m) * (rf * rf + d * d + 2.0 * rf * d * c1g)
    m11 += m * (rf * rf + e * e + 2.0 * rf * e * c1g) + ia
    m12 = -m * b * (rf * c2g + d * c12) - ia
    m22 = m * b * b + ia
    dm11 = -2.0 * rf * s1g * ((mh + m) * d + m * e)
    dm12_1 = m * b * d * s12
    dm12_2 = m * b * (rf * s2g - d * s12)
    h1 = 0.5 * dm11 * w1 * w1 + dm12_2 * w2 * w2
    h2 = dm12_1 * w1 * w1
    g1 = -g * ((mh + 2.0 * m) * (rf * sg + d * s1) - m * b * s1)
    g2 = m * g * b * s2
    r1 = tau - h1 - g1
    r2 = -tau - h2 - g2
    det = m11 * m22 - m12 * m12
    a1 = (m22 * r1 - m12 * r2) / det
    a2 = (m11 * r2 - m12 * r1) / det
    return a1, a2


@_inlined
def hip_torque(s, v, mech, Cf):
    """Actuator torque on φ [N·m] (excluding the effective-mass term, which is in M)."""
    n = Cf.size
    f = mech[DFV] * v
    for i in range(n):
        f += Cf[i] * s[4 + i]
    rh = mech[RH]
    f -= mech[BETA] * rh * (s[2] - s[3]) + mech[KSPR] * rh * (s[0] - s[1])
    return rh * f


# inlined at numba's level into the RK4 stages and the kernel: as a plain call (eight array
# arguments) a stride took 2.4× longer (bench/basin.py); the numbers are bitwise the same
@_inlined
def rhs(s, v, mech, A, Bv, By, Cf, Ce, out):
    """Time derivative of s = [θ1, θ2, ω1, ω2, x_act…, E_el, W_act, W_act⁺] into ``out``."""
    th1 = s[0]
    th2 = s[1]
    w1 = s[2]
    w2 = s[3]
    n = Cf.size
    tau = hip_torque(s, v, mech, Cf)
    a1, a2 = accelerations(th1, th2, w1, w2, tau, mech)
    out[0] = w1
    out[1] = w2
    out[2] = a1
    out[3] = a2
    y = mech[RH] * (th1 - th2)
    for i in range(n):
        acc = Bv[i] * v + By[i] * y
        for j in range(n):
            acc += A[i, j] * s[4 + j]
        out[4 + i] = acc
    cur = mech[DE] * v
    for i in range(n):
        cur += Ce[i] * s[4 + i]
    p = tau * (w1 - w2)
    out[4 + n] = v * cur
    out[5 + n] = p
    out[6 + n] = p if p > 0.0 else 0.0


@_inlined
def current(s, v, mech, Ce):
    cur = mech[DE] * v
    for i in range(Ce.size):
        cur += Ce[i] * s[4 + i]
    return cur


@_kernel
def normal_force(s, a1, a2, mech):
    """Ground reaction on the stance foot, normal to the slope [N]."""
    m = mech[M_LEG]
    mh = mech[M_HIP]
    b = mech[B_]
    rf = mech[RF]
    d = mech[L_] - rf
    th1 = s[0]
    th2 = s[1]
    w1 = s[2]
    w2 = s[3]
    c1 = math.cos(th1)
    s1 = math.sin(th1)
    c2 = math.cos(th2)
    s2 = math.sin(th2)
    sg = mech[SIN_SLOPE]
    cg = mech[COS_SLOPE]
    et_x = cg
    et_y = -sg
    # hip acceleration
    wx = rf * et_x + d * c1
    wy = rf * et_y - d * s1
    ahx = a1 * wx - w1 * w1 * d * s1
    ahy = a1 * wy - w1 * w1 * d * c1
    # stance-leg mass
    a1x = ahx - b * (a1 * c1 - w1 * w1 * s1)
    a1y = ahy - b * (-a1 * s1 - w1 * w1 * c1)
    # swing-leg mass
    a2x = ahx - b * (a2 * c2 - w2 * w2 * s2)
    a2y = ahy - b * (-a2 * s2 - w2 * w2 * c2)
    fx = mh * ahx + m * (a1x + a2x)
    fy = mh * ahy + m * (a1y + a2y) + (mh + 2.0 * m) * mech[G_]
    return fx * sg + fy * cg


@_kernel
def _momentum(xd, yd, w1, w2, c1, s1, c2, s2, mech):
    """Generalised momenta ``Me q̇`` in the extended coordinates (x, y, θ1, θ2) of
    :func:`impact` for the rates ``q̇ = (ẋ, ẏ, θ̇1, θ̇2)``: (p_x, p_y) [kg·m/s] and
    (p_θ1, p_θ2) [kg·m²/s], from the velocities of the hip, stance and swing masses."""
    m = mech[M_LEG]
    mh = mech[M_HIP]
    b = mech[B_]
    d = mech[L_] - mech[RF]
    ia = mech[ALPHA] * mech[RH] * mech[RH]
    vhx = xd + d * c1 * w1
    vhy = yd - d * s1 * w1
    v1x = xd + (d - b) * c1 * w1
    v1y = yd - (d - b) * s1 * w1
    v2x = vhx - b * c2 * w2
    v2y = vhy + b * s2 * w2
    px = mh * vhx + m * (v1x + v2x)
    py = mh * vhy + m * (v1y + v2y)
    p1 = d * (c1 * (mh * vhx + m * v2x) - s1 * (mh * vhy + m * v2y))
    p1 += m * (d - b) * (c1 * v1x - s1 * v1y) + ia * (w1 - w2)
    p2 = m * b * (s2 * v2y - c2 * v2x) - ia * (w1 - w2)
    return px, py, p1, p2


@_kernel
def impact(th1, th2, w1, w2, mech):
    """Post-impact rates (old labels) of the perfectly inelastic heel strike.

    Extended coordinates q = (x, y of the stance-foot arc centre, θ1, θ2) with mass matrix
    ``Me``; the impulse λ acts at the swing foot's contact point, whose velocity ``Jc q̇``
    is zero after the strike. The impulse equations ``Me (q̇⁺ − q̇⁻) = Jcᵀ λ, Jc q̇⁺ = 0``
    are solved in the null space of ``Jc`` (``Jc`` starts with the identity on (x, y)):
    ``q̇⁺ = N ω⁺`` with ``N = [−Jc[:, 2:]; I]``, so ``Nᵀ Me N ω⁺ = Nᵀ Me q̇⁻`` (2 × 2) and
    λ = the (x, y) rows of ``Me (q̇⁺ − q̇⁻)``. Returns ω1⁺, ω2⁺ and the normal impulse [N·s].
    """
    rf = mech[RF]
    d = mech[L_] - rf
    c1 = math.cos(th1)
    s1 = math.sin(th1)
    c2 = math.cos(th2)
    s2 = math.sin(th2)
    sg = mech[SIN_SLOPE]
    cg = mech[COS_SLOPE]
    et_x = cg
    et_y = -sg
    # columns of N: the (x, y) rates that keep the new contact point at rest per unit θ̇1, θ̇2
    n1x = -d * c1
    n1y = d * s1
    n2x = d * c2 + rf * et_x
    n2y = rf * et_y - d * s2
    ax, ay, a1, a2 = _momentum(n1x, n1y, 1.0, 0.0, c1, s1, c2, s2, mech)
    bx, by, b1, b2 = _momentum(n2x, n2y, 0.0, 1.0, c1, s1, c2, s2, mech)
    px, py, p1, p2 = _momentum(rf * w1 * et_x, rf * w1 * et_y, w1, w2, c1, s1, c2, s2, mech)
    h11 = n1x * ax + n1y * ay + a1
    h12 = n1x * bx + n1y * by + b1
    h21 = n2x * ax + n2y * ay + a2
    h22 = n2x * bx + n2y * by + b2
    r1 = n1x * px + n1y * py + p1
    r2 = n2x * px + n2y * py + p2
    det = h11 * h22 - h12 * h21
    w1p = (h22 * r1 - h12 * r2) / det
    w2p = (h11 * r2 - h21 * r1) / det
    lam_x = w1p * ax + w2p * bx - px
    lam_y = w1p * ay + w2p * by - py
    return w1p, w2p, lam_x * sg + lam_y * cg


@_kernel
def _rk4(s, k1, v, h, mech, A, Bv, By, Cf, Ce, k2, k3, k4, tmp, out):
    n = s.size
    # the three later stages in one loop: one inlined copy of the right-hand side, not three
    # (a third of the compile time; the same arithmetic, so the same numbers bitwise)
    for stage in range(3):
        if stage == 0:
            c, k_in, k_out = 0.5, k1, k2
        elif stage == 1:
            c, k_in, k_out = 0.5, k2, k3
        else:
            c, k_in, k_out = 1.0, k3, k4
        for i in range(n):
            tmp[i] = s[i] + c * h * k_in[i]
        rhs(tmp, v, mech, A, Bv, By, Cf, Ce, k_out)
    for i in range(n):
        out[i] = s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@_inlined
def _clock_level_amp(t, dp, amp):
    """Physical square-wave voltage of amplitude ``amp`` [V] just after time t [s], and the
    next switching time [s]."""
    T = dp[DP_PERIOD]
    duty = dp[DP_DUTY]
    bias = dp[DP_BIAS]
    ph = dp[DP_PHASE]
    eps = 1e-9 * T
    c_abs = (t + eps) / T + ph
    n = math.floor(c_abs)
    c = c_abs - n
    if c < duty:
        level = bias + amp
        t_next = (n + duty - ph) * T
    else:
        level = bias - amp
        t_next = (n + 1.0 - ph) * T
    return level, t_next


@_kernel
def _hermite_root(g0, g1, d0, d1, h):
    """Root in (0, h] of the cubic Hermite interpolant with g0 < 0 ≤ g1."""
    lo = 0.0
    hi = 1.0
    for _ in range(50):
        x = 0.5 * (lo + hi)
        x2 = x * x
        x3 = x2 * x
        p = (
            (2 * x3 - 3 * x2 + 1) * g0
            + (x3 - 2 * x2 + x) * h * d0
            + (-2 * x3 + 3 * x2) * g1
            + (x3 - x2) * h * d1
        )
        if p < 0.0:
            lo = x
        else:
            hi = x
    return hi * h


@_kernel
def walk_kernel(
    s,
    t0,
    sigma0,
    n_steps,
    max_time,
    h,
    mech,
    A,
    Bv,
    By,
    Cf,
    Ce,
    kind,
    dp,
    amps,
    record,
    rec_every,
    table,
    rec,
):
    """Integrate the hybrid walker for ``n_steps`` heel strikes (or until a fall/max_time).

    State ``s`` is in the stance/swing frame: actuator states are multiplied by σ (+1 when
    leg A is in stance), so that every step sees the same equations; the physical voltage is
    σ·v_rel. ``s`` holds the start state and is advanced in place. With ``record``, the
    state at the start of every ``rec_every``-th integrator step goes into a row of ``rec``;
    ``rec_every = 0`` starts at every step and, whenever ``rec`` is full, keeps every other
    row and doubles the stride (the record then spans the whole run at uniform decimation).
    Returns (status, t, s, sigma, steps_done, table, rec, n_rec, crossed); only the first
    ``steps_done`` rows of ``table`` and ``n_rec`` rows of ``rec`` are written.

    The caller allocates the output arrays: ``table`` with at least ``max(n_steps, 1)`` rows
    of :data:`N_STEP_COLS` and ``rec`` with at least one row of :data:`N_REC_COLS` (numba
    then compiles no two-dimensional allocation, and :func:`walk_batch` reuses them).
    """
    ns = s.size
    na = Cf.size
    t = t0
    sigma = sigma0
    # allocated here, not passed in: LLVM then knows they alias nothing (a stride took 1.03–1.06×
    # as long with rows of one caller's array); np.empty, as every entry is written first
    k1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    tmp = np.empty(ns)
    s_new = np.empty(ns)
    s_ev = np.empty(ns)
    ncol = N_REC_COLS
    rec_max = rec.shape[0]
    n_rec = 0
    every = rec_every if rec_every > 0 else 1
    n_iter = 0
    gam = mech[SLOPE]
    phimin = mech[PHIMIN]
    tmax_step = mech[TMAX]
    status = OK
    k = 0
    t_start = t
    crossed = False
    e_el0 = s[4 + na]
    w0 = s[5 + na]
    th1_start = s[0]
    while k < n_steps:
        if t >= max_time - 1e-12:
            status = MAX_TIME
            break
        amp = amps[k] if k < amps.size else dp[DP_AMP]
        # voltage in the stance/swing frame, constant over the step
        hh = h
        if kind == KIND_SQUARE:
            level, t_next = _clock_level_amp(t, dp, amp)
            v = sigma * level
            if t_next - t < hh:
                hh = t_next - t
        elif kind == KIND_SWITCH:
            v = amp if crossed else -amp
        else:
            v = 0.0
        if t + hh > max_time:
            hh = max_time - t
        rhs(s, v, mech, A, Bv, By, Cf, Ce, k1)
        nf = normal_force(s, k1[2], k1[3], mech)
        if record and n_iter % every == 0 and n_rec == rec_max and rec_every == 0:
            half = (n_rec + 1) // 2
            for r in range(half):
                for c in range(ncol):
                    rec[r, c] = rec[2 * r, c]
            n_rec = half
            every *= 2
        if record and n_iter % every == 0 and n_rec < rec_max:
            rec[n_rec, 0] = t
            rec[n_rec, 1] = s[0]
            rec[n_rec, 2] = s[1]
            rec[n_rec, 3] = s[2]
            rec[n_rec, 4] = s[3]
            rec[n_rec, 5] = sigma
            rec[n_rec, 6] = sigma * v
            rec[n_rec, 7] = sigma * current(s, v, mech, Ce)
            rec[n_rec, 8] = hip_torque(s, v, mech, Cf)
            rec[n_rec, 9] = mech[RH] * (s[0] - s[1])
            rec[n_rec, 10] = nf
            n_rec += 1
        n_iter += 1
        if nf < 0.0:
            status = FALL_FLIGHT
            break
        _rk4(s, k1, v, hh, mech, A, Bv, By, Cf, Ce, k2, k3, k4, tmp, s_new)
        # events: heel strike (g = θ1 + θ2 − 2γ upward with φ > φ_min), stance switch
        ev = 0
        tau_ev = hh
        g0 = s[0] + s[1] - 2.0 * gam
        g1 = s_new[0] + s_new[1] - 2.0 * gam
        if g0 < 0.0 <= g1 and s_new[0] - s_new[1] > phimin:
            tau_ev = _hermite_root(g0, g1, s[2] + s[3], s_new[2] + s_new[3], hh)
            ev = 1
        if kind == KIND_SWITCH and not crossed:
            a0 = s[0] - dp[DP_ANGLE]
            a1_ = s_new[0] - dp[DP_ANGLE]
            if a0 < 0.0 <= a1_:
                tau2 = _hermite_root(a0, a1_, s[2], s_new[2], hh)
                if ev == 0 or tau2 < tau_ev:
                    tau_ev = tau2
                    ev = 2
        if ev > 0:
            # land on the event: re-step with the located length, then one secant correction
            for _it in range(2):
                _rk4(s, k1, v, tau_ev, mech, A, Bv, By, Cf, Ce, k2, k3, k4, tmp, s_ev)
                if ev == 1:
                    ge = s_ev[0] + s_ev[1] - 2.0 * gam
                    gd = s_ev[2] + s_ev[3]
                else:
                    ge = s_ev[0] - dp[DP_ANGLE]
                    gd = s_ev[2]
                if gd != 0.0:
                    tau_ev = tau_ev - ge / gd
                if tau_ev < 0.0:
                    tau_ev = 0.0
            _rk4(s, k1, v, tau_ev, mech, A, Bv, By, Cf, Ce, k2, k3, k4, tmp, s_ev)
            t = t + tau_ev
            for i in range(ns):
                s[i] = s_ev[i]
            if ev == 2:
                crossed = True
                continue
            # heel strike
            th1 = s[0]
            th2 = s[1]
            w1 = s[2]
            w2 = s[3]
            ke_pre = kinetic_energy(th1, th2, w1, w2, mech)
            w1p, w2p, lam = impact(th1, th2, w1, w2, mech)
            ke_post = kinetic_energy(th2, th1, w2p, w1p, mech)
            d = mech[L_] - mech[RF]
            row = table[k]
            row[0] = t_start
            row[1] = t
            row[2] = t - t_start
            row[3] = d * (math.sin(th1 - gam) - math.sin(th2 - gam)) + mech[RF] * (th1 - th1_start)
            row[4] = th1 - th2
            row[5] = w1
            row[6] = w2
            row[7] = w2p
            row[8] = w1p
            row[9] = ke_pre - ke_post
            row[10] = s[5 + na] - w0
            row[11] = s[4 + na] - e_el0
            row[12] = 1.0 if crossed else 0.0
            # swap legs
            s[0] = th2
            s[1] = th1
            s[2] = w2p
            s[3] = w1p
            for i in range(na):
                s[4 + i] = -s[4 + i]
            sigma = -sigma
            crossed = False
            k += 1
            t_start = t
            e_el0 = s[4 + na]
            w0 = s[5 + na]
            th1_start = s[0]
            continue
        t = t + hh
        for i in range(ns):
            s[i] = s_new[i]
        ok = True
        for i in range(4):
            if not math.isfinite(s[i]):
                ok = False
        if not ok:
            status = FALL_NONFINITE
            break
        if abs(s[0]) >= 0.5 * math.pi:
            status = FALL_HORIZONTAL
            break
        if hip_height(s[0], mech) <= 0.0:
            status = FALL_HIP
            break
        if t - t_start > tmax_step:
            status = FALL_NO_STRIKE
            break
    return status, t, s, sigma, k, table, rec, n_rec, crossed


@_kernel
def walk_batch(
    S, T0, sigma0, n_steps, max_time, h, mech, A, Bv, By, Cf, Ce, kind, dp, amps,
    status, t_out, sig_out, k_out, table, rec,
):  # fmt: skip
    """:func:`walk_kernel` (not recording) from each row of ``S`` in one compiled call.

    ``S`` holds one start state per row, each advanced in place to its end state; ``T0``,
    ``max_time``: start times and time bounds per row [s]; ``amps`` (rows, ≥ 0): the
    per-step amplitudes of each row. The other results go into the caller's arrays, one
    entry per start: ``status`` (int64), ``t_out``, ``sig_out`` and ``k_out`` (int64, steps
    done); ``table`` and ``rec`` are the buffers of :func:`walk_kernel`, reused from row to
    row.
    """
    for i in range(S.shape[0]):
        st, t, _s, sg, k, _tab, _rec, _nr, _cr = walk_kernel(
            S[i],
            T0[i],
            sigma0,
            n_steps,
            max_time[i],
            h,
            mech,
            A,
            Bv,
            By,
            Cf,
            Ce,
            kind,
            dp,
            amps[i],
            np.bool_(False),  # not the literals: they would compile a second walk_kernel
            np.int64(1),
            table,
            rec,
        )
        status[i] = st
        t_out[i] = t
        sig_out[i] = sg
        k_out[i] = k
