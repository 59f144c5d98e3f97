"""Equations of motion of the free-floating planar chain (chapter §8.5, design.md §8).

Coordinates (minimal): ``q = (x, y, θ_1, …, θ_n)`` — the head tip position [m] and the
heading of each link [rad] (link 1 is the head). Link ``i`` runs from its front node ``P_i``
back to ``P_{i+1} = P_i − ℓ_i e_i`` with ``e_i = (cos θ_i, sin θ_i)``; a point at arc length
``s ∈ [0, ℓ_i]`` behind ``P_i`` moves with ``v = J_i(s) q̇``. The joint angles are
``φ_j = θ_{j+1} − θ_j``.

*Inertial fluids* (:class:`~ipmc.swimmer.fluid.StripTheory`): the kinetic energy of body and
fluid is ``T = ½ q̇ᵀ M(q) q̇`` with
``M = Σ_i ∫ J_iᵀ (μ_i I + m_{a,i} n_i n_iᵀ) J_i ds`` (μ line density, m_a strip added mass,
``n_i`` the link normal). The state holds the generalised momenta ``p = M q̇``; Lagrange's
equations give

    q̇ = M⁻¹ p,   ṗ_k = ½ q̇ᵀ (∂M/∂q_k) q̇ + Q_k,

so the momenta conjugate to ``x`` and ``y`` — the total momentum of body plus fluid
(the fluid impulse of strip theory) — change only by the drag forces and are conserved exactly
without them. ``Q`` holds the joint moments (IPMC moment, spring ``−k φ``, damping ``−c φ̇``)
and the strip drag, ``Q = Σ ∫ J_iᵀ f ds``.

*Stokes RFT* (no inertia): force and moment balance ``(R(q) + C_joint) q̇ = B (τ_act − k φ)``
with the resistance matrix ``R = Σ ∫ J_iᵀ (c_n n nᵀ + c_t e eᵀ) J_i ds``.

IPMC joints: each joint's moment is ``τ_act = M0 · G(s) · v / V_ref`` with
``G = P1_ion / P1_Na(0)`` (design.md §8), realised in state space and integrated together
with the film circuit (current ``i = Y_film(s) v``) and four energy accumulators: actuator
work ``∫ τ_act φ̇``, joint damping loss ``∫ c φ̇²``, fluid work ``∫ f·v`` and electrical energy
``∫ v i``.

The inner loops are compiled with numba (``cache=True``) — a fixed-step classical RK4 over
the whole run costs a few microseconds per step. :func:`_integrate` writes its four stages as
one loop around a single call of the right-hand side, so that numba compiles that call once,
not four times (cold-start compile time, issue 15). The kernel's
parameters are one named tuple, :class:`KernelPack`, that travels into compiled code in the
five-array form of :func:`kernel_args`. Set numba's own
``NUMBA_DISABLE_JIT=1`` to run the identical code in pure Python (coverage, debugging); the
former ``IPMC_NO_NUMBA=1`` still works for one release, with a ``DeprecationWarning``.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import numba
import numpy as np

from ipmc._lti import realize
from ipmc._numba_gc import pause_gc_while_compiling
from ipmc._rk4 import make_rk4_step
from ipmc.actuator import IonModel, get_ion
from ipmc.errors import ParameterError
from ipmc.swimmer.fluid import StokesRFT, StripTheory, gauss_points
from ipmc.swimmer.params import SwimmerParams

pause_gc_while_compiling()  # see ipmc._numba_gc: a tenth of a cold compile was GC

__all__ = [
    "KernelPack",
    "kernel_args",
    "SwimmerModel",
    "build_model",
    "resolve_ions",
    "body_fluid_momentum",
    "body_fluid_angular_momentum",
    "rhs_numpy",
    "rhs_plain",
    "HAVE_NUMBA",
]

_LEGACY_NO_JIT = bool(os.environ.get("IPMC_NO_NUMBA"))
if _LEGACY_NO_JIT:
    warnings.warn(
        "IPMC_NO_NUMBA is deprecated and will be removed in the next release; set numba's "
        "NUMBA_DISABLE_JIT=1 instead",
        DeprecationWarning,
        stacklevel=2,
    )
    _JIT = False
else:
    _JIT = not numba.config.DISABLE_JIT


# no C-callable wrapper: nothing takes a kernel's address (the wrappers cost a cold compile
# about 3 %)
_OPTIONS = {"cache": True, "no_cfunc_wrapper": True}


def _njit(f):
    return numba.njit(**_OPTIONS)(f) if _JIT else f


def _njit_inline(f):
    """:func:`_njit` with ``inline="always"``: numba inlines the function's IR at each call
    site instead of compiling and linking a separate function."""
    return numba.njit(**_OPTIONS, inline="always")(f) if _JIT else f


HAVE_NUMBA = _JIT
"""True when the kernels run compiled (False under ``NUMBA_DISABLE_JIT=1``)."""


class KernelPack(NamedTuple):
    """Parameters of the compiled swimmer kernel (SI units; n links, G Gauss points,
    n − 1 joints, nz actuator + circuit states)."""

    inertial: bool  #: strip theory (momenta in the state) or Stokes (no inertia)
    L: np.ndarray  #: (n,) link lengths [m]
    mu: np.ndarray  #: (n,) line density of body [kg/m]
    am: np.ndarray  #: (n,) added mass per length [kg/m]
    cdn: np.ndarray  #: (n,) normal (form) drag coefficient [kg/m²]
    cft: np.ndarray  #: (n,) skin-friction coefficient [kg/(m^1.5 s^0.5)]
    cn: np.ndarray  #: (n,) Stokes normal resistance [N·s/m²]
    ct: np.ndarray  #: (n,) Stokes tangential resistance [N·s/m²]
    xg: np.ndarray  #: (G,) Gauss points on [0, 1]
    wg: np.ndarray  #: (G,) Gauss weights
    kj: np.ndarray  #: (n − 1,) joint stiffness [N·m/rad]
    cj: np.ndarray  #: (n − 1,) joint damping [N·m·s/rad]
    Az: np.ndarray  #: (nz, nz) actuator + circuit state matrix
    Bz: np.ndarray  #: (nz, n − 1) input matrix (joint voltages)
    Ct: np.ndarray  #: (n − 1, nz) moment output [N·m]
    Dt: np.ndarray  #: (n − 1,) moment feedthrough [N·m/V]
    Ci: np.ndarray  #: (n − 1, nz) current output [A]
    Di: np.ndarray  #: (n − 1,) current feedthrough [A/V]


N_ACC = 4  # accumulators: actuator work, damping loss, fluid work, electrical energy


def kernel_args(pk: KernelPack) -> tuple:
    """The compiled kernel's form of ``pk``: five arrays instead of seventeen.

    ``(inertial, links, gauss, joints, Zin, Zout)`` with ``links`` (7, n) the rows L, mu,
    am, cdn, cft, cn, ct; ``gauss`` (2, G) xg, wg; ``joints`` (4, n − 1) kj, cj, Dt, Di;
    ``Zin = [Az | Bz]`` (nz, nz + n − 1) and ``Zout = [Ct; Ci]`` (2(n − 1), nz). Every
    compiled call that carries the parameters lowers each array's fields and reference
    count; with seventeen arrays that was most of the swimmer's compile time.

    Parameters
    ----------
    pk : KernelPack
        The model's parameters (SI units).

    Returns
    -------
    tuple
        ``(inertial, links, gauss, joints, Zin, Zout)`` as above, C-contiguous float arrays.

    Examples
    --------
    >>> k = kernel_args(build_model(SwimmerParams.chapter()).pack)
    >>> k[0], k[1].shape, k[3].shape
    (True, (7, 3), (4, 2))
    """
    # stacking copies into new C-contiguous float arrays (the pack's arrays are float)
    return (
        bool(pk.inertial),
        np.vstack([pk.L, pk.mu, pk.am, pk.cdn, pk.cft, pk.cn, pk.ct]),
        np.vstack([pk.xg, pk.wg]),
        np.vstack([pk.kj, pk.cj, pk.Dt, pk.Di]),
        np.hstack([pk.Az, pk.Bz]),
        np.vstack([pk.Ct, pk.Ci]),
    )


# --------------------------------------------------------------------------- compiled kernel


@_njit
def _copy(dst, src):
    """``dst[:] = src`` element by element: numba compiles an array-to-slice assignment with
    its shape-mismatch error message (string formatting), seconds of compile time for one
    copy on every cold start."""
    for k in range(src.size):
        dst[k] = src[k]


# inlined: its one call site in _rhs then costs less compile time than a function of its own
# (cold `ipmc swim` 0.95× the CPU time, 3 interleaved pairs)
@_njit_inline
def _chol_solve(A, b, x, Lc):
    """Solve ``A x = b`` for symmetric positive definite ``A`` by Cholesky (``Lc`` receives the
    factor; a non-positive pivot gives NaN)."""
    n = b.size
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= Lc[j, k] * Lc[j, k]
        d = math.sqrt(s) if s > 0.0 else math.nan
        Lc[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= Lc[i, k] * x[k]
        x[i] = s / Lc[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= Lc[k, i] * x[k]
        x[i] = s / Lc[i, i]


@_njit
def _assemble(inertial, y, co, si, L, mu, am, cn, ct, xg, wg, A, J0, J1):
    """Mass matrix M(q) (inertial) or resistance matrix R(q) (Stokes) into A."""
    nl = L.size
    nq = nl + 2
    for i in range(nl):
        co[i] = math.cos(y[2 + i])
        si[i] = math.sin(y[2 + i])
    for a in range(nq):
        for b in range(nq):
            A[a, b] = 0.0
    for i in range(nl):
        n0 = -si[i]
        n1 = co[i]
        if inertial:
            W00 = mu[i] + am[i] * n0 * n0
            W01 = am[i] * n0 * n1
            W11 = mu[i] + am[i] * n1 * n1
        else:
            W00 = cn[i] * n0 * n0 + ct[i] * co[i] * co[i]
            W01 = cn[i] * n0 * n1 + ct[i] * co[i] * si[i]
            W11 = cn[i] * n1 * n1 + ct[i] * si[i] * si[i]
        m = 3 + i
        J0[0] = 1.0
        J1[0] = 0.0
        J0[1] = 0.0
        J1[1] = 1.0
        for j in range(i):
            J0[2 + j] = L[j] * si[j]
            J1[2 + j] = -L[j] * co[j]
        for g in range(xg.size):
            s = L[i] * xg[g]
            w = L[i] * wg[g]
            J0[2 + i] = s * si[i]
            J1[2 + i] = -s * co[i]
            for a in range(m):
                wa0 = w * (W00 * J0[a] + W01 * J1[a])
                wa1 = w * (W01 * J0[a] + W11 * J1[a])
                for b in range(a, m):
                    A[a, b] += wa0 * J0[b] + wa1 * J1[b]
    for a in range(nq):
        for b in range(a):
            A[a, b] = A[b, a]


@_njit
def _rhs(y, v, sp, dy):
    """dy = f(y, v) for joint voltages ``v`` [V]: ``sp = (kernel, qd, ws, ws2)`` with
    ``kernel`` the :func:`kernel_args` of a :class:`KernelPack`, q̇ written into ``qd``, ``ws``
    scratch of :func:`_ws_size` floats and ``ws2`` of shape (2, nq, nq) for the mass (or
    resistance) matrix and its Cholesky factor."""
    kp, qd, ws, ws2 = sp
    inertial, links, gauss, joints, Zin, Zout = kp
    L, mu, am, cdn, cft, cn, ct = (
        links[0],
        links[1],
        links[2],
        links[3],
        links[4],
        links[5],
        links[6],
    )
    xg, wg = gauss[0], gauss[1]
    kj, cj, Dt, Di = joints[0], joints[1], joints[2], joints[3]
    nl = L.size
    nq = nl + 2
    nj = nl - 1
    nz = Zin.shape[0]
    oz = 2 * nq if inertial else nq
    oa = oz + nz
    # scratch views into the caller's workspace (no allocation per call)
    co = ws[0:nl]
    si = ws[nl : 2 * nl]
    o = 2 * nl
    J0 = ws[o : o + nq]
    J1 = ws[o + nq : o + 2 * nq]
    pb = ws[o + 2 * nq : o + 3 * nq]
    F = ws[o + 3 * nq : o + 4 * nq]
    tau = ws[o + 4 * nq : o + 4 * nq + nj]
    A = ws2[0]
    Lc = ws2[1]
    for k in range(nq):
        F[k] = 0.0
    _assemble(inertial, y, co, si, L, mu, am, cn, ct, xg, wg, A, J0, J1)
    for j in range(nj):
        s = Dt[j] * v[j]
        for k in range(nz):
            s += Zout[j, k] * y[oz + k]
        tau[j] = s
    if inertial:
        for k in range(nq):
            pb[k] = y[nq + k]
        rb = pb
    else:
        for j in range(nj):
            a = 2 + j
            b = 3 + j
            A[a, a] += cj[j]
            A[b, b] += cj[j]
            A[a, b] -= cj[j]
            A[b, a] -= cj[j]
            tj = tau[j] - kj[j] * (y[b] - y[a])
            F[b] += tj
            F[a] -= tj
        rb = F
    _chol_solve(A, rb, qd, Lc)
    # joint powers
    w_act = 0.0
    w_damp = 0.0
    for j in range(nj):
        a = 2 + j
        b = 3 + j
        phid = qd[b] - qd[a]
        w_act += tau[j] * phid
        w_damp += cj[j] * phid * phid
    p_fluid = 0.0
    if inertial:
        for j in range(nj):
            a = 2 + j
            b = 3 + j
            tj = tau[j] - kj[j] * (y[b] - y[a]) - cj[j] * (qd[b] - qd[a])
            F[b] += tj
            F[a] -= tj
        for i in range(nl):
            e0 = co[i]
            e1 = si[i]
            n0 = -si[i]
            n1 = co[i]
            vb0 = qd[0]
            vb1 = qd[1]
            for j in range(i):
                vb0 += L[j] * qd[2 + j] * si[j]
                vb1 -= L[j] * qd[2 + j] * co[j]
            th = qd[2 + i]
            for g in range(xg.size):
                s = L[i] * xg[g]
                w = L[i] * wg[g]
                v0 = vb0 + s * th * si[i]
                v1 = vb1 - s * th * co[i]
                vn = n0 * v0 + n1 * v1
                vt = e0 * v0 + e1 * v1
                P0 = mu[i] * v0 + am[i] * vn * n0
                P1 = mu[i] * v1 + am[i] * vn * n1
                for k in range(i):
                    F[2 + k] += w * L[k] * qd[2 + k] * (co[k] * P0 + si[k] * P1)
                F[2 + i] += w * (s * th * (e0 * P0 + e1 * P1) - am[i] * vt * vn)
                fn = -cdn[i] * abs(vn) * vn
                ft = -cft[i] * math.sqrt(abs(vt)) * vt
                f0 = fn * n0 + ft * e0
                f1 = fn * n1 + ft * e1
                p_fluid += w * (f0 * v0 + f1 * v1)
                F[0] += w * f0
                F[1] += w * f1
                for j in range(i):
                    F[2 + j] += w * L[j] * (si[j] * f0 - co[j] * f1)
                F[2 + i] += w * s * (si[i] * f0 - co[i] * f1)
        for k in range(nq):
            dy[k] = qd[k]
            dy[nq + k] = F[k]
    else:
        # fluid power = −q̇ᵀ R q̇ (R without the joint damping)
        _assemble(inertial, y, co, si, L, mu, am, cn, ct, xg, wg, A, J0, J1)
        for a in range(nq):
            for b in range(nq):
                p_fluid -= qd[a] * A[a, b] * qd[b]
        for k in range(nq):
            dy[k] = qd[k]
    p_el = 0.0
    for k in range(nz):
        s = 0.0
        for j in range(nj):
            s += Zin[k, nz + j] * v[j]
        for m in range(nz):
            s += Zin[k, m] * y[oz + m]
        dy[oz + k] = s
    for j in range(nj):
        i_j = Di[j] * v[j]
        for k in range(nz):
            i_j += Zout[nj + j, k] * y[oz + k]
        p_el += v[j] * i_j
    dy[oa] = w_act
    dy[oa + 1] = w_damp
    dy[oa + 2] = p_fluid
    dy[oa + 3] = p_el


def _ws_size(nl: int) -> int:
    """Length of the flat scratch ``ws`` of :func:`_rhs` for ``nl`` links (plain Python: only
    the Python callers that allocate ``ws`` need it)."""
    nq = nl + 2
    return 2 * nl + 4 * nq + (nl - 1)


@_njit
def _integrate(y, h, nsteps, stride, V1, Vm, V4, kp, Y, QD, scratch):
    """Fixed-step classical RK4; the voltage is sampled just after t_n, at the midpoint and
    just before t_{n+1}, so that square-wave edges on the grid are integrated exactly.
    ``y`` holds the initial state and is advanced in place; ``kp``: the :func:`kernel_args`
    of the model. The states and q̇ every ``stride`` steps go into ``Y`` and ``QD``
    (``nsteps // stride + 1`` rows each); returns the number of rows written.
    ``scratch`` = (K (4, y.size), tmp (y.size), qd (nq), ws (:func:`_ws_size`), ws2 (2, nq,
    nq)). The caller allocates every array, so numba compiles no allocation."""
    ny = y.size
    K, tmp, qd, ws, ws2 = scratch
    sp = (kp, qd, ws, ws2)
    half = 0.5 * h
    sixth = h / 6.0
    o = 0
    for n in range(nsteps + 1):
        if n == nsteps and n % stride != 0:
            break
        # the four stages in one loop around one call site of _rhs; stage 0 of step n is
        # also where the state at t_n is recorded (and checked) every ``stride`` steps
        for stage in range(4):
            if stage == 0:
                src = y
                u = V1[n]
            else:
                c = h if stage == 3 else half
                for i in range(ny):
                    tmp[i] = y[i] + c * K[stage - 1, i]
                src = tmp
                u = V4[n] if stage == 3 else Vm[n]
            _rhs(src, u, sp, K[stage])
            if stage == 0:
                if n % stride == 0:
                    if n > 0:  # every recorded state after the initial one must be finite
                        for k in range(ny):
                            if not math.isfinite(y[k]):
                                return o
                    _copy(Y[o], y)
                    _copy(QD[o], qd)
                    o += 1
                if n == nsteps:  # the last state only needed its q̇
                    break
        if n == nsteps:
            break
        for i in range(ny):
            y[i] = y[i] + sixth * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
    return o


@_njit
def _kin_rhs(y, phi, phid, dy, L, mu, am, cn, ct, xg, wg):
    """Prescribed joint angles in Stokes flow: solve force and moment balance for (ẋ, ẏ, θ̇_1)."""
    nl = L.size
    nq = nl + 2
    nj = nl - 1
    q = np.empty(nq)
    q[0] = y[0]
    q[1] = y[1]
    q[2] = y[2]
    for j in range(nj):
        q[3 + j] = q[2 + j] + phi[j]
    co = np.empty(nl)
    si = np.empty(nl)
    R = np.empty((nq, nq))
    # np.bool_, not the literal False: a literal would compile a second _assemble
    _assemble(np.bool_(False), q, co, si, L, mu, am, cn, ct, xg, wg, R, np.empty(nq), np.empty(nq))
    w = np.zeros(nq)
    for j in range(nj):
        w[3 + j] = w[2 + j] + phid[j]
    r = np.zeros(nq)
    for a in range(nq):
        for b in range(nq):
            r[a] += R[a, b] * w[b]
    Rb = np.zeros((3, 3))
    rb = np.zeros(3)
    rb[0] = -r[0]
    rb[1] = -r[1]
    for k in range(2, nq):
        rb[2] -= r[k]
    Rb[0, 0] = R[0, 0]
    Rb[0, 1] = R[0, 1]
    Rb[1, 1] = R[1, 1]
    for k in range(2, nq):
        Rb[0, 2] += R[0, k]
        Rb[1, 2] += R[1, k]
        for m in range(2, nq):
            Rb[2, 2] += R[k, m]
    Rb[1, 0] = Rb[0, 1]
    Rb[2, 0] = Rb[0, 2]
    Rb[2, 1] = Rb[1, 2]
    u = np.empty(3)
    _chol_solve(Rb, rb, u, np.empty((3, 3)))
    dy[0] = u[0]
    dy[1] = u[1]
    dy[2] = u[2]
    # dissipation (power the joints deliver to the fluid)
    qd = np.empty(nq)
    qd[0] = u[0]
    qd[1] = u[1]
    qd[2] = u[2]
    for j in range(nj):
        qd[3 + j] = qd[2 + j] + phid[j]
    p = 0.0
    for a in range(nq):
        for b in range(nq):
            p += qd[a] * R[a, b] * qd[b]
    dy[3] = p


@_njit
def _kin_stage(y, u, pack, dy):
    """RK4 stage form of :func:`_kin_rhs`: ``u = (φ, φ̇)``, ``pack = (L, mu, am, cn, ct, xg,
    wg)``."""
    _kin_rhs(y, u[0], u[1], dy, pack[0], pack[1], pack[2], pack[3], pack[4], pack[5], pack[6])


_kin_step = make_rk4_step(_kin_stage, jit=_JIT)


@_njit
def _kin_integrate(y0, h, nsteps, stride, P1, Pm, P4, D1, Dm, D4, pack):
    ny = y0.size
    nout = nsteps // stride + 1
    Y = np.empty((nout, ny))
    y = y0.copy()
    y_new = np.empty(ny)
    k1 = np.empty(ny)
    work = np.empty((4, ny))
    _copy(Y[0], y)
    o = 1
    for n in range(nsteps):
        _kin_stage(y, (P1[n], D1[n]), pack, k1)
        _kin_step(y, k1, h, (Pm[n], Dm[n]), (P4[n], D4[n]), pack, work, y_new)
        _copy(y, y_new)
        if (n + 1) % stride == 0:
            _copy(Y[o], y)
            o += 1
    return Y


# --------------------------------------------------------------------------- model assembly

IonSpec = str | IonModel | dict


def resolve_ions(ions: object, n_joints: int) -> tuple[IonModel, ...]:
    """One :class:`~ipmc.actuator.IonModel` per joint.

    ``ions`` is one ion for every joint (a name, an ``IonModel`` or a composition dict such as
    ``{"Na": 0.3, "TEA": 0.7}``) or a list/tuple with one such entry per joint (joint 1 next to
    the head first) — the partial-doping form of §8.6.

    Parameters
    ----------
    ions : str, IonModel, dict, or list/tuple of these
        One ion for all joints, or exactly ``n_joints`` entries, one per joint.
    n_joints : int
        Number of joints of the swimmer (``SwimmerParams.n_joints``).

    Returns
    -------
    tuple of IonModel
        ``n_joints`` models, joint 1 (next to the head) first.

    Examples
    --------
    >>> [m.name for m in resolve_ions(["Na", {"Na": 0.5, "TEA": 0.5}], 2)]
    ['Na', 'Na0.5+TEA0.5']
    """
    if isinstance(ions, (list, tuple)):
        if len(ions) != n_joints:
            raise ParameterError(
                f"ions has {len(ions)} entries but the swimmer has {n_joints} joints; give one "
                f"ion (name, IonModel or composition dict) per joint, or a single one for all"
            )
        return tuple(get_ion(x) for x in ions)
    return (get_ion(ions),) * n_joints  # type: ignore[arg-type]


@lru_cache(maxsize=256)
def _joint_blocks(ion: IonModel, moment_per_volt: float):
    """State-space blocks of one joint: [actuator moment | film circuit]."""
    na0 = get_ion("Na")
    k0 = na0.p1_num[-1] / na0.p1_den[-1]  # P1_Na(0) [N/V], negative
    num = np.asarray(ion.p1_num) * (moment_per_volt / k0)
    Aa, Ba, Ca, Da = realize(num, np.asarray(ion.p1_den))
    ynum, yden = ion.circuit.admittance_coeffs
    Ac, Bc, Cc, Dc = realize(np.asarray(ynum), np.asarray(yden))
    return Aa, Ba[:, 0], Ca[0], float(Da.ravel()[0]), Ac, Bc[:, 0], Cc[0], float(Dc.ravel()[0])


def _joint_blocks_any(ion: IonModel, moment_per_volt: float):
    try:
        return _joint_blocks(ion, moment_per_volt)
    except TypeError:  # an unhashable user model: build without the cache
        return _joint_blocks.__wrapped__(ion, moment_per_volt)


@dataclass(frozen=True, slots=True, eq=False)
class SwimmerModel:
    """Numerical form of one swimmer + fluid + per-joint ions (see :func:`build_model`)."""

    params: SwimmerParams
    fluid: StripTheory | StokesRFT
    ions: tuple[IonModel, ...]
    pack: KernelPack
    n_act: int
    kernel: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kernel", kernel_args(self.pack))

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """The kernel's arrays in :class:`KernelPack` order (without ``inertial``)."""
        return tuple(self.pack)[1:]

    @property
    def inertial(self) -> bool:
        return bool(self.fluid.inertial)

    @property
    def nq(self) -> int:
        return self.params.n_links + 2

    @property
    def nz(self) -> int:
        return self.pack.Az.shape[0]

    @property
    def state_size(self) -> int:
        return (2 if self.inertial else 1) * self.nq + self.nz + N_ACC

    def initial_state(self, heading: float = 0.0) -> np.ndarray:
        """Straight body at rest, head tip at the origin, every link heading ``heading``."""
        y = np.zeros(self.state_size)
        y[2 : self.nq] = heading
        return y

    def rhs(self, y: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Time derivative of the state and q̇ for joint voltages ``v`` [V]."""
        dy = np.empty(self.state_size)
        qd = np.empty(self.nq)
        ws = np.empty(_ws_size(self.params.n_links))
        ws2 = np.empty((2, self.nq, self.nq))
        _rhs(np.asarray(y, float), np.asarray(v, float), (self.kernel, qd, ws, ws2), dy)
        return dy, qd

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (inertial fluid) or the resistance matrix R(q) (Stokes)."""
        pk = self.pack
        L, mu, am, cn, ct, xg, wg = pk.L, pk.mu, pk.am, pk.cn, pk.ct, pk.xg, pk.wg
        nl = L.size
        A = np.empty((nl + 2, nl + 2))
        _assemble(
            self.inertial, np.asarray(q, float), np.empty(nl), np.empty(nl),
            L, mu, am, cn, ct, xg, wg, A, np.empty(nl + 2), np.empty(nl + 2),
        )  # fmt: skip
        return A

    def fastest_rate(self) -> float:
        """Largest eigenvalue magnitude [1/s] of the linearisation about the straight body at
        rest (joint springs and damping, the Stokes resistance or the mass matrix, and the
        actuator/circuit states) — bounds the stable explicit step.

        Examples
        --------
        >>> 50 < build_model(SwimmerParams.chapter()).fastest_rate() < 500
        True
        """
        nq, nj = self.nq, self.params.n_joints
        kj, cj, Az = self.pack.kj, self.pack.cj, self.pack.Az
        B = np.zeros((nq, nj))
        for j in range(nj):
            B[3 + j, j], B[2 + j, j] = 1.0, -1.0
        K = B @ np.diag(kj) @ B.T
        C = B @ np.diag(cj) @ B.T
        A = self.mass_matrix(self.initial_state()[:nq])
        if self.inertial:
            Minv = np.linalg.inv(A)
            lin = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-Minv @ K, -Minv @ C]])
        else:
            lin = -np.linalg.solve(A + C, K)
        rates = [np.abs(np.linalg.eigvals(lin)).max()]
        if Az.size:
            rates.append(np.abs(np.linalg.eigvals(Az)).max())
        return float(max(rates))


