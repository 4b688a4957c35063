"""Compiled per-tick kernels of the task-space laws: all the linear algebra after Pinocchio.

A task-space tick on a 7-joint arm costs more in per-call overhead (≈ 0.5 µs per NumPy or
SciPy call, 0.4–2 µs per Pinocchio call or attribute read) than in arithmetic. Each law
therefore makes only the Pinocchio calls it needs (one kinematics or dynamics pass, the frame
placement, gravity or ``C q̇ + g``, ``M``, ``J̇ q̇``: see
:class:`~roboctl.controllers.task_space.task_frame.TaskFrame`) and hands their results to one
compiled kernel here that does the rest — the frame Jacobian, pose error (``log₃``), velocity
error, ``Λ`` through Cholesky factors (Chiaverini's damping near singularities), the
null-space term and the final torque — writing into preallocated arrays (:func:`workspace`).

Conventions: the law kernels take Pinocchio's world-frame joint Jacobians ``data.J`` and the
frame's support columns and form the frame's (6, n) world-aligned Jacobian ``J`` (linear rows
first, :func:`frame_jacobian`); ``k`` (3 or 6) is the number of task rows used (``J[:k]``);
poses are 4×4 homogeneous matrices (``world_T_tool``); ``M`` is a joint-space inertia of which
only the upper triangle is read (Pinocchio fills just that). Every kernel gives the numbers of
the NumPy computation it replaced to rounding (no ``fastmath``), which
tests/controllers/test_fast_equivalence.py and test_task_space_kernels.py check. The kernels
use loops rather than Numba's ``np.linalg``/``np.dot``, which would cost a BLAS or LAPACK
call's overhead on these sizes and tens of seconds of compilation on a cold cache.
"""

from __future__ import annotations

import math

import numpy as np

from roboctl._numba import kernel
from roboctl.types import FloatArray

_EPS = float(np.finfo(np.float64).eps)
#: Pinocchio's ``TaylorSeriesExpansion<double>::precision<2>()``: ``ε^(1/3)``, where its
#: ``log₃`` switches to the series forms near the identity and near a half turn.
_LOG3_PRECISION = _EPS ** (1.0 / 3.0)


# ---------------------------------------------------------------------------- small blocks


@kernel
def log3(R: FloatArray, out: FloatArray) -> None:  # pragma: no cover - compiled
    """``log₃(R)`` (3,) [rad] of a rotation matrix ``R`` into ``out``: Pinocchio 4's
    ``log3_impl`` step for step (renormalised ``R``; ``θ / sin θ`` on the axial vector, its
    series near the identity, and the diagonal-based axis near a half turn), so it agrees
    with ``pin.log3`` to rounding everywhere, the singular cases included."""
    prec = _LOG3_PRECISION
    # renormalize_rotation_matrix: columns 0 and 1 normalised, then re-orthogonalised.
    n0 = math.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0] + R[2, 0] * R[2, 0])
    n1 = math.sqrt(R[0, 1] * R[0, 1] + R[1, 1] * R[1, 1] + R[2, 1] * R[2, 1])
    a0, a1, a2 = R[0, 0] / n0, R[1, 0] / n0, R[2, 0] / n0
    b0, b1, b2 = R[0, 1] / n1, R[1, 1] / n1, R[2, 1] / n1
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    a0, a1, a2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0
    # Rn = [a b c] (columns): Rn[i, j] is (a, b, c)[j][i].
    tr = a0 + b1 + c2
    cos_value = (tr - 1.0) / 2.0
    if cos_value >= -1.0 + prec:
        acos_expansion = math.sqrt(2.0 * (1.0 - cos_value) + _EPS * _EPS)
        if tr <= 3.0 - prec:
            theta = math.acos(cos_value) if tr >= -1.0 + prec else math.pi - acos_expansion
        else:
            theta = acos_expansion
        w0 = 0.5 * (b2 - c1)  # unSkew: ½ (Rn[2,1] − Rn[1,2]), …
        w1 = 0.5 * (c0 - a2)
        w2 = 0.5 * (a1 - b0)
        if theta >= prec:
            t = theta / math.sin(theta)
        else:
            squared = w0 * w0 + w1 * w1 + w2 * w2
            t = 1.0 + squared / 6.0 + squared * squared * 3.0 / 40.0
        out[0] = t * w0
        out[1] = t * w1
        out[2] = t * w2
        return
    # Near a half turn: the axis from the largest of 2 Rn_ii − tr + 1 (compute_theta_axis).
    Rn = np.empty((3, 3))
    Rn[0, 0], Rn[1, 0], Rn[2, 0] = a0, a1, a2
    Rn[0, 1], Rn[1, 1], Rn[2, 1] = b0, b1, b2
    Rn[0, 2], Rn[1, 2], Rn[2, 2] = c0, c1, c2
    v0 = 2.0 * a0 - tr + 1.0
    v1 = 2.0 * b1 - tr + 1.0
    v2 = 2.0 * c2 - tr + 1.0
    if v0 >= v1:
        i0, val = (0, v0) if v0 >= v2 else (2, v2)
    else:
        i0, val = (1, v1) if v1 >= v2 else (2, v2)
    i1 = (i0 + 1) % 3
    i2 = (i0 + 2) % 3
    sign = 1.0 if Rn[i2, i1] >= Rn[i1, i2] else -1.0
    s = math.sqrt(val + _EPS + _EPS * _EPS) * sign
    axis = np.empty(3)
    axis[i0] = s / 2.0
    axis[i1] = 1.0 / (2.0 * s) * (Rn[i1, i0] + Rn[i0, i1])
    axis[i2] = 1.0 / (2.0 * s) * (Rn[i2, i0] + Rn[i0, i2])
    w = 1.0 / (2.0 * s) * (Rn[i2, i1] - Rn[i1, i2])
    norm = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    angle = 2.0 * math.atan2(norm, w)
    for i in range(3):
        out[i] = angle * (axis[i] / norm)


