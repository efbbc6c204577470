"""Several 1 kHz physics steps of a `sitl.vehicle.Vehicle` in one call (the lockstep hot path).

`run_steps(v, n, dt)` is bit-identical to calling `v.step()` n times: the same floating-point
operations in the same order (including RK4 of `sitl.dynamics.RigidBody.step`), only with the
vehicle's state held in locals between steps instead of being stored and re-read from attributes
and lists each step. It is used between the events of `SimVehicle.advance` (autopilot tick,
stream sends), when nothing outside the vehicle can change its state. Any change to
`Vehicle.step`, `Vehicle._apply` or `RigidBody.step` must be made here too:
tests/sitl/test_vehicle_speed_identity.py checks the two on random states.

Frames and units as in sitl.vehicle: NED world, FRD body, SI, quaternions (w, x, y, z).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from offboard.frames import quat_mul, quat_normalize

if TYPE_CHECKING:
    from sitl.vehicle import Vehicle

_INF = math.inf


def run_steps(v: "Vehicle", n: int, dt: float) -> None:
    """Advance n physics steps of dt (s); identical to n calls of v.step() (which uses dt)."""
    while n > 0:
        if v.motors_on and not v.on_ground:
            n -= _airborne(v, n, dt)
        elif not v.motors_on and v.on_ground and not v._delay_q and v._weight_n >= 0.0 \
                and not any(v.body.x[3:6]) and not any(v.body.x[10:13]):
            n -= _resting_off(v, n, dt)
        else:
            v.step()
            n -= 1


def _resting_off(v: "Vehicle", n: int, dt: float) -> int:
    """Disarmed, at rest on the ground, nothing queued: step() only zeroes the motors and
    advances the clocks (by repeated addition, as step() does). Returns n."""
    body = v.body
    acc = v._acc
    acc[0] = acc[1] = acc[2] = 0.0
    v.thrust_state = 0.0
    v.thrust_n = 0.0
    x = body.x
    prev = v._prev_rate
    prev[0], prev[1], prev[2] = x[10], x[11], x[12]
    v._sf_in = None
    bt, vt = body.t_s, v.t_s
    for _ in range(n):
        bt += dt
        vt += dt
    body.t_s, v.t_s = bt, vt
    return n


def _airborne(v: "Vehicle", n: int, dt: float) -> int:
    """Up to n steps with the motors on and off the ground; stops after a step that touches
    down. Returns the number of steps taken (>= 1)."""
    body = v.body
    pn, pe, pd, vn, ve, vd, w, qx, qy, qz, p_, q_, r_ = body.x
    bt, vt = body.t_s, v.t_s
    dq = v._delay_q
    qdue = dq[0][0] if dq else _INF
    # constants of the flight (nothing changes them between two events of the advance loop)
    s0, s1, s2 = v._slew
    g0, g1, g2 = v._alpha_in
    kp0, kp1, kp2 = v._kp
    ki0, ki1, ki2 = v._ki
    kd0, kd1, kd2 = v._kd
    ka0, ka1, ka2 = v._katt
    a0, a1, a2 = v._amax
    am0, am1, am2 = v._alpha_m
    m0, m1, m2 = 0.3 * a0, 0.3 * a1, 0.3 * a2
    # negated limits hoisted (negation is exact: the same values step() computes each time)
    ns0, ns1, ns2 = -s0, -s1, -s2
    nm0, nm1, nm2 = -m0, -m1, -m2
    na0, na1, na2 = -a0, -a1, -a2
    ix, iy, iz = v._inertia
    alpha_t = v._alpha_t
    scale = v._thrust_scale_n
    p = v.p
    expo = p.thrust_exponent
    lim = p.max_tilt_error_rad
    lim2 = lim * lim
    nc = -p.drag_n_per_m_s         # step() computes -c * (..) as (-c) * (..)
    wn0, wn1, wn2 = v.wind_ned_m_s
    gu0, gu1, gu2 = v._gust
    ground = v.ground_d_m
    bm = body._m
    bix, biy, biz, g = body._ix, body._iy, body._iz, body._g
    h = 0.5 * dt
    s6 = dt / 6.0
    sqrt = math.sqrt
    # inner-loop state
    f0, f1, f2 = v.rate_ff
    sp0, sp1, sp2 = v.rate_sp
    thr_sp = v.thrust_sp
    att = v.attitude_mode
    integ_t = v.integrate_target
    tw, tx, ty, tz = v.q_target
    i0, i1, i2 = v._integ
    pr0, pr1, pr2 = v._prev_rate
    c0_, c1_, c2_ = v._acc
    ts = v.thrust_state
    thrust_n = v.thrust_n
    fxn = fxe = fxd = 0.0
    k_done = 0
    touched = False
    for k_done in range(1, n + 1):
        if qdue <= vt + 1e-9:
            # a delayed setpoint is due: hand the state back, apply it as step() would
            if att and integ_t:
                v.q_target = (tw, tx, ty, tz)
            body.x = [pn, pe, pd, vn, ve, vd, w, qx, qy, qz, p_, q_, r_]
            while dq and dq[0][0] <= vt + 1e-9:
                v._apply(dq.pop(0)[1])
            qdue = dq[0][0] if dq else _INF
            sp0, sp1, sp2 = v.rate_sp
            thr_sp = v.thrust_sp
            att = v.attitude_mode
            integ_t = v.integrate_target
            tw, tx, ty, tz = v.q_target
        # input shaping (Vehicle.step)
        d = (sp0 - f0) * g0
        f0 += d if ns0 <= d <= s0 else (s0 if d > 0 else ns0)
        d = (sp1 - f1) * g1
        f1 += d if ns1 <= d <= s1 else (s1 if d > 0 else ns1)
        d = (sp2 - f2) * g2
        f2 += d if ns2 <= d <= s2 else (s2 if d > 0 else ns2)
        if att:
            if integ_t:
                a, b, cc = f0 * 0.5 * dt, f1 * 0.5 * dt, f2 * 0.5 * dt
                yw = tw - tx * a - ty * b - tz * cc
                yx = tx + tw * a + ty * cc - tz * b
                yy = ty + tw * b + tz * a - tx * cc
                yz = tz + tw * cc + tx * b - ty * a
                nn = 1.0 / sqrt(yw * yw + yx * yx + yy * yy + yz * yz)
                tw = yw * nn
                tx = yx * nn
                ty = yy * nn
                tz = yz * nn
            ew = w * tw + qx * tx + qy * ty + qz * tz
            ex = w * tx - qx * tw - qy * tz + qz * ty
            ey = w * ty + qx * tz - qy * tw - qz * tx
            ez = w * tz - qx * ty + qy * tx - qz * tw
            k = 2.0 if ew >= 0.0 else -2.0
            ex, ey, ez = k * ex, k * ey, k * ez
            en2 = ex * ex + ey * ey + ez * ez
            if en2 > lim2 and integ_t:
                k = lim / sqrt(en2)
                ex, ey, ez = ex * k, ey * k, ez * k
                tw, tx, ty, tz = quat_mul((w, qx, qy, qz), quat_normalize((1.0, ex * 0.5, ey * 0.5, ez * 0.5)))
            u0, u1, u2 = f0 + ka0 * ex, f1 + ka1 * ey, f2 + ka2 * ez
        else:
            u0, u1, u2 = f0, f1, f2
        e0, e1, e2 = u0 - p_, u1 - q_, u2 - r_
        # airborne: the integrators always run
        i0 = i0 + ki0 * e0 * dt
        i1 = i1 + ki1 * e1 * dt
        i2 = i2 + ki2 * e2 * dt
        i0 = m0 if i0 > m0 else (nm0 if i0 < nm0 else i0)
        i1 = m1 if i1 > m1 else (nm1 if i1 < nm1 else i1)
        i2 = m2 if i2 > m2 else (nm2 if i2 < nm2 else i2)
        u0 = kp0 * e0 + i0 - kd0 * (p_ - pr0) / dt
        u1 = kp1 * e1 + i1 - kd1 * (q_ - pr1) / dt
        u2 = kp2 * e2 + i2 - kd2 * (r_ - pr2) / dt
        u0 = a0 if u0 > a0 else (na0 if u0 < na0 else u0)
        u1 = a1 if u1 > a1 else (na1 if u1 < na1 else u1)
        u2 = a2 if u2 > a2 else (na2 if u2 < na2 else u2)
        c0_ += am0 * (u0 - c0_)
        c1_ += am1 * (u1 - c1_)
        c2_ += am2 * (u2 - c2_)
        thr = 0.0 if thr_sp < 0.0 else (1.0 if thr_sp > 1.0 else thr_sp)
        ts = ts + alpha_t * (thr - ts)
        thrust_n = scale * ts ** expo if ts > 0.0 else 0.0
        pr0, pr1, pr2 = p_, q_, r_
        fxn = nc * (vn - wn0 - gu0)
        fxe = nc * (ve - wn1 - gu1)
        fxd = nc * (vd - wn2 - gu2)
        # RigidBody.step(dt, thrust_n, (acc * inertia), f_ext)
        trx, try_, trz = c0_ * ix, c1_ * iy, c2_ * iz
        fn, fe, fd = fxn / bm, fxe / bm, fxd / bm
        um = thrust_n / bm
        # hoisted: -um * 2.0 * (..) parses as ((-um) * 2.0) * (..), the same rounding
        num = -um
        num2 = num * 2.0
        an1 = num2 * (qx * qz + w * qy) + fn
        ae1 = num2 * (qy * qz - w * qx) + fe
        ad1 = num * (1.0 - 2.0 * (qx * qx + qy * qy)) + g + fd
        dw1 = 0.5 * (-qx * p_ - qy * q_ - qz * r_)
        dx1 = 0.5 * (w * p_ + qy * r_ - qz * q_)
        dy1 = 0.5 * (w * q_ + qz * p_ - qx * r_)
        dz1 = 0.5 * (w * r_ + qx * q_ - qy * p_)
        dp1 = (trx - (q_ * biz * r_ - r_ * biy * q_)) / bix
        dq1 = (try_ - (r_ * bix * p_ - p_ * biz * r_)) / biy
        dr1 = (trz - (p_ * biy * q_ - q_ * bix * p_)) / biz
        w2 = w + h * dw1
        x2 = qx + h * dx1
        y2 = qy + h * dy1
        z2 = qz + h * dz1
        p2, q2, r2 = p_ + h * dp1, q_ + h * dq1, r_ + h * dr1
        vn2, ve2, vd2 = vn + h * an1, ve + h * ae1, vd + h * ad1
        an2 = num2 * (x2 * z2 + w2 * y2) + fn
        ae2 = num2 * (y2 * z2 - w2 * x2) + fe
        ad2 = num * (1.0 - 2.0 * (x2 * x2 + y2 * y2)) + g + fd
        dw2 = 0.5 * (-x2 * p2 - y2 * q2 - z2 * r2)
        dx2 = 0.5 * (w2 * p2 + y2 * r2 - z2 * q2)
        dy2 = 0.5 * (w2 * q2 + z2 * p2 - x2 * r2)
        dz2 = 0.5 * (w2 * r2 + x2 * q2 - y2 * p2)
        dp2 = (trx - (q2 * biz * r2 - r2 * biy * q2)) / bix
        dq2 = (try_ - (r2 * bix * p2 - p2 * biz * r2)) / biy
        dr2 = (trz - (p2 * biy * q2 - q2 * bix * p2)) / biz
        w3 = w + h * dw2
        x3 = qx + h * dx2
        y3 = qy + h * dy2
        z3 = qz + h * dz2
        p3, q3, r3 = p_ + h * dp2, q_ + h * dq2, r_ + h * dr2
        vn3, ve3, vd3 = vn + h * an2, ve + h * ae2, vd + h * ad2
        an3 = num2 * (x3 * z3 + w3 * y3) + fn
        ae3 = num2 * (y3 * z3 - w3 * x3) + fe
        ad3 = num * (1.0 - 2.0 * (x3 * x3 + y3 * y3)) + g + fd
        dw3 = 0.5 * (-x3 * p3 - y3 * q3 - z3 * r3)
        dx3 = 0.5 * (w3 * p3 + y3 * r3 - z3 * q3)
        dy3 = 0.5 * (w3 * q3 + z3 * p3 - x3 * r3)
        dz3 = 0.5 * (w3 * r3 + x3 * q3 - y3 * p3)
        dp3 = (trx - (q3 * biz * r3 - r3 * biy * q3)) / bix
        dq3 = (try_ - (r3 * bix * p3 - p3 * biz * r3)) / biy
        dr3 = (trz - (p3 * biy * q3 - q3 * bix * p3)) / biz
        w4 = w + dt * dw3
        x4 = qx + dt * dx3
        y4 = qy + dt * dy3
        z4 = qz + dt * dz3
        p4, q4, r4 = p_ + dt * dp3, q_ + dt * dq3, r_ + dt * dr3
        vn4, ve4, vd4 = vn + dt * an3, ve + dt * ae3, vd + dt * ad3
        an4 = num2 * (x4 * z4 + w4 * y4) + fn
        ae4 = num2 * (y4 * z4 - w4 * x4) + fe
        ad4 = num * (1.0 - 2.0 * (x4 * x4 + y4 * y4)) + g + fd
        dw4 = 0.5 * (-x4 * p4 - y4 * q4 - z4 * r4)
        dx4 = 0.5 * (w4 * p4 + y4 * r4 - z4 * q4)
        dy4 = 0.5 * (w4 * q4 + z4 * p4 - x4 * r4)
        dz4 = 0.5 * (w4 * r4 + x4 * q4 - y4 * p4)
        dp4 = (trx - (q4 * biz * r4 - r4 * biy * q4)) / bix
        dq4 = (try_ - (r4 * bix * p4 - p4 * biz * r4)) / biy
        dr4 = (trz - (p4 * biy * q4 - q4 * bix * p4)) / biz
        nw = w + s6 * (dw1 + 2.0 * (dw2 + dw3) + dw4)
        nqx = qx + s6 * (dx1 + 2.0 * (dx2 + dx3) + dx4)
        nqy = qy + s6 * (dy1 + 2.0 * (dy2 + dy3) + dy4)
        nqz = qz + s6 * (dz1 + 2.0 * (dz2 + dz3) + dz4)
        nq = sqrt(nw * nw + nqx * nqx + nqy * nqy + nqz * nqz)
        pn = pn + s6 * (vn + 2.0 * (vn2 + vn3) + vn4)
        pe = pe + s6 * (ve + 2.0 * (ve2 + ve3) + ve4)
        pd = pd + s6 * (vd + 2.0 * (vd2 + vd3) + vd4)
        vn = vn + s6 * (an1 + 2.0 * (an2 + an3) + an4)
        ve = ve + s6 * (ae1 + 2.0 * (ae2 + ae3) + ae4)
        vd = vd + s6 * (ad1 + 2.0 * (ad2 + ad3) + ad4)
        w = nw / nq
        qx = nqx / nq
        qy = nqy / nq
        qz = nqz / nq
        p_ = p_ + s6 * (dp1 + 2.0 * (dp2 + dp3) + dp4)
        q_ = q_ + s6 * (dq1 + 2.0 * (dq2 + dq3) + dq4)
        r_ = r_ + s6 * (dr1 + 2.0 * (dr2 + dr3) + dr4)
        bt += dt
        vt += dt
        if pd >= ground:
            touched = True
            break
    # hand the state back, as n calls of step() would have left it
    body.x = [pn, pe, pd, vn, ve, vd, w, qx, qy, qz, p_, q_, r_]
    body.t_s = bt
    v.t_s = vt
    ff = v.rate_ff
    ff[0], ff[1], ff[2] = f0, f1, f2
    if att and integ_t:
        v.q_target = (tw, tx, ty, tz)
    ig = v._integ
    ig[0], ig[1], ig[2] = i0, i1, i2
    pr = v._prev_rate
    pr[0], pr[1], pr[2] = pr0, pr1, pr2
    acc = v._acc
    acc[0], acc[1], acc[2] = c0_, c1_, c2_
    v.thrust_state = ts
    v.thrust_n = thrust_n
    v._sf_in = (thrust_n, (fxn, fxe, fxd))
    if touched:
        v._touch_down()
    else:
        v.on_ground = False
    return k_done