def build_model(
    params: SwimmerParams, fluid: StripTheory | StokesRFT | None = None, ions: object = "Na"
) -> SwimmerModel:
    """Assemble the arrays of the dynamics for ``params``, ``fluid`` and per-joint ``ions``.

    Parameters
    ----------
    params : SwimmerParams
        Swimmer geometry, masses and joint stiffness/damping.
    fluid : StripTheory or StokesRFT, optional
        Fluid model; None (default) means :class:`StripTheory` (inertial fluid).
    ions : str, IonModel, dict, or list/tuple of these, optional
        Counterion of the joints' IPMC films, one for all or one per joint (see
        :func:`resolve_ions`); default ``"Na"``.

    Returns
    -------
    SwimmerModel
        State-space blocks of the joint actuators and films plus the fluid coefficients,
        ready for the integrators.

    Examples
    --------
    >>> m = build_model(SwimmerParams.chapter())
    >>> m.nq, m.inertial
    (5, True)
    """
    if not isinstance(params, SwimmerParams):
        raise ParameterError(f"params must be a SwimmerParams, got {type(params).__name__}")
    fluid = StripTheory() if fluid is None else fluid
    if not isinstance(fluid, (StripTheory, StokesRFT)):
        raise ParameterError(f"fluid must be StripTheory or StokesRFT, got {fluid!r}")
    nj = params.n_joints
    ion_models = resolve_ions(ions, nj)
    c = fluid.coefficients(params)
    xg, wg = gauss_points(fluid.gauss_points)
    kpv = params.moment_at_ref / params.ref_voltage
    blocks = [_joint_blocks_any(m, kpv) for m in ion_models]
    na = sum(b[0].shape[0] for b in blocks)
    nz = na + sum(b[4].shape[0] for b in blocks)
    Az = np.zeros((nz, nz))
    Bz = np.zeros((nz, nj))
    Ct = np.zeros((nj, nz))
    Ci = np.zeros((nj, nz))
    Dt = np.zeros(nj)
    Di = np.zeros(nj)
    o = 0
    for j, (Aa, Ba, Ca, Da, Ac, Bc, Cc, Dc) in enumerate(blocks):
        n1, n2 = Aa.shape[0], Ac.shape[0]
        Az[o : o + n1, o : o + n1] = Aa
        Bz[o : o + n1, j] = Ba
        Ct[j, o : o + n1] = Ca
        Dt[j] = Da
        o += n1
        Az[o : o + n2, o : o + n2] = Ac
        Bz[o : o + n2, j] = Bc
        Ci[j, o : o + n2] = Cc
        Di[j] = Dc
        o += n2
    kj = np.full(nj, params.joint_stiffness)
    cj = np.full(nj, params.joint_damping)
    arrays = (
        np.ascontiguousarray(a, dtype=float)
        for a in (
            params.link_lengths, c["line_density"], c["added_mass_per_length"],
            c["normal_drag"], c["skin_friction"], c["c_n"], c["c_t"], xg, wg, kj, cj,
            Az, Bz, Ct, Dt, Ci, Di,
        )
    )  # fmt: skip
    pack = KernelPack(bool(fluid.inertial), *arrays)
    return SwimmerModel(params=params, fluid=fluid, ions=ion_models, pack=pack, n_act=na)


