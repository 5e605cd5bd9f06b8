"""One control sample of the leg-direction servo in compiled code (numba): camera, eq. (17), eq. (20)-(32).

What `systems.leg_vision_servo.LegVisionServo` computes at each camera sample, the arithmetic of
`models.measurement.LegEdgeMeasurement` (eq. 2-4, 15-16 and the visibility test; the noise of Section VI-A by
`models.noise.rotate_by_draws`), `systems.leg_direction_estimator.estimate_leg_directions` (eq. 17) and
`systems.leg_servo_controller.classic_servo_step` (eq. 20, 27, 29-32, the SVD and rank test of
`models.vision_kinematics.servo_twist`) written out per leg in one compiled function, so a sample costs one call
instead of ~100 small numpy operations. Equal to those functions to rounding (~1e-16 of each quantity, the SVD to
~1e-15 relative): tests/systems/test_leg_vision_servo.py compares them. Cached (`cache=True`, `__pycache__`): the first
call in a fresh tree compiles for a few seconds.

Layouts (flat float64 vectors, the offsets below):
- `pose_q` (13): the platform's quaternion (w, x, y, z) and position in W, then the six leg lengths q_i;
- `constants` (`pack_constants`): X_CW, ^Bp_EB, ^Wp_A, ^cA_i, the image test of A_i, radius, intrinsics, up_C, q_med,
  the servoed legs, whether eq. (27) uses the encoders;
- `servo` (41): ^cA_i estimate (18), gain schedule (5: models.gain.GainSchedule's fields), u_di (18).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# constants: offsets of pack_constants' fields
_R_CW, _P_CW, _P_EB, _P_WA, _A, _A_SEEN = 0, 9, 12, 30, 48, 66
_RADIUS, _MIN_H, _FX, _FY, _CX, _CY, _WIDTH, _HEIGHT = 72, 73, 74, 75, 76, 77, 78, 79
_UP, _Q_MED, _SERVOED, _USE_Q = 80, 83, 89, 95
N_CONSTANTS = 96
# servo parameter
P_CA, GAIN, U_D = 0, 18, 23
N_SERVO = 41
# Results of `control_sample`
OK, LINE_THROUGH_CENTRE, CENTRE_INSIDE_CYLINDER = 0, 1, 2
# Same thresholds as systems.leg_direction_estimator (MIN_EDGE_CROSS) and models.vision_kinematics.servo_twist (rcond).
MIN_EDGE_CROSS = 1e-6
RCOND = 1e-9


def pack_constants(geometry, camera, servoed, use_joint_sensors: bool, min_axis_distance_factor: float) -> np.ndarray:
    """The per-robot, per-camera constants of `control_sample` (layout above)."""
    X_CW = camera.X_CW
    p_CA = X_CW.apply(geometry.p_WA)
    c = np.zeros(N_CONSTANTS)
    c[_R_CW:_R_CW + 9] = X_CW.R.reshape(9)
    c[_P_CW:_P_CW + 3] = X_CW.p
    c[_P_EB:_P_EB + 18] = geometry.p_EB.reshape(18)
    c[_P_WA:_P_WA + 18] = geometry.p_WA.reshape(18)
    c[_A:_A + 18] = p_CA.reshape(18)
    c[_A_SEEN:_A_SEEN + 6] = camera.in_image(camera.project(p_CA))
    c[_RADIUS] = geometry.leg_radius
    c[_MIN_H] = min_axis_distance_factor * geometry.leg_radius
    c[_FX], c[_FY], c[_CX], c[_CY] = camera.fx, camera.fy, camera.cx, camera.cy
    c[_WIDTH], c[_HEIGHT] = camera.width, camera.height
    c[_UP:_UP + 3] = X_CW.rotate(np.array([0.0, 0.0, 1.0]))
    c[_Q_MED:_Q_MED + 6] = geometry.q_median
    c[_SERVOED:_SERVOED + 6] = np.asarray(servoed, dtype=bool)
    c[_USE_Q] = float(bool(use_joint_sensors))
    return c


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _norm(x, y, z):
    return math.sqrt((x * x + y * y) + z * z)


@njit(cache=True)
def measure_edges(pose_q, c, amplitude, axes, uniforms, edges, visibility):
    """The camera sample: edges (36) and visibility (6) written in place (LegEdgeMeasurement.measure without
    occlusions); returns OK or the VisibilityError's cause."""
    qw, qx, qy, qz = pose_q[0], pose_q[1], pose_q[2], pose_q[3]
    # Drake's RotationMatrix(Quaternion): the unit quaternion's matrix, scaled by 2 / |q|^2.
    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - s * (qy * qy + qz * qz)
    R[0, 1] = s * (qx * qy - qw * qz)
    R[0, 2] = s * (qx * qz + qw * qy)
    R[1, 0] = s * (qx * qy + qw * qz)
    R[1, 1] = 1.0 - s * (qx * qx + qz * qz)
    R[1, 2] = s * (qy * qz - qw * qx)
    R[2, 0] = s * (qx * qz - qw * qy)
    R[2, 1] = s * (qy * qz + qw * qx)
    R[2, 2] = 1.0 - s * (qx * qx + qy * qy)
    radius, min_h = c[_RADIUS], c[_MIN_H]
    for i in range(6):
        # B_i in W (eq. 2), u_i = A_iB_i / q_i (eq. 3), in C
        e = _P_EB + 3 * i
        b = np.empty(3)
        for r in range(3):
            b[r] = (R[r, 0] * c[e] + R[r, 1] * c[e + 1]) + R[r, 2] * c[e + 2] + pose_q[4 + r]
        d0, d1, d2 = b[0] - c[_P_WA + 3 * i], b[1] - c[_P_WA + 3 * i + 1], b[2] - c[_P_WA + 3 * i + 2]
        n = _norm(d0, d1, d2)
        d0, d1, d2 = d0 / n, d1 / n, d2 / n
        u = np.empty(3)
        B = np.empty(3)
        for r in range(3):
            k = _R_CW + 3 * r
            u[r] = (c[k] * d0 + c[k + 1] * d1) + c[k + 2] * d2
            B[r] = (c[k] * b[0] + c[k + 1] * b[1]) + c[k + 2] * b[2] + c[_P_CW + r]
        a0, a1, a2 = c[_A + 3 * i], c[_A + 3 * i + 1], c[_A + 3 * i + 2]
        # visibility (models.camera.segments_visible): axis distance of A_i -> B_i, B_i projected inside the image
        s0, s1, s2 = B[0] - a0, B[1] - a1, B[2] - a2
        m0, m1, m2 = _cross(a0, a1, a2, s0, s1, s2)
        h_seg = _norm(m0, m1, m2) / _norm(s0, s1, s2)
        z = B[2]
        seen = h_seg > min_h and c[_A_SEEN + i] > 0.5 and z > 1e-9
        if seen:
            col = c[_FX] * B[0] / z + c[_CX]
            row = c[_FY] * B[1] / z + c[_CY]
            seen = col >= 0.0 and col <= c[_WIDTH] - 1 and row >= 0.0 and row <= c[_HEIGHT] - 1
        visibility[i] = 1.0 if seen else 0.0
        if not seen:
            for j in range(6):
                edges[6 * i + j] = 0.0
            continue
        # Pluecker line of the axis and the two edges (eq. 15-16)
        n = _norm(u[0], u[1], u[2])
        u0, u1, u2 = u[0] / n, u[1] / n, u[2] / n
        m0, m1, m2 = _cross(a0, a1, a2, u0, u1, u2)
        h = _norm(m0, m1, m2)
        if h < 1e-12:
            return LINE_THROUGH_CENTRE
        if h <= radius:
            return CENTRE_INSIDE_CYLINDER
        m0, m1, m2 = m0 / h, m1 / h, m2 / h
        cos = math.sqrt(h * h - radius * radius) / h
        sin = radius / h
        t0, t1, t2 = _cross(u0, u1, u2, m0, m1, m2)
        edges[6 * i] = -cos * m0 - sin * t0
        edges[6 * i + 1] = -cos * m1 - sin * t1
        edges[6 * i + 2] = -cos * m2 - sin * t2
        edges[6 * i + 3] = cos * m0 - sin * t0
        edges[6 * i + 4] = cos * m1 - sin * t1
        edges[6 * i + 5] = cos * m2 - sin * t2
    if amplitude != 0.0:
        # Section VI-A: edge j rotated by amplitude * uniforms[j] about axes[j] (Rodrigues on the vector)
        for j in range(12):
            i = j // 2
            if visibility[i] < 0.5:
                continue
            w0, w1, w2 = axes[j, 0], axes[j, 1], axes[j, 2]
            theta = amplitude * uniforms[j]
            scale = theta / _norm(w0, w1, w2)
            if theta < 1e-12:
                sin_term, cos_term = scale, 0.5 * (scale * scale)
            else:
                sin_term = math.sin(theta) / theta * scale
                cos_term = (1.0 - math.cos(theta)) / (theta * theta) * (scale * scale)
            v0, v1, v2 = edges[3 * j], edges[3 * j + 1], edges[3 * j + 2]
            x0, x1, x2 = _cross(w0, w1, w2, v0, v1, v2)
            y0, y1, y2 = _cross(w0, w1, w2, x0, x1, x2)
            edges[3 * j] = v0 + sin_term * x0 + cos_term * y0
            edges[3 * j + 1] = v1 + sin_term * x1 + cos_term * y1
            edges[3 * j + 2] = v2 + sin_term * x2 + cos_term * y2
    return OK


