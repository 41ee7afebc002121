"""The law's linear algebra as one compiled kernel (numba), for a 1 kHz loop in Python.

Each numpy call costs ~1–3 µs at these sizes and the law needs ~50 of them; compiled, the whole
cycle's algebra costs a few µs. The maths is exactly :meth:`hic_controller.law.HicLaw.compute`'s
(see there); ``law.py`` keeps a pure-numpy path (``backend="numpy"``) that the tests compare
with this one. Compiled once per machine and cached beside the module (numba ``cache=True``).
"""

from __future__ import annotations

import numpy as np

try:
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover - numba is in requirements.lock
    AVAILABLE = False

__all__ = ["AVAILABLE", "cycle"]

if AVAILABLE:

    @numba.njit(cache=True, fastmath=False)
    def cycle(J, dJdq, h, Minv, v, dq, dX, f, refs_l, refs_m, Ct, Cj, limits, flags, threshold):
        """One cycle's algebra and checks.

        refs_l = [Ẋ_d, Ẍ_d] (2, l); refs_m = [θ̇_d, θ̈_d, θ̈_measured] (3, m);
        Ct = [Me⁻¹Be, Me⁻¹Ke, Me⁻¹] (3, l, l); Cj = [W⁻², Mj, Bj, Kj] (4, m, m);
        limits: |τ| bounds (inf: none); flags = [hic, task compensation, accel 0/1/2 model/measured/none].
        """
        l, m = J.shape
        hic, task_comp, accel = flags[0] != 0, flags[1] != 0, flags[2]
        JT = np.ascontiguousarray(J.T)
        B = J @ Minv
        w, V = np.linalg.eigh(B @ JT)  # Λ⁻¹ = J M⁻¹ Jᵀ
        wmax = w[l - 1]
        floor = threshold * wmax
        singular = (w[0] < floor) or not (wmax > 0.0)
        lim = floor if floor > 0.0 else 1e-300
        Vs = V.copy()
        for j in range(l):
            Vs[:, j] = V[:, j] / max(w[j], lim)
        Lam = Vs @ np.ascontiguousarray(V.T)
        dX_dot = J @ v - refs_l[0]
        a_cmd = refs_l[1] - Ct[0] @ dX_dot - Ct[1] @ dX - dJdq
        tau_e = JT @ (Lam @ (a_cmd + Ct[2] @ f) - f)
        if task_comp:
            tau_c = JT @ (Lam @ (B @ h))
        else:
            tau_c = h.copy()
        JTf = JT @ f
        tau_star = np.zeros(m)
        tau_add = np.zeros(m)
        leak = 0.0
        if hic:
            BW = B @ Cj[0]
            C = BW @ np.ascontiguousarray(B.T)
            if singular:
                cw, cV = np.linalg.eigh(C)
                cmax = cw[l - 1]
                Cinv = np.zeros((l, l))
                for j in range(l):
                    if cw[j] > 1e-12 * max(cmax, 1e-300):
                        Cinv += np.outer(cV[:, j], cV[:, j]) / cw[j]
            else:
                Cinv = np.ascontiguousarray(np.linalg.inv(C))
            Gamma = np.eye(m) - np.ascontiguousarray(BW.T) @ (Cinv @ B)
            Mj = Cj[1]
            base = Mj @ refs_m[1] - Cj[2] @ (v - refs_m[0]) - Cj[3] @ dq
            if accel == 0:
                MjMinv = Mj @ Minv
                rhs = tau_e + tau_c + Gamma @ (MjMinv @ (h - JTf) + base)
                tau_loop = np.linalg.solve(np.eye(m) + Gamma @ MjMinv, rhs)
                tau_star = base - Mj @ (Minv @ (tau_loop - h + JTf))
            elif accel == 1:
                tau_star = base - Mj @ refs_m[2]
            else:
                tau_star = base
            tau_add = Gamma @ tau_star
            jl = Lam @ (B @ tau_add)
            leak = np.sqrt(jl @ jl)
        tau = tau_e + tau_c + tau_add
        saturated = False
        for i in range(m):
            if tau[i] > limits[i]:
                tau[i] = limits[i]
                saturated = True
            elif tau[i] < -limits[i]:
                tau[i] = -limits[i]
                saturated = True
        qdd = Minv @ (tau - h + JTf)
        lam_cond = wmax / w[0] if w[0] > 0 else np.inf
        manip = 1.0
        for j in range(l):
            manip *= w[j]
        manip = np.sqrt(max(manip, 0.0))
        vmax = np.max(np.abs(v))
        err = np.sqrt(dX @ dX)
        finite = np.isfinite(np.sum(tau))
        return (tau, tau_e, tau_c, tau_star, tau_add, dX_dot, qdd, leak, lam_cond, manip, singular, saturated,
                vmax, err, finite)
else:  # pragma: no cover
    cycle = None