def integrate(model: SwimmerModel, y0, h, nsteps, stride, V1, Vm, V4):
    """Run the compiled RK4 loop (see :func:`_integrate`); rows after the last valid one
    (a non-finite state stops the loop) are NaN."""
    y = np.array(y0, dtype=float)  # advanced in place
    ny, nq = y.size, model.nq
    nout = nsteps // stride + 1
    Y = np.empty((nout, ny))
    QD = np.empty((nout, nq))
    ws = np.empty(_ws_size(model.params.n_links))
    scratch = (np.empty((4, ny)), np.empty(ny), np.empty(nq), ws, np.empty((2, nq, nq)))
    nvalid = _integrate(y, h, nsteps, stride, V1, Vm, V4, model.kernel, Y, QD, scratch)
    Y[nvalid:] = np.nan
    QD[nvalid:] = np.nan
    return Y, QD, nvalid


def integrate_kinematic(params, fluid, y0, h, nsteps, stride, P, D):
    """RK4 for prescribed joint angles; P, D = (at t_n, mid-step, t_{n+1}) angles and rates."""
    c = fluid.coefficients(params)
    xg, wg = gauss_points(fluid.gauss_points)
    L = np.asarray(params.link_lengths, float)
    pack = tuple(
        np.ascontiguousarray(a, dtype=float)
        for a in (L, c["line_density"], c["added_mass_per_length"], c["c_n"], c["c_t"], xg, wg)
    )
    return _kin_integrate(y0, h, nsteps, stride, *P, *D, pack)


