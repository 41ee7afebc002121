"""The compiled functions of :mod:`hic_controller._kernel` (numba ``cache=True``: compiled once per machine,
cached beside this module). Imported on the first use of one of them, so that what only reads the law's
parameters (``hic run``'s config check, ``hic param``) does not pay numba's import."""

from __future__ import annotations

import math

import numba
import numpy as np

from ._kernel_codes import (
    ACCEL_MEASURED,
    ACCEL_MODEL,
    BAD_INPUT,
    FOPT_MAX_ERR,
    FOPT_SINGULAR,
    NOT_FINITE,
    OK,
    OPT_ACCEL,
    OPT_HIC,
    OPT_TASK,
    OPT_TASK_COMP,
    TASK_DIM,
    TASK_POSE,
    TOO_FAR,
    TOO_FAST,
)

_jit = numba.njit(cache=True, fastmath=False, nogil=True)
# the parts of one cycle: inlined into it (numba IR), so splitting the cycle costs no calls
_part = numba.njit(cache=True, fastmath=False, nogil=True, inline="always")

@_jit
def _mm(A, B):
    n, k = A.shape
    p = B.shape[1]
    C = np.zeros((n, p))
    for i in range(n):
        for r in range(k):
            a = A[i, r]
            if a != 0.0:
                for j in range(p):
                    C[i, j] += a * B[r, j]
    return C

@_jit
def _mmt(A, B):
    """A Bᵀ."""
    return _mm(A, np.ascontiguousarray(B.T))

@_jit
def _mv(A, x):
    n, k = A.shape
    y = np.empty(n)
    for i in range(n):
        s = 0.0
        for r in range(k):
            s += A[i, r] * x[r]
        y[i] = s
    return y

@_jit
def _mtv(A, x):
    """Aᵀ x."""
    n, k = A.shape
    y = np.zeros(k)
    for r in range(n):
        xr = x[r]
        for i in range(k):
            y[i] += A[r, i] * xr
    return y

@_jit
def _dot(x, y):
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * y[i]
    return s

@_jit
def _cholesky_inverse_upper(M):
    """L⁻¹ (lower) of the Cholesky factor M = L Lᵀ of the SPD matrix whose upper triangle is M; ok flag."""
    n = M.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return np.zeros((n, n)), False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = M[j, i]  # upper triangle: M[j, i] = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    Li = np.zeros((n, n))
    for j in range(n):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Li[k, j]
            Li[i, j] = s / L[i, i]
    return Li, True

@_jit
def _spd_inverse_upper(M):
    """Inverse of the SPD matrix whose upper triangle is M (Cholesky); ok flag."""
    n = M.shape[0]
    Li, ok = _cholesky_inverse_upper(M)
    if not ok:
        return Li, False
    # M⁻¹ = L⁻ᵀ L⁻¹
    Minv = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(j, n):
                s += Li[k, i] * Li[k, j]
            Minv[i, j] = s
            Minv[j, i] = s
    return Minv, True

@_jit
def eigh(A):
    """Eigenvalues (ascending) and orthonormal eigenvectors (columns) of symmetric A (cyclic Jacobi)."""
    return eigh_from(A, np.eye(A.shape[0]))

@_jit
def eigh_from(A, V0):
    """:func:`eigh` started from the orthonormal basis V0 (e.g. the previous cycle's eigenvectors).

    Jacobi converges from any orthonormal start to the same decomposition (to rounding); from a
    nearby one it needs one or two sweeps instead of five or six.
    """
    n = A.shape[0]
    S = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            S[i, j] = 0.5 * (A[i, j] + A[j, i])
    V = V0.copy()
    a = _mm(np.ascontiguousarray(V.T), _mm(S, V))
    for _sweep in range(100):
        off = 0.0
        diag = 0.0
        for i in range(n):
            diag += a[i, i] * a[i, i]
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        if off <= 1e-36 * diag or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # columns p, q
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(n):  # rows p, q
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                a[p, q] = 0.0
                a[q, p] = 0.0
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    w = np.empty(n)
    for i in range(n):
        w[i] = a[i, i]
    order = np.argsort(w)
    return w[order], V[:, order]