@njit(cache=True)
def estimate_directions(edges, visibility, c, directions, validity):
    """Eq. (17): u_i = h^e1 x h^e2 normalized, the sign of the base's up axis; zeros and invalid for legs not visible,
    not finite or with parallel edges (estimate_leg_directions), written in place."""
    for i in range(6):
        a0, a1, a2 = edges[6 * i], edges[6 * i + 1], edges[6 * i + 2]
        b0, b1, b2 = edges[6 * i + 3], edges[6 * i + 4], edges[6 * i + 5]
        ab = (a0 * b0 + a1 * b1) + a2 * b2
        cross_sq = ((a0 * a0 + a1 * a1) + a2 * a2) * ((b0 * b0 + b1 * b1) + b2 * b2) - ab * ab
        ok = visibility[i] > 0.5 and math.isfinite(cross_sq) and cross_sq > MIN_EDGE_CROSS * MIN_EDGE_CROSS
        validity[i] = 1.0 if ok else 0.0
        if not ok:
            directions[3 * i] = directions[3 * i + 1] = directions[3 * i + 2] = 0.0
            continue
        x0, x1, x2 = _cross(a0, a1, a2, b0, b1, b2)
        n = _norm(x0, x1, x2)
        if n > 0:
            x0, x1, x2 = x0 / n, x1 / n, x2 / n
        up = (x0 * c[_UP] + x1 * c[_UP + 1]) + x2 * c[_UP + 2]
        if up < 0:
            x0, x1, x2 = -x0, -x1, -x2
        directions[3 * i], directions[3 * i + 1], directions[3 * i + 2] = x0, x1, x2