# --------------------------------------------------------------------------- plain versions


def _jacobians(params: SwimmerParams, xg: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """J[i, g] (2 × nq) of every Gauss point; theta shape (nl,)."""
    L = np.asarray(params.link_lengths)
    nl = L.size
    J = np.zeros((nl, xg.size, 2, nl + 2))
    J[:, :, 0, 0] = 1.0
    J[:, :, 1, 1] = 1.0
    en = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)  # e⊥ = n
    for i in range(nl):
        for j in range(i):
            J[i, :, :, 2 + j] = -L[j] * en[j]
        J[i, :, :, 2 + i] = -(L[i] * xg)[:, None] * en[i][None, :]
    return J


def body_fluid_momentum(
    params: SwimmerParams, fluid: StripTheory, headings: np.ndarray, qdot: np.ndarray
) -> np.ndarray:
    """Total linear momentum of body + fluid [kg·m/s] from headings and q̇ (plain NumPy).

    ``Σ_i ∫ (μ_i v + m_{a,i} (v·n_i) n_i) ds`` over every link — the body momentum plus the
    fluid impulse of strip theory. Written independently of the compiled kernel (used by the
    conservation test). ``headings`` (N, nl), ``qdot`` (N, nq) → (N, 2).

    Examples
    --------
    >>> p = SwimmerParams.chapter()
    >>> qd = np.array([[0.01, 0.0, 0.0, 0.0, 0.0]])  # straight body moving along its axis
    >>> body_fluid_momentum(p, StripTheory(), np.zeros((1, 3)), qd).round(9).tolist()
    [[6e-06, 0.0]]
    """
    c = fluid.coefficients(params)
    xg, wg = gauss_points(fluid.gauss_points)
    L = np.asarray(params.link_lengths)
    out = np.zeros((headings.shape[0], 2))
    for k in range(headings.shape[0]):
        J = _jacobians(params, xg, headings[k])
        v = J @ qdot[k]  # (nl, G, 2)
        n = np.stack([-np.sin(headings[k]), np.cos(headings[k])], axis=-1)  # (nl, 2)
        vn = np.einsum("igc,ic->ig", v, n)
        dens = (
            c["line_density"][:, None, None] * v
            + (c["added_mass_per_length"][:, None] * vn)[:, :, None] * n[:, None, :]
        )
        out[k] = np.einsum("ig,igc->c", L[:, None] * wg[None, :], dens)
    return out