@_jit
def _pinv_sym(S, rel):
    """Pseudo-inverse of symmetric PSD S, eigenvalues below rel × the largest dropped."""
    n = S.shape[0]
    w, V = eigh(S)
    cut = rel * max(w[n - 1], 1e-300)
    P = np.zeros((n, n))
    for k in range(n):
        if w[k] > cut:
            inv = 1.0 / w[k]
            for i in range(n):
                vi = V[i, k] * inv
                for j in range(n):
                    P[i, j] += vi * V[j, k]
    return P

@_jit
def _solve(A, b):
    """x with A x = b (LU, partial pivoting); ok flag."""
    n = A.shape[0]
    a = A.copy()
    x = b.copy()
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big, p = abs(a[i, k]), i
        if big == 0.0:
            return x, False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            x[k], x[p] = x[p], x[k]
        for i in range(k + 1, n):
            fac = a[i, k] / a[k, k]
            if fac != 0.0:
                for j in range(k, n):
                    a[i, j] -= fac * a[k, j]
                x[i] -= fac * x[k]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= a[i, j] * x[j]
        x[i] = s / a[i, i]
    return x, True

@_jit
def log3(R):
    """ω = log₃(R) [rad], |ω| ≤ π: the rotation vector of R (accurate near 0 and π)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = min(1.0, max(-1.0, 0.5 * (tr - 1.0)))
    vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    theta = math.acos(c)
    out = np.empty(3)
    if theta < 1e-4:  # θ/(2 sin θ) = ½ (1 + θ²/6 + …)
        k = 0.5 * (1.0 + theta * theta / 6.0)
        for i in range(3):
            out[i] = k * vee[i]
    elif theta < math.pi - 1e-3:
        k = theta / (2.0 * math.sin(theta))
        for i in range(3):
            out[i] = k * vee[i]
    else:  # near π: the axis from the symmetric part, (R + Rᵀ)/2 − cos θ I = (1 − cos θ) u uᵀ
        oc = 1.0 - c
        i0 = 0
        for i in range(1, 3):
            if R[i, i] > R[i0, i0]:
                i0 = i
        u = np.empty(3)
        u[i0] = math.sqrt(max(0.0, (R[i0, i0] - c) / oc))
        for j in range(3):
            if j != i0:
                u[j] = 0.5 * (R[i0, j] + R[j, i0]) / (oc * u[i0])
        norm = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        sgn = 1.0 if (u[0] * vee[0] + u[1] * vee[1] + u[2] * vee[2]) >= 0.0 else -1.0
        for i in range(3):
            out[i] = sgn * theta * u[i] / norm
    return out

@_part
def task_error(task, p, R, x_d, R_d, l):
    """dX = X − X_d [m]; for the pose task the orientation rows are log₃(R R_dᵀ) [rad]."""
    dX = np.empty(l)
    if task == TASK_POSE:
        for i in range(3):
            dX[i] = p[i] - x_d[i]
        rot = log3(_mmt(R, R_d))
        for i in range(3):
            dX[3 + i] = rot[i]
    else:
        for i in range(l):
            dX[i] = p[i] - x_d[i]
    return dX

@_part
def task_inertia(B, J, V0, threshold):
    """Λ = (J M⁻¹ Jᵀ)⁻¹ through the eigen-decomposition of Λ⁻¹ = B Jᵀ (B = J M⁻¹), every
    eigenvalue clamped to ≥ threshold × the largest (a damped inverse at singular postures).

    V0: last cycle's eigenvectors, the Jacobi start, overwritten with this cycle's.
    Returns (Λ, ascending eigenvalues of Λ⁻¹, singular).
    """
    l = J.shape[0]
    w, V = eigh_from(_mmt(B, J), V0)
    for i in range(l):
        for j in range(l):
            V0[i, j] = V[i, j]  # the next cycle starts from here
    wmax = w[l - 1]
    floor = threshold * wmax
    singular = (w[0] < floor) or not (wmax > 0.0)
    lim = floor if floor > 0.0 else 1e-300
    Lam = np.zeros((l, l))
    for k in range(l):
        inv = 1.0 / max(w[k], lim)
        for i in range(l):
            vi = V[i, k] * inv
            for j in range(l):
                Lam[i, j] += vi * V[j, k]
    return Lam, w, singular

@_part
def projector(B, W2inv, singular):
    """Γ = I − W⁻² Bᵀ (B W⁻² Bᵀ)⁻¹ B (= I − W⁻² J̄ (J̄ᵀ W⁻² J̄)⁻¹ J̄ᵀ since J̄ᵀ = Λ B), the
    minimiser map of ‖W(τ* − τ)‖ subject to J̄ᵀ τ = 0; a pseudo-inverse at singular postures."""
    m = B.shape[1]
    BW = _mm(B, W2inv)
    C = _mmt(BW, B)
    Cinv, ok_c = _spd_inverse_upper(C)
    if singular or not ok_c:
        Cinv = _pinv_sym(C, 1e-12)
    Gamma = -_mm(np.ascontiguousarray(BW.T), _mm(Cinv, B))
    for i in range(m):
        Gamma[i, i] += 1.0
    return Gamma

@_part
def subtask_torque(accel, Gamma, Minv, h, JTf, tau_ec, base, Mj, qdd_measured):
    """τ*_add = base − Mj θ̈ (base = Mj θ̈_d − Bj dθ̇ − Kj dθ) with θ̈ by ``accel``; ok flag.

    ACCEL_MODEL solves the algebraic loop θ̈ = M⁻¹(τ − h + Jᵀf), τ = τ_ec + Γ τ*_add, exactly:
    (I + Γ Mj M⁻¹) τ = τ_ec + Γ (Mj M⁻¹ (h − Jᵀf) + base).
    """
    m = base.shape[0]
    tau_star = np.empty(m)
    ok = True
    if accel == ACCEL_MODEL:
        MjMinv = _mm(Mj, Minv)
        A = _mm(Gamma, MjMinv)
        hf = np.empty(m)
        for i in range(m):
            A[i, i] += 1.0
            hf[i] = h[i] - JTf[i]
        inner = _mv(MjMinv, hf)
        for i in range(m):
            inner[i] += base[i]
        rhs = _mv(Gamma, inner)
        for i in range(m):
            rhs[i] += tau_ec[i]
        tau_loop, ok = _solve(A, rhs)
        for i in range(m):
            tau_loop[i] += JTf[i] - h[i]
        qdd_loop = _mv(MjMinv, tau_loop)
        for i in range(m):
            tau_star[i] = base[i] - qdd_loop[i]
    elif accel == ACCEL_MEASURED:
        qm = _mv(Mj, qdd_measured)
        for i in range(m):
            tau_star[i] = base[i] - qm[i]
    else:
        for i in range(m):
            tau_star[i] = base[i]
    return tau_star, ok

@_part
def clip_effort(tau_e, tau_c, tau_add, limits):
    """τ = τ_effector + τ_comp + τ_add clipped to ±limits [N·m]; saturated flag."""
    m = tau_e.shape[0]
    tau = np.empty(m)
    saturated = False
    for i in range(m):
        t = tau_e[i] + tau_c[i] + tau_add[i]
        if t > limits[i]:
            t = limits[i]
            saturated = True
        elif t < -limits[i]:
            t = -limits[i]
            saturated = True
        tau[i] = t
    return tau, saturated

@_part
def _inputs_finite(q, v, f):
    s = 0.0  # one reduction shows NaN or inf anywhere
    for i in range(q.shape[0]):
        s += q[i] * q[i] + v[i] * v[i]
    for i in range(f.shape[0]):
        s += f[i] * f[i]
    return math.isfinite(s)

@_jit
def cycle(q, v, M, h, J6, a6, p, R, f, x_d, R_d, q_d, rates, Ct, Cj, limits, vlimits, dx_clip, iopt, fopt, V0):
    """One control cycle from Pinocchio's raw terms.

    q, v, h (m,); M (m, m), only the upper triangle read; J6 (6, m) and a6 = J̇₆θ̇ (6,) at the
    frame, world-aligned; p (3,), R (3, 3) frame pose; f (l,) task wrench; x_d, R_d, q_d the
    reference; rates = [Ẋ_d, Ẍ_d (l each), θ̇_d, θ̈_d, θ̈_measured, τ_extra (m each)], τ_extra a joint
    torque added to τ*_add before the projection (the joint limits' repulsion);
    Ct = [Me⁻¹Be, Me⁻¹Ke, Me⁻¹] (3, l, l); Cj = [W⁻², Mj, Bj, Kj] (4, m, m); limits |τ| (inf: none);
    vlimits |θ̇| per joint above which the loop is a runaway (inf: none); dx_clip (l,) the largest
    |dX_i| the stiffness acts on (inf: none; dX itself is returned unclipped);
    iopt indexed by OPT_HIC, OPT_TASK_COMP, OPT_ACCEL (ACCEL_*), OPT_TASK (TASK_*);
    fopt indexed by FOPT_SINGULAR, FOPT_MAX_ERR; V0 (l, l) the eigenvectors of
    Λ⁻¹ from the previous cycle (the Jacobi start), overwritten with this cycle's.

    Returns (status, out, out_l, leak, cond Λ, manipulability, singular, saturated, max |θ̇|, ‖dX‖);
    out rows (m): τ, τ_effector, τ_comp, τ*_add, τ_add, θ̈; out_l rows (l): dX, dẊ.
    """
    m = q.shape[0]
    task = iopt[OPT_TASK]
    l = TASK_DIM[task]
    out = np.zeros((6, m))
    out_l = np.zeros((2, l))
    if not _inputs_finite(q, v, f):
        return BAD_INPUT, out, out_l, 0.0, 0.0, 0.0, False, False, 0.0, 0.0
    Minv, ok = _spd_inverse_upper(M)
    J = np.empty((l, m))
    dJdq = np.empty(l)
    for i in range(l):
        dJdq[i] = a6[i]
        for j in range(m):
            J[i, j] = J6[i, j]
    dX = task_error(task, p, R, x_d, R_d, l)
    Jv = _mv(J, v)
    dX_dot = np.empty(l)
    for i in range(l):
        dX_dot[i] = Jv[i] - rates[i]
    B = _mm(J, Minv)  # J M⁻¹
    Lam, w, singular = task_inertia(B, J, V0, fopt[FOPT_SINGULAR])
    # a = Ẍ_d − Me⁻¹(Be dẊ + Ke dX) − J̇θ̇;  τ_e = Jᵀ(Λ(a + Me⁻¹F) − F)
    t1 = _mv(Ct[0], dX_dot)
    dXc = np.empty(l)
    for i in range(l):
        dXc[i] = min(max(dX[i], -dx_clip[i]), dx_clip[i])
    t2 = _mv(Ct[1], dXc)
    t3 = _mv(Ct[2], f)
    a_f = np.empty(l)
    for i in range(l):
        a_f[i] = rates[l + i] - t1[i] - t2[i] - dJdq[i] + t3[i]
    La = _mv(Lam, a_f)
    for i in range(l):
        La[i] -= f[i]
    tau_e = _mtv(J, La)
    if iopt[OPT_TASK_COMP] != 0:
        tau_c = _mtv(J, _mv(Lam, _mv(B, h)))
    else:
        tau_c = h.copy()
    JTf = _mtv(J, f)
    tau_star = np.zeros(m)
    tau_add = np.zeros(m)
    leak = 0.0
    if iopt[OPT_HIC] != 0:
        Gamma = projector(B, Cj[0], singular)
        o = 2 * l
        b1 = _mv(Cj[1], rates[o + m:o + 2 * m])
        dqd = np.empty(m)
        dq = np.empty(m)
        tau_ec = np.empty(m)
        for i in range(m):
            dqd[i] = v[i] - rates[o + i]
            dq[i] = q[i] - q_d[i]
            tau_ec[i] = tau_e[i] + tau_c[i]
        b2 = _mv(Cj[2], dqd)
        b3 = _mv(Cj[3], dq)
        base = np.empty(m)
        for i in range(m):
            base[i] = b1[i] - b2[i] - b3[i] + rates[o + 3 * m + i]
        tau_star, ok2 = subtask_torque(iopt[OPT_ACCEL], Gamma, Minv, h, JTf, tau_ec, base, Cj[1],
                                       rates[o + 2 * m:o + 3 * m])
        ok = ok and ok2
        tau_add = _mv(Gamma, tau_star)
        jl = _mv(Lam, _mv(B, tau_add))  # J̄ᵀ τ_add = Λ B τ_add
        leak = math.sqrt(_dot(jl, jl))
    tau, saturated = clip_effort(tau_e, tau_c, tau_add, limits)
    acc = np.empty(m)
    for i in range(m):
        acc[i] = tau[i] - h[i] + JTf[i]
    qdd = _mv(Minv, acc)
    wmax = w[l - 1]
    lam_cond = wmax / w[0] if w[0] > 0.0 else np.inf
    manip = 1.0
    for k in range(l):
        manip *= w[k]
    manip = math.sqrt(max(manip, 0.0))
    vmax = 0.0
    too_fast = False
    for i in range(m):
        vmax = max(vmax, abs(v[i]))
        too_fast = too_fast or abs(v[i]) > vlimits[i]
    err = math.sqrt(_dot(dX, dX))
    total = 0.0
    for i in range(m):
        total += tau[i]
    status = OK
    if not (ok and math.isfinite(total)):
        status = NOT_FINITE
    elif too_fast:
        status = TOO_FAST
    elif err > fopt[FOPT_MAX_ERR]:
        status = TOO_FAR
    for i in range(m):
        out[0, i] = 0.0 if status != OK else tau[i]
        out[1, i] = tau_e[i]
        out[2, i] = tau_c[i]
        out[3, i] = tau_star[i]
        out[4, i] = tau_add[i]
        out[5, i] = qdd[i]
    for i in range(l):
        out_l[0, i] = dX[i]
        out_l[1, i] = dX_dot[i]
    return status, out, out_l, leak, lam_cond, manip, singular, saturated, vmax, err

# ------------------------------------------------------------------ the passivity tank's split
@_part
def _tank_cost(alpha, power, ramp, dt):
    if power <= 0.0:
        return alpha * power * dt
    return alpha * power * dt + 0.5 * alpha * alpha * power * ramp

@_part
def _tank_largest(power, ramp, dt, room):
    if power <= 0.0 or _tank_cost(1.0, power, ramp, dt) <= room:
        return 1.0
    if room <= 0.0:
        return 0.0
    a = 0.5 * power * ramp
    b = power * dt
    if a <= 0.0:
        return min(room / b, 1.0)
    return min((-b + math.sqrt(b * b + 4.0 * a * room)) / (2.0 * a), 1.0)

@_part
def _tank_ramp(tau, rate):
    r = 0.0
    for i in range(tau.shape[0]):
        r = max(r, abs(tau[i]) / rate[i])
    return r

@_jit
def tank_split(v, qdd, tau, tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd_dot, rate, limits, s_in):
    """hic_controller.tank.split_numpy, compiled: the same inputs, the same outputs."""
    return _tank_split(v, qdd, tau, tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd_dot, rate, limits, s_in)

@_jit
def _tank_split(v, qdd, tau, tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd_dot, rate, limits, s_in):
    kappa, h, energy, sub_energy, floor = s_in[0], s_in[1], s_in[2], s_in[3], s_in[4]
    prev_s, prev_a, step, refill, refill_sub = s_in[5], s_in[6], s_in[7], s_in[8], s_in[9]
    m = v.shape[0]
    base = np.empty(m)
    vm = np.empty(m)
    for i in range(m):
        base[i] = tau_add[i] - (nle[i] - tau_comp[i])
        vm[i] = v[i] + 0.5 * h * qdd[i]
    xdot = _mv(J, v)
    bx = _mv(Be, xdot)
    kx = _mv(Kp, dX)
    w = np.empty(xdot.shape[0])
    for i in range(w.shape[0]):
        w[i] = kx[i] + kappa * bx[i]
    jw = _mtv(J, w)
    bv = _mv(Bj, v)
    damp = np.empty(m)
    tau_p = np.empty(m)
    tau_sub = np.empty(m)
    tau_shape = np.empty(m)
    for i in range(m):
        damp[i] = kappa * bv[i]
        tau_p[i] = g[i] - jw[i] - damp[i]
        tau_sub[i] = base[i] + damp[i]
        tau_shape[i] = tau[i] - tau_p[i] - tau_sub[i]
    gain = kappa * _dot(xdot, bx) + _dot(kx, xd_dot)
    earned = h * _dot(v, damp)
    room_s = energy - floor + h * gain
    room_a = sub_energy - floor + earned
    p_s = _dot(vm, tau_shape)
    a_a = 0.0 if sub_energy < floor else _tank_largest(_dot(vm, tau_sub), _tank_ramp(tau_sub, rate), h, room_a)
    a_s = 0.0 if energy < floor else _tank_largest(p_s, _tank_ramp(tau_shape, rate), h, room_s)
    a_a = min(a_a, prev_a + (step if sub_energy >= refill_sub else 0.0))
    a_s = min(a_s, prev_s + (step if energy >= refill or p_s * h <= room_s * step else 0.0))
    s_out = np.empty(3)
    acc = np.empty(m)
    if a_a >= 1.0 and a_s >= 1.0:
        for i in range(m):
            acc[i] = tau_sub[i] - damp[i]
        s_out[0] = 1.0
        s_out[1] = 1.0
        s_out[2] = 0.0
        return tau, acc, s_out
    sub = np.empty(m)
    out = np.empty(m)
    rest = np.empty(m)
    for i in range(m):
        sub[i] = a_a * tau_sub[i]
        pre = tau_p[i] + a_s * tau_shape[i] + sub[i]
        out[i] = min(max(pre, -limits[i]), limits[i])
        rest[i] = a_s * tau_shape[i] + (out[i] - pre)
    beta = min(_tank_largest(_dot(vm, rest), _tank_ramp(rest, rate), h, room_s),
               _tank_largest(_dot(vm, sub), _tank_ramp(sub, rate), h, room_a))
    if beta < 1.0:
        for i in range(m):
            sub[i] = beta * sub[i]
            rest[i] = beta * rest[i]
            out[i] = min(max(tau_p[i] + rest[i] + sub[i], -limits[i]), limits[i])
        a_a = beta * a_a
        a_s = beta * a_s
    for i in range(m):
        acc[i] = sub[i] - damp[i]
    s_out[0] = a_s
    s_out[1] = a_a
    s_out[2] = 1.0
    return out, acc, s_out

@_part
def _quad(K, x):
    s = 0.0
    n = x.shape[0]
    for i in range(n):
        r = 0.0
        for j in range(n):
            r += K[i, j] * x[j]
        s += x[i] * r
    return 0.5 * s

@_jit
def tank_step(dq, tau_prev, dU, dX, Ke, Kp, st, par, new_ke, v, qdd, tau, tau_add, nle, tau_comp, g, J, Be, Bj,
              xd_dot, rate, limits, Mt, V0, out, sub):
    """hic_controller.tank.step_numpy, compiled: one cycle's books, split, damper share and counts in one
    call (st, Kp, V0, out and sub in place; indices as tank.ST_*, tank.PAR_*). Mt: M transposed (Pinocchio's
    F-ordered M as a C array: its lower triangle is M's upper one). Returns whether the tank scaled."""
    st[8] = st[2]  # this cycle's split starts from the last cycle's scales
    st[9] = st[3]
    tank_books(dq, tau_prev, sub, dU, dX, Ke, Kp, st, par, new_ke)
    h = max(par[4], 1e-6)
    s_in = np.empty(10)
    s_in[0] = 1.0
    s_in[1] = h
    s_in[2] = st[0]
    s_in[3] = st[1]
    s_in[4] = par[0]
    s_in[5] = st[8]
    s_in[6] = st[9]
    s_in[7] = h / par[5]
    s_in[8] = par[6]
    s_in[9] = par[7]
    o, sb, so = _tank_split(v, qdd, tau, tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd_dot, rate, limits,
                            s_in)
    acting = so[2] != 0.0
    if acting:  # the dampers within what one held step renders, the split again if not
        n = Mt.shape[0]
        Mu = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                Mu[i, j] = Mt[j, i]
        kappa = tank_damper_share(Mu, J, Be, Bj, h, V0)
        if kappa < 1.0:
            s_in[0] = kappa
            o, sb, so = _tank_split(v, qdd, tau, tau_add, nle, tau_comp, g, J, Kp, dX, Be, Bj, xd_dot, rate,
                                    limits, s_in)
            acting = so[2] != 0.0
    for i in range(sub.shape[0]):
        sub[i] = sb[i]
        out[i] = o[i]
    st[2] = so[0]
    st[3] = so[1]
    st[10] = 1.0 if acting else 0.0
    st[11] = max(st[11], par[0] - min(st[0], st[1]))  # how far below its floor a tank went
    if acting:
        st[12] += 1.0
        st[13] = min(st[13], so[0], so[1])
    return acting

@_jit
def tank_books(dq, tau_prev, sub_last, dU, dX, Ke, Kp, st, par, new_ke):
    """hic_controller.tank.books_numpy, compiled (st and Kp in place; indices as tank.ST_*, tank.PAR_*)."""
    floor, ceiling, sub_ceiling, fill_power, dt = par[0], par[1], par[2], par[3], par[4]
    V = _quad(Kp, dX)
    if st[7] != 0.0:
        work = _dot(tau_prev, dq) - dU
        sub = _dot(sub_last, dq)
        fill = fill_power * max(dt, 0.0)
        st[1] += fill - sub
        st[0] += fill - (work - sub) - (V - st[4])
    share = 1.0
    if new_ke:
        n = dX.shape[0]
        D = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                D[i, j] = Ke[i, j] - Kp[i, j]
        dV = _quad(D, dX)
        e = st[0]
        share = 1.0 if dV <= 0.0 or e - dV >= floor else max(e - floor, 0.0) / dV
        for i in range(n):
            for j in range(n):
                Kp[i, j] = Ke[i, j] if share >= 1.0 else Kp[i, j] + share * D[i, j]
        st[0] -= share * dV
        V = _quad(Kp, dX)
    st[4] = V
    st[6] = share
    if st[0] > ceiling:
        st[5] += st[0] - ceiling
        st[0] = ceiling
    if st[1] > sub_ceiling:
        st[5] += st[1] - sub_ceiling
        st[1] = sub_ceiling
    st[7] = 1.0

@_jit
def tank_damper_share(M, J, Be, Bj, h, V0):
    """hic_controller.tank.damper_share_numpy, compiled: κ = min(1, 1 / (h λ_max(M⁻¹D))), D = JᵀBeJ + Bj, M
    given by its upper triangle; λ_max(M⁻¹D) as the largest eigenvalue of L⁻¹ D L⁻ᵀ (M = L Lᵀ; the same
    spectrum, symmetric), its Jacobi started from V0 (the last call's eigenvectors, updated in place: a sweep
    or two instead of six). 1 when M is not positive definite (the law stops on it)."""
    Li, ok = _cholesky_inverse_upper(M)
    if not ok:
        return 1.0
    n, l = J.shape[1], J.shape[0]
    D = np.empty((n, n))
    BJ = _mm(Be, J)
    for i in range(n):
        for j in range(n):
            s = Bj[i, j]
            for k in range(l):
                s += J[k, i] * BJ[k, j]
            D[i, j] = s
    S = _mm(Li, _mmt(D, Li))  # L⁻¹ D L⁻ᵀ
    w, V = eigh_from(S, V0)
    V0[:, :] = V
    lam = w[n - 1]
    return 1.0 if lam * h <= 1.0 else 1.0 / (lam * h)