@njit(cache=True)
def least_squares(A, b, m, x):
    """x = A^+ b for A (m, 6), m >= 6, when A's singular values satisfy sigma_min >= RCOND sigma_max (the rank test of
    models.vision_kinematics.servo_twist), and returns True; False (x untouched) otherwise. A and b are overwritten.
    Householder QR A = QR, the singular values of R (those of A) by one-sided Jacobi rotations to full relative
    accuracy, then R x = (Q^T b)[:6] (the pseudo-inverse solution of a full-rank A, to rounding of LAPACK's SVD)."""
    for j in range(6):
        norm_sq = 0.0
        for i in range(j, m):
            norm_sq += A[i, j] * A[i, j]
        if norm_sq == 0.0:
            continue
        alpha = -math.copysign(math.sqrt(norm_sq), A[j, j])
        v0 = A[j, j] - alpha
        beta = 1.0 / (alpha * (alpha - A[j, j]))  # 2 / (v . v), v = (v0, A[j+1:, j])
        for k in range(j + 1, 6):
            t = v0 * A[j, k]
            for i in range(j + 1, m):
                t += A[i, j] * A[i, k]
            t *= beta
            A[j, k] -= t * v0
            for i in range(j + 1, m):
                A[i, k] -= t * A[i, j]
        t = v0 * b[j]
        for i in range(j + 1, m):
            t += A[i, j] * b[i]
        t *= beta
        b[j] -= t * v0
        for i in range(j + 1, m):
            b[i] -= t * A[i, j]
        A[j, j] = alpha
    W = np.zeros((6, 6))  # R, upper triangle
    for i in range(6):
        for k in range(i, 6):
            W[i, k] = A[i, k]
    eps = 2.220446049250313e-16
    for sweep in range(60):
        rotated = False
        for p in range(5):
            for q in range(p + 1, 6):
                a = 0.0
                bq = 0.0
                g = 0.0
                for i in range(6):
                    a += W[i, p] * W[i, p]
                    bq += W[i, q] * W[i, q]
                    g += W[i, p] * W[i, q]
                if g == 0.0 or abs(g) <= eps * math.sqrt(a * bq):
                    continue
                rotated = True
                zeta = (bq - a) / (2.0 * g)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(6):
                    wp, wq = W[i, p], W[i, q]
                    W[i, p] = c * wp - s * wq
                    W[i, q] = s * wp + c * wq
        if not rotated:
            break
    largest, smallest = 0.0, math.inf
    for k in range(6):
        sq = 0.0
        for i in range(6):
            sq += W[i, k] * W[i, k]
        sv = math.sqrt(sq)
        largest, smallest = max(largest, sv), min(smallest, sv)
    if smallest < RCOND * max(largest, 1e-300):
        return False
    for i in range(5, -1, -1):
        t = b[i]
        for k in range(i + 1, 6):
            t -= A[i, k] * x[k]
        x[i] = t / A[i, i]
    return True