@kernel
def pose_error(
    H_desired: FloatArray, H: FloatArray, orientation: bool, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """``[p_d − p; log₃(R_d Rᵀ)]`` [m, rad] of two homogeneous poses into ``out`` (the
    position block only unless ``orientation``)."""
    for i in range(3):
        out[i] = H_desired[i, 3] - H[i, 3]
    if orientation:
        E = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                E[i, j] = (
                    H_desired[i, 0] * H[j, 0]
                    + H_desired[i, 1] * H[j, 1]
                    + H_desired[i, 2] * H[j, 2]
                )
        log3(E, out[3:6])


@kernel
def cholesky(
    A: FloatArray, m: int, shift: float, L: FloatArray
) -> bool:  # pragma: no cover - compiled
    """The lower Cholesky factor ``L`` of ``A[:m, :m] − shift I``, reading ``A``'s upper
    triangle only; False (``L`` then undefined) if that matrix is not positive definite."""
    for j in range(m):
        s = A[j, j] - shift
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            s = A[j, i]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / d
    return True


@kernel
def cholesky_solve(L: FloatArray, m: int, x: FloatArray) -> None:  # pragma: no cover - compiled
    """``x ← (L Lᵀ)⁻¹ x`` in place, ``L`` (m, m) lower triangular from :func:`cholesky`."""
    for i in range(m):
        s = x[i]
        for p in range(i):
            s -= L[i, p] * x[p]
        x[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for p in range(i + 1, m):
            s -= L[p, i] * x[p]
        x[i] = s / L[i, i]


@kernel
def symmetric_eigen(
    A: FloatArray, m: int, values: FloatArray, vectors: FloatArray
) -> None:  # pragma: no cover - compiled
    """Eigenvalues ``values[:m]`` (unsorted) and orthonormal eigenvectors (the columns of
    ``vectors[:m, :m]``) of the symmetric ``A[:m, :m]`` (its upper triangle is read), by
    cyclic Jacobi rotations. For the few-by-few matrices here Jacobi converges in a handful
    of sweeps, to eigenvalues accurate to ε of ``‖A‖`` (as LAPACK's), and compiles in a
    fraction of the time ``np.linalg.eigh`` takes under Numba. ``A`` is not modified: the
    rotations work on ``vectors[m:2m]``, which must have room for an m×m block."""
    S = vectors[m : 2 * m, :m]
    V = vectors[:m, :m]
    scale = 0.0
    for i in range(m):
        for j in range(m):
            S[i, j] = A[i, j] if i <= j else A[j, i]
            V[i, j] = 1.0 if i == j else 0.0
            scale += S[i, j] * S[i, j]
    for _ in range(64):
        off = 0.0
        for i in range(m - 1):
            for j in range(i + 1, m):
                off += S[i, j] * S[i, j]
        if not off > (_EPS * _EPS) * scale * 1e-4:
            break
        for p in range(m - 1):
            for r in range(p + 1, m):
                apr = S[p, r]
                if apr == 0.0:
                    continue
                theta = (S[r, r] - S[p, p]) / (2.0 * apr)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * c
                for i in range(m):  # S ← S Gᵀ: columns p and r
                    sp, sr = S[i, p], S[i, r]
                    S[i, p] = c * sp - sn * sr
                    S[i, r] = sn * sp + c * sr
                for i in range(m):  # S ← G S: rows p and r
                    sp, sr = S[p, i], S[r, i]
                    S[p, i] = c * sp - sn * sr
                    S[r, i] = sn * sp + c * sr
                S[p, r] = 0.0
                S[r, p] = 0.0
                for i in range(m):
                    vp, vr = V[i, p], V[i, r]
                    V[i, p] = c * vp - sn * vr
                    V[i, r] = sn * vp + c * vr
    for i in range(m):
        values[i] = S[i, i]


@kernel
def lambda_solve(
    Lambda_inv: FloatArray,
    m: int,
    singular_threshold: float,
    max_damping: float,
    scratch: FloatArray,
    x: FloatArray,
) -> None:  # pragma: no cover - compiled
    """``x ← Λ x`` in place with ``Λ = (Λ⁻¹)⁻¹`` (the ``m``×``m`` block of ``Lambda_inv``,
    symmetric), damped near singularities exactly as
    :func:`~roboctl.models.robot_model.damped_inverse` damps it; ``scratch``: room for
    ``2m + 1`` rows of ``m``.

    ``Λ⁻¹ − σ_t I`` has a Cholesky factor exactly when the smallest eigenvalue of ``Λ⁻¹``
    exceeds the threshold ``σ_t``: then ``Λ`` is undamped and a Cholesky solve gives
    ``Λ x``. Otherwise an eigendecomposition sets the damping (several Cholesky factors'
    cost, so only near singularities): each eigenvalue ``s`` is inverted as
    ``s / (s² + λ²)``, ``λ² = max_damping (1 − (σ/σ_t)²)`` with ``σ`` the smallest (floored
    at 0); the result is a function of ``Λ⁻¹`` alone, whichever eigenvectors represent it."""
    L = scratch[:m, :m]
    if cholesky(Lambda_inv, m, singular_threshold, L) and cholesky(Lambda_inv, m, 0.0, L):
        cholesky_solve(L, m, x[:m])
        return
    values = scratch[2 * m, :m]
    symmetric_eigen(Lambda_inv, m, values, scratch)
    vectors = scratch[:m, :m]
    smallest = values[0]
    for i in range(1, m):
        smallest = min(smallest, values[i])
    smallest = max(smallest, 0.0)
    damping = 0.0
    if smallest < singular_threshold:
        damping = max_damping * (1.0 - (smallest / singular_threshold) ** 2)
    projected = scratch[m, :m]  # Vᵀ x, then scaled by the (damped) inverse eigenvalues
    for j in range(m):
        s = 0.0
        for i in range(m):
            s += vectors[i, j] * x[i]
        sigma = values[j]
        projected[j] = s * (1.0 / sigma if damping == 0.0 else sigma / (sigma * sigma + damping))
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += vectors[i, j] * projected[j]
        x[i] = s


@kernel
def mass_projections(
    M: FloatArray, J: FloatArray, k: int, L: FloatArray, Z: FloatArray, Lambda_inv: FloatArray
) -> None:  # pragma: no cover - compiled
    """``Λ⁻¹ = J_k M⁻¹ J_kᵀ`` (k, k) with ``J_k = J[:k]``, from ``M``'s upper triangle: the
    Cholesky factor ``M = L Lᵀ`` (into ``L``), ``Z = (L⁻¹ J_kᵀ)ᵀ`` (k, n) by forward
    substitution, and ``Λ⁻¹ = Z Zᵀ`` (symmetric by construction, positive semi-definite to
    rounding). :func:`task_image` then gives ``J_k M⁻¹ τ`` from ``L`` and ``Z`` without
    ``M⁻¹`` formed: half the triangular solves of ``M⁻¹ J_kᵀ``."""
    n = J.shape[1]
    cholesky(M, n, 0.0, L)  # M is positive definite for any physical model
    for r in range(k):
        for i in range(n):
            s = J[r, i]
            for p in range(i):
                s -= L[i, p] * Z[r, p]
            Z[r, i] = s / L[i, i]
    for r in range(k):
        for c in range(r, k):
            s = 0.0
            for i in range(n):
                s += Z[r, i] * Z[c, i]
            Lambda_inv[r, c] = s
            Lambda_inv[c, r] = s


@kernel
def task_image(
    L: FloatArray, Z: FloatArray, k: int, tau: FloatArray, scratch: FloatArray, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """``out[:k] = J_k M⁻¹ τ = Z (L⁻¹ τ)`` with ``L`` and ``Z`` from :func:`mass_projections`
    (``scratch``: n entries of room for ``L⁻¹ τ``)."""
    n = tau.shape[0]
    w = scratch[:n]
    for i in range(n):
        s = tau[i]
        for p in range(i):
            s -= L[i, p] * w[p]
        w[i] = s / L[i, i]
    for r in range(k):
        s = 0.0
        for i in range(n):
            s += Z[r, i] * w[i]
        out[r] = s


@kernel
def frame_jacobian(
    J_world: FloatArray, support: np.ndarray, H: FloatArray, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """The frame's world-aligned Jacobian (6, n) into ``out`` from Pinocchio's world-frame
    joint Jacobians ``data.J`` (the columns ``support`` of the joints that move the frame;
    the others are zero), the frame at ``H``'s origin ``p``: ``J_lin = J_world,lin − p × J_ang``
    (what ``getFrameJacobian(…, LOCAL_WORLD_ALIGNED)`` computes, without its call)."""
    out[:, :] = 0.0
    p0, p1, p2 = H[0, 3], H[1, 3], H[2, 3]
    for c in support:
        w0, w1, w2 = J_world[3, c], J_world[4, c], J_world[5, c]
        out[0, c] = J_world[0, c] - (p1 * w2 - p2 * w1)
        out[1, c] = J_world[1, c] - (p2 * w0 - p0 * w2)
        out[2, c] = J_world[2, c] - (p0 * w1 - p1 * w0)
        out[3, c] = w0
        out[4, c] = w1
        out[5, c] = w2


@kernel
def _times_transpose(
    J: FloatArray, k: int, x: FloatArray, tau: FloatArray
) -> None:  # pragma: no cover - compiled
    """``τ += J_kᵀ x``."""
    n = J.shape[1]
    for i in range(n):
        s = 0.0
        for r in range(k):
            s += x[r] * J[r, i]
        tau[i] += s


@kernel
def _times(
    A: FloatArray, rows: int, x: FloatArray, out: FloatArray
) -> None:  # pragma: no cover - compiled
    """``out[:rows] = A[:rows] x``."""
    for r in range(rows):
        s = 0.0
        for i in range(x.shape[0]):
            s += A[r, i] * x[i]
        out[r] = s


# ------------------------------------------------------------------------- the work arrays

#: Rows of :func:`workspace`: vectors first, then the (·, n) and (6, 6) blocks, then ``M``'s
#: Cholesky factor (n rows).
_ERROR, _WRENCH, _TAU0, _SPARE, _SOLVE = 0, 1, 2, 3, 4
_Z = slice(5, 11)
_LAMBDA_INV = slice(11, 17)
_LAMBDA_FACTOR = slice(17, 30)  # lambda_solve's scratch: 2·6 + 1 rows
_JACOBIAN = slice(30, 36)
_MASS_FACTOR = 36


def workspace(dof: int) -> FloatArray:
    """The preallocated scratch array every law kernel here takes, for ``dof`` joints."""
    return np.zeros((_MASS_FACTOR + dof, max(dof, 12)))


# ------------------------------------------------------------------------------ the laws


@kernel
def cartesian_impedance_torque(
    tau: FloatArray,
    J_world: FloatArray,
    support: np.ndarray,
    k: int,
    H: FloatArray,
    H_desired: FloatArray,
    twist: FloatArray,
    spring_damper: FloatArray,
    orientation: bool,
    nullspace: bool,
    M: FloatArray,
    posture: FloatArray,
    q: FloatArray,
    v: FloatArray,
    kn: FloatArray,
    dn: FloatArray,
    singular_threshold: float,
    max_damping: float,
    work: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:class:`~roboctl.controllers.task_space.cartesian_impedance.CartesianImpedanceController`'s
    torque after its Pinocchio calls: ``τ += Jᵀ ([K D] [x_d − x; ẋ_d − J q̇] − Λ J M⁻¹ τ₀)
    + τ₀`` with ``τ₀ = Kn (q_p − q) − Dn q̇`` (the posture terms only if ``nullspace``), on
    ``τ`` holding the bias (``g`` or ``C q̇ + g``) on entry. ``M``: the inertia's upper
    triangle (read only if ``nullspace``); ``J_world``, ``support``: see
    :func:`frame_jacobian`."""
    n = q.shape[0]
    J = work[_JACOBIAN, :n]
    frame_jacobian(J_world, support, H, J)
    error = work[_ERROR]
    pose_error(H_desired, H, orientation, error)
    for r in range(k):
        s = 0.0
        for i in range(n):
            s += J[r, i] * v[i]
        error[k + r] = twist[r] - s
    wrench = work[_WRENCH]
    _times(spring_damper, k, error[: 2 * k], wrench)
    if nullspace:
        tau0 = work[_TAU0, :n]
        for i in range(n):
            tau0[i] = kn[i] * (posture[i] - q[i]) - dn[i] * v[i]
        L, Z, Lambda_inv = work[_MASS_FACTOR:, :n], work[_Z], work[_LAMBDA_INV]
        mass_projections(M, J, k, L, Z, Lambda_inv)
        x = work[_SPARE]
        task_image(L, Z, k, tau0, work[_SOLVE], x)
        lambda_solve(Lambda_inv, k, singular_threshold, max_damping, work[_LAMBDA_FACTOR], x)
        for r in range(k):
            wrench[r] -= x[r]
        for i in range(n):
            tau[i] += tau0[i]
    _times_transpose(J, k, wrench, tau)


@kernel
def operational_space_torque(
    tau: FloatArray,
    h: FloatArray,
    J_world: FloatArray,
    support: np.ndarray,
    k: int,
    H: FloatArray,
    H_desired: FloatArray,
    twist: FloatArray,
    acceleration: FloatArray,
    bias: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    orientation: bool,
    has_tasks: bool,
    M: FloatArray,
    tau0_extra: FloatArray,
    posture: FloatArray,
    q: FloatArray,
    v: FloatArray,
    kp0: FloatArray,
    kd0: FloatArray,
    singular_threshold: float,
    max_damping: float,
    work: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:class:`~roboctl.controllers.task_space.operational_space.OperationalSpaceController`'s
    torque after its ``computeAllTerms``: ``τ = h + τ₀ + Jᵀ Λ (ẍ* − J̇ q̇ − J M⁻¹ τ₀)``,
    ``ẍ* = ẍ_d + Kd (ẋ_d − J q̇) + Kp e``, with ``τ₀ = Kp₀ (q_p − q) − Kd₀ q̇ + τ₀'`` (a
    posture task folded in; ``tau0_extra`` the other tasks' sum) if ``has_tasks``, else 0.
    ``M``: the inertia's upper triangle; ``bias``: ``J̇ q̇`` (6,); ``J_world``, ``support``:
    see :func:`frame_jacobian`."""
    n = q.shape[0]
    J = work[_JACOBIAN, :n]
    frame_jacobian(J_world, support, H, J)
    a = work[_ERROR]
    pose_error(H_desired, H, orientation, a)
    for r in range(k):
        s = 0.0
        for i in range(n):
            s += J[r, i] * v[i]
        a[r] *= kp[r]
        a[r] += kd[r] * (twist[r] - s)
        a[r] += acceleration[r] - bias[r]
    L, Z, Lambda_inv = work[_MASS_FACTOR:, :n], work[_Z], work[_LAMBDA_INV]
    mass_projections(M, J, k, L, Z, Lambda_inv)
    if has_tasks:
        tau0 = work[_TAU0, :n]
        for i in range(n):
            tau0[i] = kp0[i] * (posture[i] - q[i]) - kd0[i] * v[i]
            tau0[i] += tau0_extra[i]
        x = work[_SPARE]
        task_image(L, Z, k, tau0, work[_SOLVE], x)
        for r in range(k):
            a[r] -= x[r]
        for i in range(n):
            tau[i] = tau0[i] + h[i]
    else:
        for i in range(n):
            tau[i] = h[i]
    lambda_solve(Lambda_inv, k, singular_threshold, max_damping, work[_LAMBDA_FACTOR], a)
    _times_transpose(J, k, a, tau)


@kernel
def impedance_torque(
    tau: FloatArray,
    h: FloatArray,
    J_world: FloatArray,
    support: np.ndarray,
    k: int,
    H: FloatArray,
    H_desired: FloatArray,
    twist: FloatArray,
    acceleration: FloatArray,
    bias: FloatArray,
    wrench: FloatArray,
    inertia_inv: FloatArray,
    damping: FloatArray,
    stiffness: FloatArray,
    with_posture: bool,
    M: FloatArray,
    posture: FloatArray,
    q: FloatArray,
    v: FloatArray,
    kn: FloatArray,
    dn: FloatArray,
    singular_threshold: float,
    max_damping: float,
    work: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:class:`~roboctl.controllers.task_space.impedance.ImpedanceController`'s torque after
    its ``computeAllTerms``: ``τ = h + M q̈₀ + Jᵀ Λ (ẍ_cmd − J̇ q̇ − J q̈₀) − J_fullᵀ F``,
    ``ẍ_cmd = ẍ_d + M_d⁻¹ (F − D (J q̇ − ẋ_d) − K e)``, ``e = [p − p_d; log₃(R R_dᵀ)]`` and
    ``q̈₀ = Kn (q_p − q) − Dn q̇`` if ``with_posture`` (else 0); the task blocks ``M_d⁻¹``,
    ``D``, ``K`` are (k, k), ``F = wrench`` the measured wrench (6,), all of it cancelled
    through the full Jacobian. Other arguments as in :func:`operational_space_torque`."""
    n = q.shape[0]
    J = work[_JACOBIAN, :n]
    frame_jacobian(J_world, support, H, J)
    error = work[_ERROR]
    pose_error(H, H_desired, k == 6, error)
    rate = error[6:12]  # the row's free tail: ė = J q̇ − ẋ_d
    for r in range(k):
        s = 0.0
        for i in range(n):
            s += J[r, i] * v[i]
        rate[r] = s - twist[r]
    force = work[_WRENCH]  # F − D ė − K e
    for r in range(k):
        s = 0.0
        for c in range(k):
            s += damping[r, c] * rate[c]
        t = 0.0
        for c in range(k):
            t += stiffness[r, c] * error[c]
        force[r] = wrench[r] - s - t
    a = work[_SPARE]
    for r in range(k):
        s = 0.0
        for c in range(k):
            s += inertia_inv[r, c] * force[c]
        a[r] = acceleration[r] - bias[r] + s
    for i in range(n):
        tau[i] = h[i]
    if with_posture:
        a0 = work[_TAU0, :n]
        for i in range(n):
            a0[i] = kn[i] * (posture[i] - q[i]) - dn[i] * v[i]
        for r in range(k):
            s = 0.0
            for i in range(n):
                s += J[r, i] * a0[i]
            a[r] -= s
        for i in range(n):  # M q̈₀ from M's upper triangle
            s = 0.0
            for j in range(n):
                s += (M[i, j] if i <= j else M[j, i]) * a0[j]
            tau[i] += s
    L, Z, Lambda_inv = work[_MASS_FACTOR:, :n], work[_Z], work[_LAMBDA_INV]
    mass_projections(M, J, k, L, Z, Lambda_inv)
    lambda_solve(Lambda_inv, k, singular_threshold, max_damping, work[_LAMBDA_FACTOR], a)
    _times_transpose(J, k, a, tau)
    for i in range(n):  # the whole measured wrench, whatever the task's axes
        s = 0.0
        for r in range(6):
            s += wrench[r] * J[r, i]
        tau[i] -= s


@kernel
def admittance_step(
    A_d: FloatArray,
    B_d: FloatArray,
    M_inv: FloatArray,
    M_inv_K: FloatArray,
    M_inv_D: FloatArray,
    wrench: FloatArray,
    z: FloatArray,
    e_ddot: FloatArray,
    scratch: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:class:`~roboctl.controllers.task_space.admittance_shaper.AdmittanceShaper`'s state
    step over one period: ``z ← A_d z + B_d F`` (``z = [e; ė]``, 2k entries, in place) and
    ``ë = M_d⁻¹ F − M_d⁻¹ K_d e − M_d⁻¹ D_d ė`` at the new state, with ``F = wrench[:k]``
    (k = the rows of ``M_inv``); ``scratch``: room for 2k entries."""
    k = M_inv.shape[0]
    m = 2 * k
    for r in range(m):
        s = 0.0
        for c in range(m):
            s += A_d[r, c] * z[c]
        t = 0.0
        for c in range(k):
            t += B_d[r, c] * wrench[c]
        scratch[r] = s + t
    for r in range(m):
        z[r] = scratch[r]
    for r in range(k):
        f = 0.0
        for c in range(k):
            f += M_inv[r, c] * wrench[c]
        s = 0.0
        for c in range(k):
            s += M_inv_K[r, c] * z[c]
        t = 0.0
        for c in range(k):
            t += M_inv_D[r, c] * z[k + c]
        e_ddot[r] = f - s - t


@kernel
def admittance_motion(
    E: FloatArray,
    J_left: FloatArray,
    R_desired: FloatArray,
    twist_desired: FloatArray,
    acceleration_desired: FloatArray,
    e_dot: FloatArray,
    e_ddot: FloatArray,
    R: FloatArray,
    twist: FloatArray,
    acceleration: FloatArray,
) -> None:  # pragma: no cover - compiled
    """The compliant motion of a full-pose admittance from the desired one, with
    ``E = exp₃(φ)`` and ``J_left = J_l(φ)``: ``R = E R_d``, ``v = v_d + ė_p``,
    ``ω = E ω_d + J_l φ̇``, ``a = a_d + ë_p`` and ``ω̇ = E ω̇_d + J_l φ̈ + (J_l φ̇) × E ω_d``
    (``e_dot``, ``e_ddot``: the 6-D deviation rates, linear first)."""
    for i in range(3):
        for j in range(3):
            R[i, j] = (
                E[i, 0] * R_desired[0, j] + E[i, 1] * R_desired[1, j] + E[i, 2] * R_desired[2, j]
            )
    omega = np.empty(3)  # E ω_d
    spin = np.empty(3)  # J_l φ̇
    for i in range(3):
        omega[i] = (
            E[i, 0] * twist_desired[3] + E[i, 1] * twist_desired[4] + E[i, 2] * twist_desired[5]
        )
        spin[i] = J_left[i, 0] * e_dot[3] + J_left[i, 1] * e_dot[4] + J_left[i, 2] * e_dot[5]
    for i in range(3):
        twist[i] = twist_desired[i] + e_dot[i]
        twist[3 + i] = omega[i] + spin[i]
        acceleration[i] = acceleration_desired[i] + e_ddot[i]
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        rotated = (
            E[i, 0] * acceleration_desired[3]
            + E[i, 1] * acceleration_desired[4]
            + E[i, 2] * acceleration_desired[5]
        )
        lever = J_left[i, 0] * e_ddot[3] + J_left[i, 1] * e_ddot[4] + J_left[i, 2] * e_ddot[5]
        cross = spin[i1] * omega[i2] - spin[i2] * omega[i1]
        acceleration[3 + i] = rotated + lever + cross


#: Order of :func:`hybrid_torque`'s ``gains`` array.
HYBRID_GAINS = (
    "translational_stiffness",
    "translational_damping",
    "rotational_stiffness",
    "rotational_damping",
    "force_damping",
    "force_proportional",
    "force_integral",
    "approach_force",
    "null_space_stiffness",
    "null_space_damping",
)
#: Indices, in :func:`hybrid_torque`'s ``gains`` array, of the period [s], the force filter's
#: gain and the posture projection's regulariser λ² [m²] that follow HYBRID_GAINS.
HYBRID_PERIOD, HYBRID_FILTER_GAIN, HYBRID_REGULARISER = 10, 11, 12
#: Entries of :func:`hybrid_torque`'s ``memory``: the filtered force (3,) [N], the integral
#: ``z`` [N] and whether the filter has been seeded (1.0) since the last reset (0.0).
HYBRID_INTEGRAL, HYBRID_SEEDED = 3, 4


@kernel
def hybrid_torque(
    tau: FloatArray,
    J_world: FloatArray,
    support: np.ndarray,
    k: int,
    H: FloatArray,
    H_desired: FloatArray,
    twist_desired: FloatArray,
    posture: FloatArray,
    q: FloatArray,
    v: FloatArray,
    measured: FloatArray,
    desired: FloatArray,
    normal: FloatArray,
    selection: FloatArray,
    gains: FloatArray,
    memory: FloatArray,
    orientation: bool,
    with_posture: bool,
    work: FloatArray,
) -> float:  # pragma: no cover - compiled
    """:class:`~roboctl.controllers.task_space.hybrid_force_position.HybridForcePositionController`'s
    tick after its Pinocchio calls, on ``τ`` holding ``g(q)`` on entry: the force filter and
    the anti-windup PI (state in ``memory``), the selected position loop, the orientation
    loop if ``orientation``, the posture term projected by ``I − Jᵀ (J Jᵀ + λ² I)⁻¹ J`` if
    ``with_posture``, and ``τ += Jᵀ [F; M]``.

    Returns the target normal force ``f_d = desired[:3] · n`` [N]; when it is not ≥ 0 the
    kernel returns at once, ``τ`` and ``memory`` untouched, for the caller to raise."""
    target_force: float = desired[0] * normal[0] + desired[1] * normal[1] + desired[2] * normal[2]
    if not target_force >= 0.0:
        return target_force
    n = q.shape[0]
    J = work[_JACOBIAN, :n]
    frame_jacobian(J_world, support, H, J)
    twist = work[_SPARE]
    _times(J, k, v, twist)
    if memory[HYBRID_SEEDED] == 0.0:
        for i in range(3):
            memory[i] = measured[i]
        memory[HYBRID_SEEDED] = 1.0
    filter_gain = gains[HYBRID_FILTER_GAIN]
    for i in range(3):
        memory[i] += filter_gain * (measured[i] - memory[i])
    contact_normal = memory[0] * normal[0] + memory[1] * normal[1] + memory[2] * normal[2]
    force_error = target_force - contact_normal
    integral = memory[HYBRID_INTEGRAL]
    unsaturated = gains[5] * force_error + integral
    limit = gains[7] + target_force
    u = min(max(unsaturated, -limit), limit)
    if u == unsaturated or (unsaturated > limit) != (force_error > 0):
        integral += gains[HYBRID_PERIOD] * gains[6] * force_error
        memory[HYBRID_INTEGRAL] = min(max(integral, -limit), limit)
    speed = twist[0] * normal[0] + twist[1] * normal[1] + twist[2] * normal[2]
    push = -(u + gains[4] * speed)
    error = work[_ERROR]
    pose_error(H_desired, H, orientation, error)
    tangential = error[6:9]  # the row's free tail: the pose error uses its first six
    for i in range(3):
        tangential[i] = gains[0] * error[i] + gains[1] * (twist_desired[i] - twist[i]) - memory[i]
    wrench = work[_WRENCH]
    for i in range(3):
        s = 0.0
        for j in range(3):
            s += selection[i, j] * tangential[j]
        wrench[i] = s + push * normal[i]
    if orientation:
        for i in range(3, 6):
            wrench[i] = gains[2] * error[i] - gains[3] * twist[i]
    if with_posture:
        tau0 = work[_TAU0, :n]
        for i in range(n):
            tau0[i] = gains[8] * (posture[i] - q[i]) - gains[9] * v[i]
        JJt = work[_LAMBDA_INV]
        regulariser = gains[HYBRID_REGULARISER]
        for r in range(k):
            for c in range(r, k):
                s = 0.0
                for i in range(n):
                    s += J[r, i] * J[c, i]
                JJt[r, c] = s
                JJt[c, r] = s
            JJt[r, r] += regulariser
        projected = work[_SOLVE]
        _times(J, k, tau0, projected)
        L = work[_LAMBDA_FACTOR]
        cholesky(JJt, k, 0.0, L)  # J Jᵀ + λ² I is positive definite for λ² > 0
        cholesky_solve(L, k, projected)
        for r in range(k):
            wrench[r] -= projected[r]
        for i in range(n):
            tau[i] += tau0[i]
    _times_transpose(J, k, wrench, tau)
    return target_force
