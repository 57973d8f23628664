"""numba kernel of the independent airframe EKF: one predict/update recursion over the samples.

State layout (N rotors; body FRD, world NED, SI):
    x[0:N]         rotor speeds w_i [rad/s]
    x[N:N+3]       body rates p, q [rad/s] and the yaw momentum L = r - j_z sum(s_i w_i)
                   [rad/s] (vehicle and rotors about z over J_zz: the rotors' reaction torque
                   is internal, so no modelled rotor acceleration enters the yaw dynamics)
    x[N+3:N+6]     velocity, NED [m/s]: the modelled specific force (thrust and drag, no
                   accelerometer bias) integrated, measured by the log's velocity; this is what
                   makes the accelerometer bias observable apart from c_T
    x[IP:IP+12]    parameter states: log(parameter / nominal) for the positive ones, else
                   parameter / nominal (J_r/J_zz; f stored absolute):
                   k_h (slope of the steady speed at s_h), w_c (steady speed at s_h),
                   a = 1/T_m, c_T, b_x = 1/J_xx,
                   b_y = 1/J_yy, k_z = c_M/J_zz, j_z = J_r/J_zz, C_d_x, C_d_y, C_d_z,
                   f (thrust curve, PX4 THR_MDL_FAC form)
    x[IB:IB+3]     accelerometer bias [m/s^2]
    x[IV:IV+2]     horizontal wind, north and east [m/s] (random walk)
    x[ID:ID+3]     unmodelled angular acceleration per axis [rad/s^2] (random walk)
    x[IG]          local gravity minus the standard G [m/s^2] (9.780-9.832 on Earth)
Process (exact first-order motor with the thrust curve, Euler rigid body with rotor terms):
    w_ss = w_c + k_h (u(s) - u(s_h)) / u'(s_h),  u(s) = sqrt(f s^2 + (1 - f) s),
    w+ = w + (1 - exp(-a dt)) (w_ss - w)
(centred on the hover command s_h: hover data fix the speed w_c and slope k_h there, linearly,
and f only bends the map away from it; C_r = k_h / u'(s_h) and w_b = w_c - C_r u(s_h) follow.
With C_r itself as the state a hover start moved C_r and f along their ridge of equal slope:
sweep airframe 1002 (bench/sweep_identify.py) from the true values ran C_r to its bound in 1.3 s)
    p' = b_x (c_T sum(-y_i w_i^2) + J_r q W - (J_zz - J_yy) q r) + d_p
    q' = b_y (c_T sum(x_i w_i^2) - J_r p W - (J_xx - J_zz) r p) + d_q
    L' = k_z sum(s_i w_i^2) - (J_yy - J_xx)/J_zz p q + d_r,  r = L + j_z sum(s_i w_i)
(equivalent to r' = k_z sum(s_i w_i^2) + j_z sum(s_i w_i') - ... + d_r)
with W = sum s_i w_i, J_r = j_z J_zz (J_zz from the airframe file, else J_xx + J_yy).
    v' = (G + dg) e_D + R f_model,  f_model = -C_d v_a|v_a|/m - e_z c_T sum(c_i w_i^2)/m
Measurements (sequential scalar updates, 5-sigma gate): gyro; specific force
f = f_model + bias with the air velocity v_a = v_body - R^T wind; RPM; velocity (NED).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from logtool.geodesy import STANDARD_GRAVITY

N_PARAM = 12
N_EXTRA = N_PARAM + 3 + 2 + 3 + 1   # parameters, accel bias, wind, torque disturbance, gravity
N_FAST = 6          # body states after the rotor speeds: p, q, L, v_N, v_E, v_D
G = STANDARD_GRAVITY  # m/s^2
P_KH, P_WB, P_A, P_CT, P_BX, P_BY, P_KZ, P_JZ, P_CDX, P_CDY, P_CDZ, P_F = range(N_PARAM)
GATE2 = 25.0        # specific force: squared normalised innovation above which it is skipped
MIN_U2 = 1e-6       # floor of the thrust-curve radicand


def layout(n: int) -> tuple[int, int, int, int, int, int]:
    """Return (IP, IB, IV, ID, IG, dim) for n rotors."""
    ip = n + N_FAST
    return (ip, ip + N_PARAM, ip + N_PARAM + 3, ip + N_PARAM + 5, ip + N_PARAM + 8,
            n + N_FAST + N_EXTRA)


@njit(cache=True, error_model='numpy')
def hover_curve(s_h: float, f: float) -> tuple[float, float, float, float]:
    """The thrust curve u(s) = sqrt(f s^2 + (1 - f) s) at the hover command s_h: u, du/df,
    u' = du/ds and du'/df there (the motor map is centred on it)."""
    u_h = math.sqrt(max(f * s_h * s_h + (1.0 - f) * s_h, MIN_U2))
    du_h = (s_h * s_h - s_h) / (2.0 * u_h)
    n_h = 2.0 * f * s_h + 1.0 - f
    return u_h, du_h, n_h / (2.0 * u_h), (2.0 * s_h - 1.0) / (2.0 * u_h) - n_h * du_h / (
        2.0 * u_h * u_h)


@njit(cache=True, error_model='numpy')
def _sym_update(P: np.ndarray, Ph: np.ndarray, s: float) -> None:
    """P -= Ph Ph^T / s (a scalar measurement's covariance update), in place."""
    n = P.shape[0]
    for i in range(n):
        ki = Ph[i] / s
        if ki == 0.0:
            continue
        for j in range(n):
            P[i, j] -= ki * Ph[j]


@njit(cache=True, error_model='numpy')
def _scalar(x: np.ndarray, P: np.ndarray, hidx: np.ndarray, hval: np.ndarray, nh: int,
            y: float, r: float, Ph: np.ndarray, gate: float) -> tuple[float, bool]:
    """One scalar update with a sparse H (nh entries); return (innovation variance, used).

    A sample whose squared normalised innovation exceeds `gate` is skipped (0: never).
    """
    n = P.shape[0]
    for i in range(n):
        acc = 0.0
        for k in range(nh):
            acc += P[i, hidx[k]] * hval[k]
        Ph[i] = acc
    s = r
    for k in range(nh):
        s += hval[k] * Ph[hidx[k]]
    if s <= 0.0 or (gate > 0.0 and y * y > gate * s):
        return s, False
    for i in range(n):
        x[i] += Ph[i] * y / s
    _sym_update(P, Ph, s)
    return s, True


@njit(cache=True, error_model='numpy')
def _sparse_propagate(P: np.ndarray, F: np.ndarray, fcols: np.ndarray, fcnt: np.ndarray,
                      q: np.ndarray, rows: np.ndarray, blk: np.ndarray) -> None:
    """P <- F P F^T + diag(q) for a symmetric P, F the identity except its first nr =
    len(fcnt) rows, whose non-zero columns are fcols[i, :fcnt[i]]; rows (nr, n) and blk
    (nr, nr) are work buffers.

    Only the first nr rows and columns change: rows = F[:nr] P; the new P[:nr, :nr] is
    rows F[:nr]^T; the rest of the first nr rows is rows' (P[nr:, nr:] is unchanged), and
    by symmetry the first nr columns are their transpose.
    """
    n = P.shape[0]
    nr = fcnt.shape[0]
    for i in range(nr):   # rows = F[:nr] P, as row combinations (contiguous)
        for j in range(n):
            rows[i, j] = 0.0
        for c in range(fcnt[i]):
            k = fcols[i, c]
            f = F[i, k]
            for j in range(n):
                rows[i, j] += f * P[k, j]
    for j in range(nr):   # blk = rows F[:nr]^T
        for i in range(nr):
            acc = 0.0
            for c in range(fcnt[i]):
                k = fcols[i, c]
                acc += rows[j, k] * F[i, k]
            blk[j, i] = acc
    for i in range(nr):
        for j in range(nr, n):
            P[i, j] = rows[i, j]
            P[j, i] = rows[i, j]
        for j in range(nr):
            P[j, i] = blk[j, i]
    for i in range(n):
        P[i, i] += q[i]


@njit(cache=True, error_model='numpy')
def _values(x: np.ndarray, ip: int, nom: np.ndarray, islog: np.ndarray, th: np.ndarray,
            dv: np.ndarray) -> None:
    """Parameter values th and their derivatives dv with respect to the states, in place."""
    for j in range(N_PARAM):
        _value(x, ip, nom, islog, th, dv, j)


@njit(cache=True, error_model='numpy')
def _value(x: np.ndarray, ip: int, nom: np.ndarray, islog: np.ndarray, th: np.ndarray,
           dv: np.ndarray, j: int) -> None:
    """Parameter j's value th[j] and derivative dv[j] (as `_values`, one parameter)."""
    if islog[j]:
        th[j] = nom[j] * math.exp(x[ip + j])
        dv[j] = th[j]
    else:
        th[j] = nom[j] * x[ip + j]
        dv[j] = nom[j]


@njit(cache=True, error_model='numpy')
def _structure(n: int, ip: int, idd: int) -> tuple[np.ndarray, np.ndarray]:
    """Non-zero columns of the Jacobian's fast-state rows (rotor speeds, p, q, L, velocity)."""
    fcols = np.zeros((n + N_FAST, n + 12), dtype=np.int64)
    fcnt = np.zeros(n + N_FAST, dtype=np.int64)
    for i in range(n):
        fcols[i, :5] = (i, ip + P_KH, ip + P_WB, ip + P_A, ip + P_F)
        fcnt[i] = 5
    extra = ((ip + P_CT, ip + P_BX, ip + P_JZ, idd, -1, -1, -1),
             (ip + P_CT, ip + P_BY, ip + P_JZ, idd + 1, -1, -1, -1),
             (ip + P_KZ, ip + P_JZ, ip + P_KH, ip + P_WB, ip + P_A, ip + P_F, idd + 2))
    for a in range(3):
        c = 0
        for k in range(n + 3):
            fcols[n + a, c] = k
            c += 1
        for k in extra[a]:
            if k >= 0:
                fcols[n + a, c] = k
                c += 1
        fcnt[n + a] = c
    iv = ip + N_PARAM + 3
    for a in range(3):   # velocity: rotors, itself, c_T, drag, wind, gravity
        c = 0
        for k in range(n):
            fcols[n + 3 + a, c] = k
            c += 1
        for k in (n + 3 + a, ip + P_CT, ip + P_CDX, ip + P_CDY, ip + P_CDZ, iv, iv + 1,
                  idd + 3):
            fcols[n + 3 + a, c] = k
            c += 1
        fcnt[n + 3 + a] = c
    return fcols, fcnt


@njit(cache=True, error_model='numpy')
def run(x: np.ndarray, P: np.ndarray, q: np.ndarray, nom: np.ndarray, geo: np.ndarray,
        consts: np.ndarray, sigma: np.ndarray, gyro: np.ndarray, acc: np.ndarray,
        vb: np.ndarray, rot: np.ndarray, rpm: np.ndarray, tau: np.ndarray, vel: np.ndarray,
        seg: np.ndarray, body: np.ndarray, w0: np.ndarray, v0: np.ndarray,
        r_meas: np.ndarray, use: np.ndarray, bounds: np.ndarray,
        islog: np.ndarray,
        innov: np.ndarray, svar: np.ndarray, ckpt: np.ndarray, ck_x: np.ndarray,
        ck_p: np.ndarray) -> tuple[float, int]:
    """Run the filter over the segments; x, P hold the final state; return (log-lik, updates).

    Args:
        x, P, q: State, covariance and per-step process noise (diagonal), layout(n).
        nom: Nominal parameter values (N_PARAM).
        geo: Rotor table (n, 4): x_i, y_i [m], spin s_i (+1 CCW), thrust-axis z share.
        consts: [dt, mass, J_zz from the file (0: J_xx + J_yy), reset var of w, reset var of
            rates, hover command s_h].
        sigma: Commands at the step times (already delayed), (K, n).
        gyro, acc: (K, 3); vb: body velocity (K, 3); rot: body->NED rotations (K, 3, 3).
        rpm: RPM samples mapped to steps (K, n), NaN where none; tau: their offset [s] (K,).
        vel: Logged NED velocity samples mapped to steps (K, 3), NaN where none.
        seg: (S, 2) step ranges [k0, k1) of the segments to run.
        body: (S,) False for a rotor-only segment (armed on the ground, the take-off): there
            only the RPM updates; the rigid body, not free or not yet level, is not measured
            (its states restart at the next segment).
        w0: (S, n, 2) rotor speeds at each segment's first step [rad/s] and the variance of
            their interpolation between RPM samples [(rad/s)^2] (the RPM's own variance is
            consts[3]).
        v0: (S, 3, 2) NED velocity at each segment's first step [m/s] and a variance added to
            the measurement's r_meas[7:10] (large where the log has none there).
        r_meas: Measurement variances: gyro (3), accel (3), RPM (1), velocity (3).
        use: Which groups update: [gyro, accel, rpm, velocity] (velocity also switches its
            propagation: it needs the attitude and body velocity).
        bounds: (N_PARAM, 2) bounds of the parameter states (clipped after each update).
        islog: Per parameter, True when its state is log(parameter / nominal) (positive
            parameters: no bound is reached in practice), else parameter / nominal.
        innov, svar: (K, 11) out: innovation and its predicted variance per channel
            (gyro 3, accel 3, first RPM, -, velocity 3), NaN where not updated; innov[:, 7]
            the RPM log-likelihood of the step (all rotors).
        ckpt: Counts of steps run (in the order of seg) after which the parameters are
            recorded, increasing; ck_x, ck_p: out,
            (len(ckpt), N_PARAM) multipliers and (len(ckpt), N_PARAM, N_PARAM) their
            covariance there.
    """
    n = geo.shape[0]
    ip = n + N_FAST
    ib = ip + N_PARAM
    iv = ib + 3
    idd = iv + 2
    ig = idd + 3
    nf = n + N_FAST
    dim = x.shape[0]
    dt, m, jzz_file, r_w0, r_p0 = consts[0], consts[1], consts[2], consts[3], consts[4]
    s_h = consts[5]
    F = np.zeros((dim, dim))
    fcols, fcnt = _structure(n, ip, idd)
    rows = np.zeros((nf, dim))
    blk = np.zeros((nf, nf))
    Ph = np.zeros(dim)
    hidx = np.zeros(dim, dtype=np.int64)
    hval = np.zeros(dim)
    dwp = np.zeros((n, 4))      # d w+_i / d (k_h, w_c, a, f) states
    wnew = np.zeros(n)
    uu = np.zeros(n)
    th = np.zeros(N_PARAM)
    dv = np.zeros(N_PARAM)
    ss = np.zeros(n)
    dvel = np.zeros(3)
    fmod = np.zeros(3)    # modelled specific force, body [m/s^2]
    vair = np.zeros(3)    # air-relative velocity, body [m/s]
    loglik = 0.0
    count = 0
    c_next = 0
    done = 0   # steps run so far, in the order of seg
    for s_i in range(seg.shape[0]):
        k0, k1 = seg[s_i, 0], seg[s_i, 1]
        u_gyro, u_acc, u_vel = use[0] and body[s_i], use[1] and body[s_i], use[3] and body[s_i]
        # fresh fast states at each segment start: rotor speeds and rates from the measurements
        for i in range(n):
            x[i] = w0[s_i, i, 0]
        for j in range(3):
            x[n + j] = gyro[k0, j] if math.isfinite(gyro[k0, j]) else 0.0
        _values(x, ip, nom, islog, th, dv)
        for i in range(n):
            x[n + 2] -= th[P_JZ] * geo[i, 2] * x[i]   # yaw momentum L = r - j_z sum(s_i w_i)
        for j in range(3):
            x[n + 3 + j] = v0[s_i, j, 0]
        for i in range(nf):
            for j in range(dim):
                P[i, j] = 0.0
                P[j, i] = 0.0
        for i in range(n):
            P[i, i] = r_w0 + w0[s_i, i, 1]
        for j in range(3):
            P[n + j, n + j] = r_p0
            P[n + 3 + j, n + 3 + j] = r_meas[7 + j] + v0[s_i, j, 1] if u_vel else 0.0
        for k in range(k0, k1 - 1):
            _values(x, ip, nom, islog, th, dv)
            k_h, w_c, a, c_t = th[P_KH], th[P_WB], th[P_A], th[P_CT]
            b_x, b_y, k_z, j_z = th[P_BX], th[P_BY], th[P_KZ], th[P_JZ]
            f = x[ip + P_F]
            u_h, du_h, up_h, dup_h = hover_curve(s_h, f)
            j_xx, j_yy = 1.0 / b_x, 1.0 / b_y
            jzz = jzz_file if jzz_file > 0.0 else j_xx + j_yy
            g_r = j_z * jzz      # J_r [kg m^2]
            e = math.exp(-a * dt)
            phi = 1.0 - e
            p, qq, ell = x[n], x[n + 1], x[n + 2]
            tx = 0.0
            ty = 0.0
            tz = 0.0
            wsum = 0.0
            for i in range(n):
                sg = sigma[k, i]
                g = f * sg * sg + (1.0 - f) * sg
                u = math.sqrt(max(g, MIN_U2))
                uu[i] = u
                v = (u - u_h) / up_h
                ss[i] = w_c + k_h * v
                w = x[i]
                err = ss[i] - w
                wnew[i] = w + phi * err
                dwp[i, 0] = phi * v * dv[P_KH]
                dwp[i, 1] = phi * dv[P_WB]
                dwp[i, 2] = dt * e * err * dv[P_A]
                dv_f = (((sg * sg - sg) / (2.0 * u) - du_h) * up_h - (u - u_h) * dup_h) / (
                    up_h * up_h)
                dwp[i, 3] = phi * k_h * dv_f
                w2 = w * w
                tx -= geo[i, 1] * w2
                ty += geo[i, 0] * w2
                tz += geo[i, 2] * w2
                wsum += geo[i, 2] * w
            cx = jzz - j_yy
            cy = j_xx - jzz
            cz = (j_yy - j_xx) / jzz
            r = ell + j_z * wsum   # body yaw rate from the yaw momentum state
            ax = c_t * tx + g_r * qq * wsum - cx * qq * r
            ay = c_t * ty - g_r * p * wsum - cy * r * p
            pd = b_x * ax + x[idd]
            qd = b_y * ay + x[idd + 1]
            ld = k_z * tz - cz * p * qq + x[idd + 2]
            # Jacobian rows of the fast states (the rest of F is the identity)
            for i in range(nf):
                for j in range(dim):
                    F[i, j] = 0.0
            for i in range(n):
                F[i, i] = e
                F[i, ip + P_KH] = dwp[i, 0]
                F[i, ip + P_WB] = dwp[i, 1]
                F[i, ip + P_A] = dwp[i, 2]
                F[i, ip + P_F] = dwp[i, 3]
                F[n, i] = dt * b_x * (-2.0 * c_t * geo[i, 1] * x[i] + g_r * qq * geo[i, 2])
                F[n + 1, i] = dt * b_y * (2.0 * c_t * geo[i, 0] * x[i] - g_r * p * geo[i, 2])
                F[n + 2, i] = dt * 2.0 * k_z * geo[i, 2] * x[i]
            F[n, n] = 1.0
            F[n, n + 1] = dt * b_x * (g_r * wsum - cx * r)
            F[n, n + 2] = -dt * b_x * cx * qq
            F[n, ip + P_CT] = dt * b_x * tx * dv[P_CT]
            F[n, ip + P_BX] = dt * ax * dv[P_BX]
            F[n, ip + P_JZ] = dt * b_x * jzz * qq * wsum * dv[P_JZ]
            F[n, idd] = dt
            F[n + 1, n + 1] = 1.0
            F[n + 1, n] = dt * b_y * (-g_r * wsum - cy * r)
            F[n + 1, n + 2] = -dt * b_y * cy * p
            F[n + 1, ip + P_CT] = dt * b_y * ty * dv[P_CT]
            F[n + 1, ip + P_BY] = dt * ay * dv[P_BY]
            F[n + 1, ip + P_JZ] = -dt * b_y * jzz * p * wsum * dv[P_JZ]
            F[n + 1, idd + 1] = dt
            F[n + 2, n + 2] = 1.0
            F[n + 2, n] = -dt * cz * qq
            F[n + 2, n + 1] = -dt * cz * p
            F[n + 2, ip + P_KZ] = dt * tz * dv[P_KZ]
            F[n + 2, idd + 2] = dt
            for j in range(3):
                F[n + 3 + j, n + 3 + j] = 1.0
            if u_vel:   # velocity: gravity plus the modelled specific force, in NED
                thrust = 0.0
                for i in range(n):
                    thrust += geo[i, 3] * x[i] * x[i]
                for j in range(3):
                    vair[j] = vb[k, j] - (rot[k, 0, j] * x[iv] + rot[k, 1, j] * x[iv + 1])
                    fmod[j] = -th[P_CDX + j] * vair[j] * abs(vair[j]) / m
                fmod[2] -= c_t * thrust / m
                for ax in range(3):
                    r_ = n + 3 + ax
                    acc_a = G + x[ig] if ax == 2 else 0.0
                    for j in range(3):
                        acc_a += rot[k, ax, j] * fmod[j]
                    dvel[ax] = dt * acc_a
                    for i in range(n):
                        F[r_, i] = -dt * rot[k, ax, 2] * 2.0 * c_t * geo[i, 3] * x[i] / m
                    F[r_, ip + P_CT] = -dt * rot[k, ax, 2] * thrust / m * dv[P_CT]
                    for j in range(3):
                        F[r_, ip + P_CDX + j] = (-dt * rot[k, ax, j] * vair[j] * abs(vair[j]) / m
                                                 * dv[P_CDX + j])
                    for c in range(2):
                        sw = 0.0
                        for j in range(3):
                            sw += (rot[k, ax, j] * 2.0 * th[P_CDX + j] * abs(vair[j])
                                   * rot[k, c, j] / m)
                        F[r_, iv + c] = dt * sw
                    if ax == 2:
                        F[r_, ig] = dt
            for i in range(n):
                x[i] = wnew[i]
            x[n] = p + dt * pd
            x[n + 1] = qq + dt * qd
            x[n + 2] = ell + dt * ld
            if u_vel:
                for ax in range(3):
                    x[n + 3 + ax] += dvel[ax]
            _sparse_propagate(P, F, fcols, fcnt, q, rows, blk)
            kk = k + 1
            # gyro
            if u_gyro:
                for j in range(3):
                    z = gyro[kk, j]
                    if not math.isfinite(z):
                        continue
                    hidx[0] = n + j
                    hval[0] = 1.0
                    h = x[n + j]
                    nh = 1
                    if j == 2:   # r = L + j_z sum(s_i w_i)
                        _value(x, ip, nom, islog, th, dv, P_JZ)
                        wsum = 0.0
                        for i in range(n):
                            wsum += geo[i, 2] * x[i]
                            hidx[nh] = i
                            hval[nh] = th[P_JZ] * geo[i, 2]
                            nh += 1
                        h += th[P_JZ] * wsum
                        hidx[nh] = ip + P_JZ
                        hval[nh] = wsum * dv[P_JZ]
                        nh += 1
                    y = z - h
                    s, ok = _scalar(x, P, hidx, hval, nh, y, r_meas[j], Ph, 0.0)
                    if ok:
                        innov[kk, j] = y
                        svar[kk, j] = s
                        loglik -= 0.5 * (math.log(s) + y * y / s)
                        count += 1
            # specific force
            if u_acc and math.isfinite(vb[kk, 0]):
                for j in range(3):
                    z = acc[kk, j]
                    if not math.isfinite(z):
                        continue
                    _value(x, ip, nom, islog, th, dv, P_CDX + j)
                    _value(x, ip, nom, islog, th, dv, P_CT)
                    cd, c_t = th[P_CDX + j], th[P_CT]
                    va = vb[kk, j] - (rot[kk, 0, j] * x[iv] + rot[kk, 1, j] * x[iv + 1])
                    h = -cd * va * abs(va) / m + x[ib + j]
                    nh = 0
                    hidx[nh] = ip + P_CDX + j
                    hval[nh] = -va * abs(va) / m * dv[P_CDX + j]
                    nh += 1
                    hidx[nh] = ib + j
                    hval[nh] = 1.0
                    nh += 1
                    hidx[nh] = iv
                    hval[nh] = 2.0 * cd * abs(va) * rot[kk, 0, j] / m
                    nh += 1
                    hidx[nh] = iv + 1
                    hval[nh] = 2.0 * cd * abs(va) * rot[kk, 1, j] / m
                    nh += 1
                    if j == 2:
                        thrust = 0.0
                        for i in range(n):
                            thrust += geo[i, 3] * x[i] * x[i]
                            hidx[nh] = i
                            hval[nh] = -2.0 * c_t * geo[i, 3] * x[i] / m
                            nh += 1
                        h -= c_t * thrust / m
                        hidx[nh] = ip + P_CT
                        hval[nh] = -thrust / m * dv[P_CT]
                        nh += 1
                    y = z - h
                    s, ok = _scalar(x, P, hidx, hval, nh, y, r_meas[3 + j], Ph, GATE2)
                    if ok:
                        innov[kk, 3 + j] = y
                        svar[kk, 3 + j] = s
                        loglik -= 0.5 * (math.log(s) + y * y / s)
                        count += 1
            # rotor speeds, predicted tau [s] past the step along the motor dynamics
            if use[2] and math.isfinite(rpm[kk, 0]):
                _value(x, ip, nom, islog, th, dv, P_A)
                a_now = th[P_A]
                for i in range(n):
                    z = rpm[kk, i]
                    if not math.isfinite(z):
                        continue
                    h = x[i] + tau[kk] * a_now * (ss[i] - x[i])
                    hidx[0] = i
                    hval[0] = 1.0 - tau[kk] * a_now
                    y = z - h
                    s, ok = _scalar(x, P, hidx, hval, 1, y, r_meas[6], Ph, 0.0)
                    if ok:
                        if i == 0:
                            innov[kk, 6] = y
                            svar[kk, 6] = s
                            innov[kk, 7] = 0.0
                        innov[kk, 7] -= 0.5 * (math.log(s) + y * y / s)
                        loglik -= 0.5 * (math.log(s) + y * y / s)
                        count += 1
            # velocity (NED), at the log's own velocity samples
            if u_vel and math.isfinite(vel[kk, 0]):
                for j in range(3):
                    z = vel[kk, j]
                    if not math.isfinite(z):
                        continue
                    hidx[0] = n + 3 + j
                    hval[0] = 1.0
                    y = z - x[n + 3 + j]
                    s, ok = _scalar(x, P, hidx, hval, 1, y, r_meas[7 + j], Ph, GATE2)
                    if ok:
                        innov[kk, 8 + j] = y
                        svar[kk, 8 + j] = s
                        loglik -= 0.5 * (math.log(s) + y * y / s)
                        count += 1
            for j in range(N_PARAM):
                v = x[ip + j]
                if v < bounds[j, 0]:
                    x[ip + j] = bounds[j, 0]
                elif v > bounds[j, 1]:
                    x[ip + j] = bounds[j, 1]
            done += 1
            while c_next < ckpt.shape[0] and done >= ckpt[c_next]:
                for j in range(N_PARAM):
                    ck_x[c_next, j] = x[ip + j]
                    for jj in range(N_PARAM):
                        ck_p[c_next, j, jj] = P[ip + j, ip + jj]
                c_next += 1
    return loglik, count