def body_fluid_angular_momentum(
    params: SwimmerParams,
    fluid: StripTheory,
    head: np.ndarray,
    headings: np.ndarray,
    qdot: np.ndarray,
) -> np.ndarray:
    """Angular momentum of body + fluid about the origin [kg·m²/s] (plain NumPy).

    ``Σ_i ∫ r × (μ_i v + m_{a,i} (v·n_i) n_i) ds`` — conserved without drag because the
    Lagrangian is invariant under rigid rotations (Noether); nothing in the integrator enforces
    it, so it checks the ∂M/∂θ terms. ``head`` (N, 2), ``headings`` (N, nl), ``qdot`` (N, nq).

    Examples
    --------
    >>> p = SwimmerParams.chapter()
    >>> qd = np.array([[0.0, 0.01, 0.0, 0.0, 0.0]])  # sideways at 1 cm/s, body on the x axis
    >>> h = body_fluid_angular_momentum(p, StripTheory(), np.zeros((1, 2)), np.zeros((1, 3)), qd)
    >>> bool(h[0] < 0)  # the body lies behind (x < 0) the origin
    True
    """
    c = fluid.coefficients(params)
    xg, wg = gauss_points(fluid.gauss_points)
    L = np.asarray(params.link_lengths)
    out = np.zeros(headings.shape[0])
    for k in range(headings.shape[0]):
        th = headings[k]
        e = np.stack([np.cos(th), np.sin(th)], axis=-1)
        n = np.stack([-np.sin(th), np.cos(th)], axis=-1)
        front = head[k][None, :] - np.cumsum(
            np.vstack([np.zeros(2), L[:-1, None] * e[:-1]]), axis=0
        )
        pos = front[:, None, :] - (L[:, None] * xg[None, :])[..., None] * e[:, None, :]
        v = _jacobians(params, xg, th) @ qdot[k]
        vn = np.einsum("igc,ic->ig", v, n)
        dens = (
            c["line_density"][:, None, None] * v
            + (c["added_mass_per_length"][:, None] * vn)[:, :, None] * n[:, None, :]
        )
        cross = pos[..., 0] * dens[..., 1] - pos[..., 1] * dens[..., 0]
        out[k] = np.sum(L[:, None] * wg[None, :] * cross)
    return out


