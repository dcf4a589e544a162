"""Compiled physics of the PTSR + leg plant and the fused control/physics loop.

One call of :func:`run_chunk` advances the closed loop by whole control ticks (1 kHz): sensor
readings → control law (both robot controllers, :func:`gse.control._law.control_law`) → the active
HDP's own law → two physics steps of semi-implicit Euler (0.5 ms), each with passive joints, the
foot–belt contact and the articulated-body algorithm (:mod:`gse.robot._dynamics`); the interface wrench
of the first step is recorded and read by the sensor at the next tick. Everything stays in
compiled code between calls, in arrays allocated once per call; Python only polls for
cancellation and progress between chunks.

Offsets into the plant parameter vector ``pp``, the auxiliary state ``ax`` and the record rows
are the constants below. All joints of the plant are RZ joints of one serial chain: robot joints
0–5, then (optionally) the HDP's frontal-plane (ab/adduction) compliance, the HDP hip joint and
(optionally) the free knee; the contact points (N_C ≤ NC_MAX along the sole's roll-over arc) sit on
the last body.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gse.robot._numba_cache import guard_numba_cache

guard_numba_cache()  # before the compiled functions below are first looked up in numba's cache

from gse.control._law import control_law  # noqa: E402
from gse.robot import _dynamics as _dyn  # noqa: E402

G = 9.81
NC_MAX = 16
# pp: plant description
PP_DT = 0; PP_SPEED = 1; PP_NV = 2; PP_ABD = 3; PP_HIP = 4; PP_KNEE = 5; PP_LAST = 6; PP_NC = 7
PP_CK = 8; PP_CALPHA = 9; PP_MU = 10; PP_KT = 11; PP_CT = 12
PP_HK = 13; PP_HREST = 14; PP_HBF = 15; PP_HBE = 16; PP_HEXT = 17; PP_HFLX = 18; PP_HKS = 19; PP_HBS = 20
PP_MLIM = 21; PP_ACTIVE = 22; PP_STM = 23; PP_THR = 24; PP_SWT = 25; PP_SWK = 26; PP_SWB = 27
PP_KB = 28; PP_KK = 29; PP_KKS = 30
PP_AK = 31; PP_AB = 32; PP_ASTOP = 33   # frontal compliance: stiffness, damping, stop angle
PP_MUK = 103    # kinetic friction coefficient (sliding)
PP_SWTRIG = 104 # active HDP: swing starts only once the hip is extended beyond this angle
PP_HCF = 105    # hip bearing Coulomb friction, N·m
PP_RB = 34      # 6 robot viscous friction
PP_RC = 40      # 6 robot Coulomb friction
PP_DT0 = 46     # disturbance start time
PP_DIST = 47    # 6 disturbance torques (test hook)
PP_RHOME = 53   # 9 home flange orientation (row-major)
PP_SENS_R = 62  # 9 sensor frame in joint-6 frame
PP_SENS_P = 71  # 3
PP_FL_R = 74    # 9 flange frame in joint-6 frame
PP_FL_P = 83    # 3
PP_PROX = 86    # 13 inertia data (m, com, I about com) of the leg part rigid with link 6 (HDP housing)
PP_NSD = 99     # 4 sensor noise SDs: encoder rad, velocity rad/s, force N, torque N·m
# the realistic rig's parts (gse.sim._assumptions.RIG_PARTS); all zero: the ideal rig
PP_DRIVE = 106  # 1: harmonic-drive compliance (motor states in ax)
PP_DK = 107     # 6 drive stiffness, N·m/rad
PP_DD = 113     # 6 drive damping, N·m·s/rad
PP_JM = 119     # 6 motor-side (reflected rotor) inertia, kg·m²
PP_LAT = 125    # measurement latency, control ticks (0..NBUF-1)
PP_QRES = 126   # encoder quantum at the joint, rad (0: none)
PP_FLT = 127    # sensor low-pass coefficient per physics step (0: none)
PP_BIAS = 128   # 6 sensor bias (sensor axes)
PP_DECK = 134   # 1: compliant deck; then PP_DECK_K, _C, _M
PP_DECK_K = 135; PP_DECK_C = 136; PP_DECK_M = 137
PP_BELT_M = 138 # belt inertia (kg at the surface; 0: ideal speed)
PP_BELT_TAU = 139  # belt speed loop time constant, s
PP_PAREA = 140  # contact patch area of one sole point, m² (peak pressure)
PP_LATH = 141   # 1: the new torque reaches the joints one physics step (half a period) after sampling
# knee/ankle legs (gse.prosthesis._knee): impedance set points of the two leg joints, written by the
# leg's controller between chunks (gse.sim._thigh); all zero keeps the hip leg's laws unchanged
PP_KREST = 142  # second leg joint's spring rest angle (plant coordinates)
PP_KLO = 143    # its lower end stop (default 0: the free knee's extension stop)
PP_KHI = 144    # its upper end stop (used when above PP_KLO)
PP_KLIM = 145   # torque limit of its spring–damper (motor) part, N·m (0: none)
PP_HLIM = 146   # torque limit of the first leg joint's spring–damper part, N·m (0: none)
PP_SIZE = 147
NBUF = 8        # delay line length (ticks)
# ax: auxiliary plant state
AX_ANCH = 0                     # 2 × NC_MAX friction anchors (x, y per contact point)
AX_INC = 2 * NC_MAX             # NC_MAX in-contact flags
AX_SLIDE = AX_INC + NC_MAX      # NC_MAX sliding flags (kinetic friction)
AX_STANCE = AX_SLIDE + NC_MAX   # prosthesis' own stance flag (active HDP)
AX_TST = AX_STANCE + 1          # time in stance
AX_GRF = AX_TST + 1             # 3
AX_COP = AX_GRF + 3             # 3
AX_HIPM = AX_COP + 3            # hip joint moment on the thigh (flexion +)
AX_MOT = AX_HIPM + 1            # held hip motor torque
AX_TAU = AX_MOT + 1             # 6 held robot motor torques
AX_WS = AX_TAU + 6              # 6 sensor reading (noise-free): wrench of the leg on the robot, sensor axes
AX_ABDM = AX_WS + 6             # frontal-compliance moment
AX_KNEEM = AX_ABDM + 1          # knee moment
AX_NCON = AX_KNEEM + 1          # number of contact points touching
AX_FOOTZ = AX_NCON + 1          # height of the lowest sole point above the belt surface
AX_STARTED = AX_FOOTZ + 1
AX_THM = AX_STARTED + 1         # 6 motor angles (drive compliance)
AX_OMM = AX_THM + 6             # 6 motor velocities
AX_TSPR = AX_OMM + 6            # 6 drive (spring + damper) torques on the links
AX_DECKZ = AX_TSPR + 6          # deck surface height (≤ 0 when pressed)
AX_DECKV = AX_DECKZ + 1
AX_BELTV = AX_DECKV + 1         # belt speed
AX_FILT = AX_BELTV + 1          # 6 low-passed sensor signal
AX_PMAX = AX_FILT + 6           # peak sole-point pressure this step, N/m²
AX_DBUF = AX_PMAX + 1           # NBUF × 18 delayed measurements (6 q, 6 v, 6 wrench)
AX_SIZE = AX_DBUF + NBUF * 18
# rec columns
R_T = 0; R_POS = 1; R_VEL = 4; R_ORI = 7; R_Q = 10; R_V = 16; R_HIP = 22; R_HIPV = 23; R_HIPM = 24
R_KNEE = 25; R_GRF = 26; R_COP = 29; R_WS = 32; R_TAU = 38; R_TAUD = 44; R_NN = 50; R_HDP = 56
R_MOT = 62; R_STANCE = 63; R_ABD = 64; R_ABDV = 65; R_ABDM = 66; R_KNEEV = 67; R_KNEEM = 68; R_NCON = 69
R_FOOTZ = 70; R_PMAX = 71; R_BELTV = 72; R_DECKZ = 73
N_REC = 74
N_NOISE = 18    # per tick: 6 encoder, 6 velocity, 3 force, 3 torque standard normals


@njit(cache=True, inline="always")
def _stop(pen, rate, k, b):
    """One-sided end-stop torque magnitude for penetration pen ≥ 0 and penetration rate."""
    if pen <= 0.0:
        return 0.0
    return max(0.0, k * pen + b * rate)


@njit(cache=True)
def plant_forces(t, pp, ax, CPTS, q, v, R, o, V, tau, fext):
    """Generalised forces on the plant at (q, v) given the frames and body velocities: held motor
    torques, robot friction, passive frontal/hip/knee torques, end stops; foot–belt contact forces
    as a world spatial force on the last body (fext). Updates contact state, GRF and COP in ax."""
    nv = int(pp[PP_NV]); ia = int(pp[PP_ABD]); ih = int(pp[PP_HIP]); ik = int(pp[PP_KNEE]); il = int(pp[PP_LAST])
    dt = pp[PP_DT]
    for i in range(nv):
        tau[i] = 0.0
        for r in range(6):
            fext[i, r] = 0.0
    dist = t >= pp[PP_DT0]
    drive = pp[PP_DRIVE] != 0.0
    for i in range(6):
        if drive:
            # harmonic drive: the link feels the spring and damper; motor torque and friction act on the motor
            ts = pp[PP_DK + i] * (ax[AX_THM + i] - q[i]) + pp[PP_DD + i] * (ax[AX_OMM + i] - v[i])
            ax[AX_TSPR + i] = ts
            tau[i] = ts
        else:
            tau[i] = ax[AX_TAU + i] - pp[PP_RB + i] * v[i] - pp[PP_RC + i] * np.tanh(v[i] / 0.01)
        if dist:
            tau[i] += pp[PP_DIST + i]
    # frontal-plane compliance of the HDP (ab/adduction), with stops
    if ia >= 0:
        a, ad = q[ia], v[ia]
        m = -pp[PP_AK] * a - pp[PP_AB] * ad
        m += _stop(-pp[PP_ASTOP] - a, -ad, pp[PP_HKS], pp[PP_HBS])
        m -= _stop(a - pp[PP_ASTOP], ad, pp[PP_HKS], pp[PP_HBS])
        tau[ia] = m
        ax[AX_ABDM] = m
    # HDP hip joint
    th, thd = q[ih], v[ih]
    b = pp[PP_HBF] if thd > 0 else pp[PP_HBE]
    th_m = -pp[PP_HK] * (th - pp[PP_HREST]) - b * thd
    if pp[PP_HLIM] > 0.0:
        th_m = min(pp[PP_HLIM], max(-pp[PP_HLIM], th_m))
    th_m -= pp[PP_HCF] * np.tanh(thd / 0.01)
    th_m += _stop(pp[PP_HEXT] - th, -thd, pp[PP_HKS], pp[PP_HBS])
    th_m -= _stop(th - pp[PP_HFLX], thd, pp[PP_HKS], pp[PP_HBS])
    th_m += ax[AX_MOT]
    tau[ih] = th_m
    ax[AX_HIPM] = th_m
    if ik >= 0:
        kq, kv = q[ik], v[ik]
        km = -pp[PP_KB] * kv - pp[PP_KK] * (kq - pp[PP_KREST])
        if pp[PP_KLIM] > 0.0:
            km = min(pp[PP_KLIM], max(-pp[PP_KLIM], km))
        km += _stop(pp[PP_KLO] - kq, -kv, pp[PP_KKS], 10.0)
        if pp[PP_KHI] > pp[PP_KLO]:
            km -= _stop(kq - pp[PP_KHI], kv, pp[PP_KKS], 10.0)
        tau[ik] = km
        ax[AX_KNEEM] = km
    # foot–belt contact (Hunt–Crossley normal force, stick–slip bristle friction, belt at −speed in x)
    w0, w1, w2 = V[il, 3], V[il, 4], V[il, 5]
    fx = 0.0; fy = 0.0; fz = 0.0; cx = 0.0; cy = 0.0
    nc = int(pp[PP_NC])
    kt = pp[PP_KT]
    ncon = 0
    low = np.inf
    deck = pp[PP_DECK] != 0.0
    zs = ax[AX_DECKZ] if deck else 0.0     # belt surface height
    vs = ax[AX_DECKV] if deck else 0.0
    speed = ax[AX_BELTV] if pp[PP_BELT_M] > 0.0 else pp[PP_SPEED]
    pmax = 0.0
    for c in range(nc):
        p0 = o[il, 0] + R[il, 0, 0] * CPTS[c, 0] + R[il, 0, 1] * CPTS[c, 1] + R[il, 0, 2] * CPTS[c, 2]
        p1 = o[il, 1] + R[il, 1, 0] * CPTS[c, 0] + R[il, 1, 1] * CPTS[c, 1] + R[il, 1, 2] * CPTS[c, 2]
        p2 = o[il, 2] + R[il, 2, 0] * CPTS[c, 0] + R[il, 2, 1] * CPTS[c, 1] + R[il, 2, 2] * CPTS[c, 2]
        dep = zs - p2
        if p2 < low:
            low = p2
        if dep <= 0.0:
            ax[AX_INC + c] = 0.0
            ax[AX_SLIDE + c] = 0.0
            continue
        # velocity of the body point at p: v_O + ω × p
        vx = V[il, 0] + w1 * p2 - w2 * p1
        vy = V[il, 1] + w2 * p0 - w0 * p2
        vz = V[il, 2] + w0 * p1 - w1 * p0
        fn = pp[PP_CK] * CPTS[c, 3] * dep ** 1.5 * (1.0 + 1.5 * pp[PP_CALPHA] * (vs - vz))
        if fn < 0.0:
            fn = 0.0
        if fn > pmax:
            pmax = fn
        ncon += 1
        if ax[AX_INC + c] == 0.0:
            ax[AX_ANCH + 2 * c] = p0
            ax[AX_ANCH + 2 * c + 1] = p1
            ax[AX_INC + c] = 1.0
        sx = p0 - ax[AX_ANCH + 2 * c]
        sy = p1 - ax[AX_ANCH + 2 * c + 1]
        ux = vx + speed
        # static friction until the bristle breaks away, kinetic while it slides; it sticks again
        # when the sole point moves with the belt (slip speed < 2 cm/s)
        if ax[AX_SLIDE + c] != 0.0 and ux * ux + vy * vy < 4e-4:
            ax[AX_SLIDE + c] = 0.0
        cap = (pp[PP_MUK] if ax[AX_SLIDE + c] != 0.0 else pp[PP_MU]) * fn
        el = kt * np.sqrt(sx * sx + sy * sy)
        if el > cap:
            if ax[AX_SLIDE + c] == 0.0:
                ax[AX_SLIDE + c] = 1.0
                cap = pp[PP_MUK] * fn
            sc = cap / el
            sx *= sc; sy *= sc
            ax[AX_ANCH + 2 * c] = p0 - sx
            ax[AX_ANCH + 2 * c + 1] = p1 - sy
        ftx = -kt * sx - pp[PP_CT] * ux
        fty = -kt * sy - pp[PP_CT] * vy
        ft = np.sqrt(ftx * ftx + fty * fty)
        if ft > cap and ft > 0.0:
            ftx *= cap / ft; fty *= cap / ft
        # the anchor rides on the belt
        ax[AX_ANCH + 2 * c] -= speed * dt
        fext[il, 0] += ftx; fext[il, 1] += fty; fext[il, 2] += fn
        fext[il, 3] += p1 * fn - p2 * fty
        fext[il, 4] += p2 * ftx - p0 * fn
        fext[il, 5] += p0 * fty - p1 * ftx
        fx += ftx; fy += fty; fz += fn
        cx += p0 * fn; cy += p1 * fn
    ax[AX_NCON] = ncon
    ax[AX_FOOTZ] = low - zs
    ax[AX_PMAX] = pmax / pp[PP_PAREA] if pp[PP_PAREA] > 0.0 else 0.0
    ax[AX_GRF] = fx; ax[AX_GRF + 1] = fy; ax[AX_GRF + 2] = fz
    if fz > 1e-6:
        ax[AX_COP] = cx / fz; ax[AX_COP + 1] = cy / fz
    else:
        ax[AX_COP] = np.nan; ax[AX_COP + 1] = np.nan
    ax[AX_COP + 2] = 0.0


@njit(cache=True)
def interface_wrench(pp, R, o, IW, V, A, fext, out_sensor, out_world):
    """Wrench the leg — everything beyond the sensor — exerts on the robot, by Newton–Euler on the
    leg bodies (the HDP housing rigid with link 6, then every joint body past joint 6) and the
    contact forces. out_world: (F, M about the sensor origin) in world axes; out_sensor: the same in
    the sensor frame. Needs the velocities V and gravity-offset accelerations A of :func:`_dyn.aba`."""
    nv = int(pp[PP_NV])
    W = np.zeros(6)
    tmp = np.empty(6)
    for i in range(6, nv):
        _dyn.inertia_times(IW, i, A[i], tmp)
        for r in range(6):
            W[r] += fext[i, r] - tmp[r]
        _dyn.inertia_times(IW, i, V[i], tmp)
        _dyn._fcross_add(V[i], tmp, -1.0, W)
    # the housing part on link 6: its own inertia data in world axes
    px = np.empty((1, 13))
    m = pp[PP_PROX]
    px[0, 0] = m
    for r in range(3):
        px[0, 1 + r] = o[5, r] + R[5, r, 0] * pp[PP_PROX + 1] + R[5, r, 1] * pp[PP_PROX + 2] + R[5, r, 2] * pp[PP_PROX + 3]
    for r in range(3):
        for s in range(3):
            acc = 0.0
            for a in range(3):
                for b in range(3):
                    acc += R[5, r, a] * pp[PP_PROX + 4 + 3 * a + b] * R[5, s, b]
            px[0, 4 + 3 * r + s] = acc
    _dyn.inertia_times(px, 0, A[5], tmp)
    for r in range(6):
        W[r] -= tmp[r]
    _dyn.inertia_times(px, 0, V[5], tmp)
    _dyn._fcross_add(V[5], tmp, -1.0, W)
    # at the sensor origin, then in the sensor frame
    ps = np.empty(3)
    for r in range(3):
        ps[r] = o[5, r] + R[5, r, 0] * pp[PP_SENS_P] + R[5, r, 1] * pp[PP_SENS_P + 1] + R[5, r, 2] * pp[PP_SENS_P + 2]
    F0, F1, F2 = W[0], W[1], W[2]
    M0 = W[3] - (ps[1] * F2 - ps[2] * F1)
    M1 = W[4] - (ps[2] * F0 - ps[0] * F2)
    M2 = W[5] - (ps[0] * F1 - ps[1] * F0)
    out_world[0] = F0; out_world[1] = F1; out_world[2] = F2
    out_world[3] = M0; out_world[4] = M1; out_world[5] = M2
    for s in range(3):
        # column s of R_s = R6 · SENS_R
        c0 = R[5, 0, 0] * pp[PP_SENS_R + s] + R[5, 0, 1] * pp[PP_SENS_R + 3 + s] + R[5, 0, 2] * pp[PP_SENS_R + 6 + s]
        c1 = R[5, 1, 0] * pp[PP_SENS_R + s] + R[5, 1, 1] * pp[PP_SENS_R + 3 + s] + R[5, 1, 2] * pp[PP_SENS_R + 6 + s]
        c2 = R[5, 2, 0] * pp[PP_SENS_R + s] + R[5, 2, 1] * pp[PP_SENS_R + 3 + s] + R[5, 2, 2] * pp[PP_SENS_R + 6 + s]
        out_sensor[s] = c0 * F0 + c1 * F1 + c2 * F2
        out_sensor[3 + s] = c0 * M0 + c1 * M1 + c2 * M2


@njit(cache=True, inline="always")
def _rot_angles(Rm):
    """(list, tilt, rotation) of R = Rz(rotation)·Ry(tilt)·Rx(list)."""
    tilt = -np.arcsin(min(1.0, max(-1.0, Rm[2, 0])))
    lst = np.arctan2(Rm[2, 1], Rm[2, 2])
    rot = np.arctan2(Rm[1, 0], Rm[0, 0])
    return lst, tilt, rot


@njit(cache=True)
def _record(k, t, x, pp, ax, R, o, V, cs, tau_r, ws_s, rec):
    nv = int(pp[PP_NV]); ia = int(pp[PP_ABD]); ih = int(pp[PP_HIP]); ik = int(pp[PP_KNEE])
    rec[k, R_T] = t
    Rf = np.empty((3, 3))
    for r in range(3):
        pf = o[5, r] + R[5, r, 0] * pp[PP_FL_P] + R[5, r, 1] * pp[PP_FL_P + 1] + R[5, r, 2] * pp[PP_FL_P + 2]
        rec[k, R_POS + r] = pf
        for s in range(3):
            Rf[r, s] = R[5, r, 0] * pp[PP_FL_R + s] + R[5, r, 1] * pp[PP_FL_R + 3 + s] + R[5, r, 2] * pp[PP_FL_R + 6 + s]
    p0, p1, p2 = rec[k, R_POS], rec[k, R_POS + 1], rec[k, R_POS + 2]
    w0, w1, w2 = V[5, 3], V[5, 4], V[5, 5]
    rec[k, R_VEL] = V[5, 0] + w1 * p2 - w2 * p1
    rec[k, R_VEL + 1] = V[5, 1] + w2 * p0 - w0 * p2
    rec[k, R_VEL + 2] = V[5, 2] + w0 * p1 - w1 * p0
    Rd = np.empty((3, 3))
    for r in range(3):
        for s in range(3):
            Rd[r, s] = Rf[r, 0] * pp[PP_RHOME + 3 * s] + Rf[r, 1] * pp[PP_RHOME + 3 * s + 1] + Rf[r, 2] * pp[PP_RHOME + 3 * s + 2]
    a0, a1, a2 = _rot_angles(Rd)
    rec[k, R_ORI] = a0; rec[k, R_ORI + 1] = a1; rec[k, R_ORI + 2] = a2
    for i in range(6):
        rec[k, R_Q + i] = x[i]
        rec[k, R_V + i] = x[nv + i]
        rec[k, R_TAU + i] = tau_r[i]
        rec[k, R_TAUD + i] = cs[24 + i]
        rec[k, R_NN + i] = cs[30 + i]
        rec[k, R_HDP + i] = cs[36 + i]
        rec[k, R_WS + i] = ws_s[i]
    rec[k, R_HIP] = x[ih]; rec[k, R_HIPV] = x[nv + ih]; rec[k, R_HIPM] = ax[AX_HIPM]
    rec[k, R_KNEE] = x[ik] if ik >= 0 else 0.0
    rec[k, R_KNEEV] = x[nv + ik] if ik >= 0 else 0.0
    rec[k, R_KNEEM] = ax[AX_KNEEM] if ik >= 0 else 0.0
    rec[k, R_ABD] = x[ia] if ia >= 0 else 0.0
    rec[k, R_ABDV] = x[nv + ia] if ia >= 0 else 0.0
    rec[k, R_ABDM] = ax[AX_ABDM] if ia >= 0 else 0.0
    for r in range(3):
        rec[k, R_GRF + r] = ax[AX_GRF + r]
        rec[k, R_COP + r] = ax[AX_COP + r]
    rec[k, R_MOT] = ax[AX_MOT]; rec[k, R_STANCE] = ax[AX_STANCE]; rec[k, R_NCON] = ax[AX_NCON]
    rec[k, R_FOOTZ] = ax[AX_FOOTZ]
    rec[k, R_PMAX] = ax[AX_PMAX]
    rec[k, R_BELTV] = ax[AX_BELTV] if pp[PP_BELT_M] > 0.0 else pp[PP_SPEED]
    rec[k, R_DECKZ] = ax[AX_DECKZ]


@njit(cache=True)
def _hdp_motor(pp, ax, q, v):
    """The active HDP's own law: extension moment in stance (its load sensor), PD toward a
    flexion target in swing; held over the tick. Stance begins on load; swing once the joint is
    unloaded and extended beyond the trigger angle (a brief unloading at mid-stance is not a swing)."""
    ih = int(pp[PP_HIP])
    load = ax[AX_GRF + 2]
    if ax[AX_STANCE] == 0.0 and load > pp[PP_THR]:
        ax[AX_STANCE] = 1.0; ax[AX_TST] = 0.0
    elif ax[AX_STANCE] != 0.0 and load < 0.5 * pp[PP_THR] and q[ih] < pp[PP_SWTRIG]:
        ax[AX_STANCE] = 0.0
    if ax[AX_STANCE] != 0.0:
        ax[AX_TST] += 2.0 * pp[PP_DT]
        m = -pp[PP_STM] * min(1.0, ax[AX_TST] / 0.06)
    else:
        m = pp[PP_SWK] * (pp[PP_SWT] - q[ih]) - pp[PP_SWB] * v[ih]
    lim = pp[PP_MLIM]
    ax[AX_MOT] = min(lim, max(-lim, m))


@njit(cache=True)
def run_chunk(k0, k1, x, ax, JR, JP, INER, ARM, JRn, JPn, INERn, ARMn, pp, CPTS, ref, cp, cs, kappa,
              centres, zscale, noise, lws, rec):
    """Advance the closed loop over control ticks k0 ≤ k < k1 (noise: (k1 − k0, N_NOISE) standard
    normals for those ticks). x = (q, v) of the plant is updated in place; rows k0…k1−1 of rec
    are written. Returns the first tick whose state was not finite, or −1."""
    nv = int(pp[PP_NV]); dt = pp[PP_DT]
    q = x[:nv]; v = x[nv:]
    R = np.empty((nv, 3, 3)); o = np.empty((nv, 3)); S = np.empty((nv, 6)); IW = np.empty((nv, 13))
    V = np.empty((nv, 6)); A = np.empty((nv, 6)); IA = np.empty((nv, 6, 6)); PA = np.empty((nv, 6))
    U = np.empty((nv, 6)); D = np.empty(nv); UU = np.empty(nv); C = np.empty((nv, 6))
    tau = np.empty(nv); fext = np.empty((nv, 6)); qdd = np.empty(nv)
    qm = np.empty(6); vm = np.empty(6); wm = np.empty(6); tau_r = np.empty(6)
    ws_s = np.empty(6); ws_w = np.empty(6)
    sd_q, sd_v, sd_f, sd_t = pp[PP_NSD], pp[PP_NSD + 1], pp[PP_NSD + 2], pp[PP_NSD + 3]
    drive = pp[PP_DRIVE] != 0.0
    qres = pp[PP_QRES]; filt = pp[PP_FLT]; lat = int(pp[PP_LAT]); lath = pp[PP_LATH] != 0.0
    tau_new = np.zeros(6)
    dtc = 2.0 * dt
    for k in range(k0, k1):
        t = k * dtc
        j = k - k0
        if ax[AX_STARTED] == 0.0:
            # the sensor's first reading: the leg at rest in the initial pose
            for i in range(6):
                ax[AX_TAU + i] = 0.0
                ax[AX_THM + i] = q[i]
                ax[AX_OMM + i] = v[i]
            ax[AX_DECKZ] = 0.0; ax[AX_DECKV] = 0.0
            ax[AX_BELTV] = pp[PP_SPEED]
            _dyn.aba_kinematics(JR, JP, INER, q, v, R, o, S, IW, V, C)
            plant_forces(t, pp, ax, CPTS, q, v, R, o, V, tau, fext)
            _dyn.aba_dynamics(ARM, tau, fext, qdd, S, IW, V, C, A, IA, PA, U, D, UU)
            for i in range(nv):
                qdd[i] = 0.0
            for i in range(nv):
                for r in range(6):
                    A[i, r] = G if r == 2 else 0.0
                    V[i, r] = 0.0
            interface_wrench(pp, R, o, IW, V, A, fext, ws_s, ws_w)
            for r in range(6):
                ax[AX_WS + r] = ws_s[r]
                ax[AX_FILT + r] = ws_s[r] + pp[PP_BIAS + r]
            ax[AX_STARTED] = 1.0
            fill = True
        else:
            fill = False
        # measurements (encoders, differentiated velocity, M3713B reading of the last physics step)
        if not drive and qres == 0.0:
            for i in range(6):
                qm[i] = q[i] + sd_q * noise[j, i]
                vm[i] = v[i] + sd_v * noise[j, 6 + i]
        else:
            # with drive compliance: motor-side encoders (the drive's deflection is not seen); quantised
            for i in range(6):
                th = ax[AX_THM + i] if drive else q[i]
                if qres > 0.0:
                    th = np.floor(th / qres + 0.5) * qres
                qm[i] = th + sd_q * noise[j, i]
                vm[i] = (ax[AX_OMM + i] if drive else v[i]) + sd_v * noise[j, 6 + i]
        if filt > 0.0:
            for r in range(3):
                wm[r] = ax[AX_FILT + r] + sd_f * noise[j, 12 + r]
                wm[3 + r] = ax[AX_FILT + 3 + r] + sd_t * noise[j, 15 + r]
        else:
            for r in range(3):
                wm[r] = ax[AX_WS + r] + sd_f * noise[j, 12 + r]
                wm[3 + r] = ax[AX_WS + 3 + r] + sd_t * noise[j, 15 + r]
        if lat > 0:
            # delay line: the law sees the measurement of `lat` ticks ago
            for b in range(NBUF if fill else 1):
                slot = AX_DBUF + 18 * ((k + b) % NBUF if fill else k % NBUF)
                for i in range(6):
                    ax[slot + i] = qm[i]; ax[slot + 6 + i] = vm[i]; ax[slot + 12 + i] = wm[i]
            slot = AX_DBUF + 18 * ((k - lat) % NBUF)
            for i in range(6):
                qm[i] = ax[slot + i]; vm[i] = ax[slot + 6 + i]; wm[i] = ax[slot + 12 + i]
        control_law(cp, cs, kappa, centres, zscale, qm, vm, ref[k, 0:6], ref[k, 6:12], ref[k, 12:18],
                    JRn, JPn, INERn, ARMn, lws, wm, tau_r)
        if lath:
            for i in range(6):
                tau_new[i] = tau_r[i]   # applied from the second physics step of the period
        else:
            for i in range(6):
                ax[AX_TAU + i] = tau_r[i]
        if pp[PP_ACTIVE] != 0.0:
            _hdp_motor(pp, ax, q, v)
        for sub in range(2):
            if lath and sub == 1:
                for i in range(6):
                    ax[AX_TAU + i] = tau_new[i]
            _dyn.aba_kinematics(JR, JP, INER, q, v, R, o, S, IW, V, C)
            plant_forces(t + sub * dt, pp, ax, CPTS, q, v, R, o, V, tau, fext)
            _dyn.aba_dynamics(ARM, tau, fext, qdd, S, IW, V, C, A, IA, PA, U, D, UU)
            if sub == 0:
                interface_wrench(pp, R, o, IW, V, A, fext, ws_s, ws_w)
                for r in range(6):
                    ax[AX_WS + r] = ws_s[r]
                if filt > 0.0:
                    for r in range(6):
                        ax[AX_FILT + r] += filt * (ws_s[r] + pp[PP_BIAS + r] - ax[AX_FILT + r])
                _record(k, t, x, pp, ax, R, o, V, cs, tau_r, ws_s, rec)
            for i in range(nv):
                v[i] += dt * qdd[i]
                q[i] += dt * v[i]
            if drive:
                for i in range(6):
                    om = ax[AX_OMM + i]
                    fr = pp[PP_RB + i] * om + pp[PP_RC + i] * np.tanh(om / 0.01)
                    om += dt * (ax[AX_TAU + i] - ax[AX_TSPR + i] - fr) / pp[PP_JM + i]
                    ax[AX_OMM + i] = om
                    ax[AX_THM + i] += dt * om
            if pp[PP_DECK] != 0.0:
                acc = (-pp[PP_DECK_K] * ax[AX_DECKZ] - pp[PP_DECK_C] * ax[AX_DECKV] - ax[AX_GRF + 2]) / pp[PP_DECK_M]
                ax[AX_DECKV] += dt * acc
                ax[AX_DECKZ] += dt * ax[AX_DECKV]
            if pp[PP_BELT_M] > 0.0:
                ax[AX_BELTV] += dt * (ax[AX_GRF] / pp[PP_BELT_M] + (pp[PP_SPEED] - ax[AX_BELTV]) / pp[PP_BELT_TAU])
        if not np.isfinite(x[0]) or not np.isfinite(x[nv - 1]):
            return k
    return -1