@njit(cache=True)
def servo_update(directions, validity, q_measured, servo, c, last_u, command, error, twist, status):
    """The classic law (eq. 20, 27, 29-32) on the servoed valid legs: command q_dot (6), E (18), tau_c (6), status
    (code, legs used, lambda) and the directions used (last_u, 18), written in place (classic_servo_step and
    LegServoController's choice of directions: a leg without a valid measurement keeps its last valid direction,
    the desired one before any)."""
    u = np.empty((6, 3))
    used = np.zeros(6, dtype=np.bool_)
    n = 0
    for i in range(6):
        valid = validity[i] > 0.5
        known = last_u[3 * i] != 0.0 or last_u[3 * i + 1] != 0.0 or last_u[3 * i + 2] != 0.0
        for r in range(3):
            if valid:
                u[i, r] = directions[3 * i + r]
            elif known:
                u[i, r] = last_u[3 * i + r]
            else:
                u[i, r] = servo[U_D + 3 * i + r]
        used[i] = valid and c[_SERVOED + i] > 0.5
        if used[i]:
            n += 1
    for i in range(6):
        for r in range(3):
            last_u[3 * i + r] = u[i, r]
            error[3 * i + r] = 0.0
    for j in range(6):
        command[j] = 0.0
        twist[j] = 0.0
    if n < 3:
        status[0], status[1], status[2] = 1.0, float(n), 0.0  # STATUS_TOO_FEW_LEGS
        return
    # e_i = u_i x u_di = -(u_di x u_i) (eq. 20); lambda of ||E||_inf (models.gain.GainSchedule)
    cvec = np.empty(3 * n)
    rows = np.empty((3 * n, 6))
    largest = 0.0
    k = 0
    for i in range(6):
        if not used[i]:
            continue
        d0, d1, d2 = servo[U_D + 3 * i], servo[U_D + 3 * i + 1], servo[U_D + 3 * i + 2]
        c0, c1, c2 = _cross(d0, d1, d2, u[i, 0], u[i, 1], u[i, 2])
        error[3 * i], error[3 * i + 1], error[3 * i + 2] = -c0, -c1, -c2
        cvec[3 * k], cvec[3 * k + 1], cvec[3 * k + 2] = c0, c1, c2
        largest = max(largest, abs(c0), abs(c1), abs(c2))
        # N_i^T = (1/q_i) [K_i, -K_i [B_i]x], K_i = [u_di]x - (u_di x u_i) u_i^T, B_i = A_i + q_i u_i (eq. 27, 29)
        q = q_measured[i] if c[_USE_Q] > 0.5 else c[_Q_MED + i]
        K = np.empty((3, 3))
        S = np.array([[0.0, -d2, d1], [d2, 0.0, -d0], [-d1, d0, 0.0]])
        cc = (c0, c1, c2)
        for r in range(3):
            for s in range(3):
                K[r, s] = S[r, s] - cc[r] * u[i, s]
        b0 = servo[P_CA + 3 * i] + q * u[i, 0]
        b1 = servo[P_CA + 3 * i + 1] + q * u[i, 1]
        b2 = servo[P_CA + 3 * i + 2] + q * u[i, 2]
        for r in range(3):
            # -K [B]x: row r of K times [B]x, negated; [B]x columns: (0, b2, -b1), (-b2, 0, b0), (b1, -b0, 0)
            kb0 = K[r, 1] * b2 - K[r, 2] * b1
            kb1 = -K[r, 0] * b2 + K[r, 2] * b0
            kb2 = K[r, 0] * b1 - K[r, 1] * b0
            rows[3 * k + r, 0] = K[r, 0] / q
            rows[3 * k + r, 1] = K[r, 1] / q
            rows[3 * k + r, 2] = K[r, 2] / q
            rows[3 * k + r, 3] = -kb0 / q
            rows[3 * k + r, 4] = -kb1 / q
            rows[3 * k + r, 5] = -kb2 / q
        k += 1
    g = servo[GAIN:GAIN + 5]
    if g[1] > 0.5 and g[2] != g[3]:  # ViSP's adaptive gain (models.vision_kinematics.adaptive_gain)
        a = g[2] - g[3]
        lam = a * math.exp(-g[4] * largest / a) + g[3]
    elif g[1] > 0.5:
        lam = g[2]
    else:
        lam = g[0]
    status[1], status[2] = float(n), lam
    for r in range(3 * n):
        cvec[r] *= lam
    if not least_squares(rows, cvec, 3 * n, twist):
        for j in range(6):
            twist[j] = 0.0
        status[0] = 2.0  # STATUS_SINGULAR
        return
    w0, w1, w2 = twist[3], twist[4], twist[5]
    for i in range(6):  # q_dot_i = -u_i . (v + omega x A_i) (eq. 13, 32)
        a0, a1, a2 = servo[P_CA + 3 * i], servo[P_CA + 3 * i + 1], servo[P_CA + 3 * i + 2]
        x0, x1, x2 = _cross(w0, w1, w2, a0, a1, a2)
        command[i] = -((u[i, 0] * (twist[0] + x0) + u[i, 1] * (twist[1] + x1)) + u[i, 2] * (twist[2] + x2))
    status[0] = 0.0  # STATUS_OK


@njit(cache=True)
def control_sample(pose_q, c, amplitude, axes, uniforms, servo, sample, edges, visibility, directions, validity,
                   last_u, command, error, twist, status):
    """One sample: with `sample`, the camera (measure_edges) and eq. (17) (estimate_directions) at pose_q; then the
    servo update (servo_update) on the held directions. Every output array is written in place; returns OK or the
    camera's VisibilityError cause."""
    if sample:
        code = measure_edges(pose_q, c, amplitude, axes, uniforms, edges, visibility)
        if code != OK:
            return code
        estimate_directions(edges, visibility, c, directions, validity)
    servo_update(directions, validity, pose_q[7:], servo, c, last_u, command, error, twist, status)
    return OK