def rhs_numpy(model: SwimmerModel, y: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The same equations as the compiled kernel, written plainly with NumPy (inertial fluid).

    Independent formulation used as the benchmark baseline (with ``solve_ivp``) and as a second
    method in the tests: M and ∂M/∂θ_k are built from the Jacobians and their derivatives
    (``∂J/∂θ_k``, ``∂W/∂θ_k``) explicitly, and the linear system is solved with
    ``numpy.linalg.solve``.

    Examples
    --------
    >>> m = build_model(SwimmerParams.chapter())
    >>> bool(np.allclose(rhs_numpy(m, m.initial_state(), np.ones(2)),
    ...                  m.rhs(m.initial_state(), np.ones(2))[0]))
    True
    """
    if not model.inertial:
        raise ParameterError("rhs_numpy implements the inertial (strip theory) equations only")
    p = model.params
    L, mu, am, cdn, cft, _cn, _ct, xg, wg, kj, cj, Az, Bz, Ct, Dt, Ci, Di = model.arrays
    nl, nq, nz = L.size, L.size + 2, Az.shape[0]
    th = y[2:nq]
    pm = y[nq : 2 * nq]
    z = y[2 * nq : 2 * nq + nz]
    J = _jacobians(p, xg, th)  # (nl, G, 2, nq)
    e = np.stack([np.cos(th), np.sin(th)], axis=-1)
    n = np.stack([-np.sin(th), np.cos(th)], axis=-1)
    W = mu[:, None, None] * np.eye(2) + am[:, None, None] * np.einsum("ia,ib->iab", n, n)
    wq = L[:, None] * wg[None, :]  # (nl, G)
    M = np.einsum("ig,igak,iab,igbl->kl", wq, J, W, J)
    qd = np.linalg.solve(M, pm)
    # ∂M/∂θ_k: derivative of J (column k: −c e⊥ → +c e) and of W on link k
    dM = np.zeros((nq, nq, nq))
    for k in range(nl):
        dJ = np.zeros_like(J)
        for i in range(k, nl):
            c_ = L[k] if i > k else L[k] * xg
            dJ[i, :, :, 2 + k] = np.broadcast_to(
                np.atleast_1d(c_)[:, None] * e[k], dJ[i, :, :, 2 + k].shape
            )
        dW = np.zeros_like(W)
        dW[k] = -am[k] * (np.outer(e[k], n[k]) + np.outer(n[k], e[k]))
        dM[2 + k] = (
            np.einsum("ig,igak,iab,igbl->kl", wq, dJ, W, J)
            + np.einsum("ig,igak,iab,igbl->kl", wq, J, W, dJ)
            + np.einsum("ig,igak,iab,igbl->kl", wq, J, dW, J)
        )
    centrifugal = 0.5 * np.einsum("k,mkl,l->m", qd, dM, qd)
    vel = J @ qd  # (nl, G, 2)
    vn = np.einsum("igc,ic->ig", vel, n)
    vt = np.einsum("igc,ic->ig", vel, e)
    f = (-cdn[:, None] * np.abs(vn) * vn)[..., None] * n[:, None, :] + (
        -cft[:, None] * np.sqrt(np.abs(vt)) * vt
    )[..., None] * e[:, None, :]
    Qd = np.einsum("ig,igak,iga->k", wq, J, f)
    tau = Ct @ z + Dt * v
    phi = np.diff(th)
    phid = np.diff(qd[2:])
    tj = tau - kj * phi - cj * phid
    Qj = np.zeros(nq)
    Qj[3:] += tj
    Qj[2:-1] -= tj
    dz = Az @ z + Bz @ v
    cur = Ci @ z + Di * v
    acc = [tau @ phid, cj @ phid**2, float(np.einsum("ig,iga,iga->", wq, f, vel)), v @ cur]
    return np.concatenate([qd, centrifugal + Qd + Qj, dz, acc])


def rhs_plain(model: SwimmerModel, y: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The kernel's equations written plainly and lean in NumPy (inertial fluid).

    Same formulation as the compiled kernel (centrifugal terms from the point velocities),
    vectorised over links and Gauss points; the benchmark baseline for ``solve_ivp``.

    Examples
    --------
    >>> m = build_model(SwimmerParams.chapter())
    >>> rhs_plain(m, m.initial_state(), np.zeros(2)).shape == (m.state_size,)
    True
    """
    L, mu, am, cdn, cft, _cn, _ct, xg, wg, kj, cj, Az, Bz, Ct, Dt, Ci, Di = model.arrays
    nl, nq, nz = L.size, L.size + 2, Az.shape[0]
    th, pm, z = y[2:nq], y[nq : 2 * nq], y[2 * nq : 2 * nq + nz]
    c, s = np.cos(th), np.sin(th)
    S = L[:, None] * xg[None, :]  # arc length of each Gauss point (nl, G)
    w = L[:, None] * wg[None, :]
    # J[i, g, :, k]: columns x, y, then θ_j (j < i: l_j (sin, −cos); j = i: s (sin, −cos))
    low = np.tril(np.ones((nl, nl)), -1)  # j < i
    coef = low[:, None, :] * L[None, None, :] + np.eye(nl)[:, None, :] * S[:, :, None]
    J = np.zeros((nl, xg.size, 2, nq))
    J[:, :, 0, 0] = 1.0
    J[:, :, 1, 1] = 1.0
    J[:, :, 0, 2:] = coef * s
    J[:, :, 1, 2:] = -coef * c
    n = np.stack([-s, c], axis=1)
    e = np.stack([c, s], axis=1)
    W = mu[:, None, None] * np.eye(2) + am[:, None, None] * n[:, :, None] * n[:, None, :]
    WJ = np.einsum("iab,igbk->igak", W, J)
    M = np.einsum("ig,igak,igal->kl", w, J, WJ)
    qd = np.linalg.solve(M, pm)
    vel = J @ qd  # (nl, G, 2)
    vn = np.einsum("igc,ic->ig", vel, n)
    vt = np.einsum("igc,ic->ig", vel, e)
    mom = mu[:, None, None] * vel + (am[:, None] * vn)[..., None] * n[:, None, :]
    # ½ q̇ᵀ ∂M/∂θ_k q̇ = Σ w [c_k θ̇_k e_k·(W v)] − δ_ik Σ w m_a v_t v_n
    ek_mom = np.einsum("kc,igc->igk", e, mom)  # e_k · (W v) at every point
    cen = np.einsum("ig,igk,igk->k", w, coef, ek_mom) * qd[2:]
    cen -= np.einsum("ig,ig->i", w, am[:, None] * vt * vn)
    f = (-cdn[:, None] * np.abs(vn) * vn)[..., None] * n[:, None, :] + (
        -cft[:, None] * np.sqrt(np.abs(vt)) * vt
    )[..., None] * e[:, None, :]
    Q = np.einsum("ig,igak,iga->k", w, J, f)
    Q[2:] += cen
    tau = Ct @ z + Dt * v
    phid = np.diff(qd[2:])
    tj = tau - kj * np.diff(th) - cj * phid
    Q[3:] += tj
    Q[2:-1] -= tj
    acc = [
        tau @ phid,
        cj @ phid**2,
        float(np.einsum("ig,iga,iga->", w, f, vel)),
        v @ (Ci @ z + Di * v),
    ]
    return np.concatenate([qd, Q, Az @ z + Bz @ v, acc])
