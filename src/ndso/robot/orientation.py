"""Rotations for pose tasks: unit quaternions, the SO(3) exponential and log maps, the orientation error.

Quaternions are ``(w, x, y, z)`` with w the scalar part; ``R(q₁ ⊗ q₂) = R(q₁) R(q₂)``. All
angular quantities are in the world frame.

The orientation error of a pose task (docs/equations.md, "Pose tasks") is

    e_R = log(R_d Rᵀ) ∈ ℝ³ [rad]     (the rotation vector taking R onto R_d, world frame)

and its derivatives (``J_l``, ``J_r`` the left and right Jacobians of SO(3) at e_R, ω = J_ω θ̇)::

    ∂e_R/∂θ = −J_r⁻¹(e_R) J_ω,        ė_R = J_l⁻¹(e_R) ω_d − J_r⁻¹(e_R) ω.

Both reduce to −J_ω and ω_d − ω as e_R → 0, which is what the scheme's feedback uses.
The compiled kernels (``*_into``) work on caller-owned arrays without allocating.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._validate import finite_array
from ..exceptions import ConfigError

__all__ = [
    "quat_from_matrix",
    "matrix_from_quat",
    "quat_multiply",
    "rotation_exp",
    "rotation_log",
    "orientation_error",
    "orientation_error_jacobian",
    "orientation_error_rate",
    "left_jacobian_inverse",
    "right_jacobian_inverse",
    "skew",
    "as_rotation",
]


@njit(cache=True, inline="always")
def quat_of_rotation(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """The unit quaternion (w, x, y, z), w ≥ 0, of the rotation matrix with entries r00 … r22.

    Shepperd's method: divides by the largest of 4w², 4x², 4y², 4z², so it is accurate at every
    rotation (including half turns, where the trace is −1). Inlined into its compiled callers.
    """
    tr = r00 + r11 + r22
    if tr >= r00 and tr >= r11 and tr >= r22:
        s = np.sqrt(1.0 + tr) * 2.0
        w = 0.25 * s
        x = (r21 - r12) / s
        y = (r02 - r20) / s
        z = (r10 - r01) / s
    elif r00 >= r11 and r00 >= r22:
        s = np.sqrt(1.0 + r00 - r11 - r22) * 2.0
        w = (r21 - r12) / s
        x = 0.25 * s
        y = (r01 + r10) / s
        z = (r02 + r20) / s
    elif r11 >= r22:
        s = np.sqrt(1.0 + r11 - r00 - r22) * 2.0
        w = (r02 - r20) / s
        x = (r01 + r10) / s
        y = 0.25 * s
        z = (r12 + r21) / s
    else:
        s = np.sqrt(1.0 + r22 - r00 - r11) * 2.0
        w = (r10 - r01) / s
        x = (r02 + r20) / s
        y = (r12 + r21) / s
        z = 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    nrm = np.sqrt(w * w + x * x + y * y + z * z)
    return w / nrm, x / nrm, y / nrm, z / nrm


@njit(cache=True)
def quat_from_matrix_into(R, out):
    """The unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix R (3, 3) into out (4,).

    See :func:`quat_of_rotation`.
    """
    out[0], out[1], out[2], out[3] = quat_of_rotation(R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2],
                                                      R[2, 0], R[2, 1], R[2, 2])  # fmt: skip


@njit(cache=True)
def matrix_from_quat_into(qt, R):
    """The rotation matrix of the quaternion qt (4,) (normalised here) into R (3, 3)."""
    nrm = np.sqrt(qt[0] * qt[0] + qt[1] * qt[1] + qt[2] * qt[2] + qt[3] * qt[3])
    w, x, y, z = qt[0] / nrm, qt[1] / nrm, qt[2] / nrm, qt[3] / nrm
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, inline="always")
def quat_log(w, x, y, z):
    """The rotation vector (3-tuple) [rad] of the unit quaternion (w, x, y, z), the shorter way round."""
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = np.sqrt(x * x + y * y + z * z)
    if s > 1e-8:
        k = 2.0 * np.arctan2(s, w) / s
    else:  # 2 atan(s/w)/s = (2/w)(1 − s²/(3w²) + …)
        k = 2.0 / w * (1.0 - s * s / (3.0 * w * w))
    return k * x, k * y, k * z


@njit(cache=True)
def quat_log_into(w, x, y, z, out, row):
    """:func:`quat_log` of (w, x, y, z) into out[row:row+3]."""
    out[row], out[row + 1], out[row + 2] = quat_log(w, x, y, z)


@njit(cache=True, inline="always")
def orientation_error_of(qd, r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """e_R = log(R_d Rᵀ) [rad] (3-tuple): qd (4,) the quaternion of R_d, R given by its entries r00 … r22."""
    bw, bx, by, bz = quat_of_rotation(r00, r01, r02, r10, r11, r12, r20, r21, r22)
    # q_e = q_d ⊗ conj(q)
    aw, ax, ay, az = qd[0], qd[1], qd[2], qd[3]
    nrm = np.sqrt(aw * aw + ax * ax + ay * ay + az * az)
    aw, ax, ay, az = aw / nrm, ax / nrm, ay / nrm, az / nrm
    w, x, y, z = quat_mul(aw, ax, ay, az, bw, -bx, -by, -bz)
    return quat_log(w, x, y, z)


@njit(cache=True)
def orientation_error_into(qd, R, out, row):
    """e_R = log(R_d Rᵀ) [rad] into out[row:row+3]: qd (4,) the quaternion of R_d, R (3, 3)."""
    out[row], out[row + 1], out[row + 2] = orientation_error_of(qd, R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1],
                                                                R[1, 2], R[2, 0], R[2, 1], R[2, 2])  # fmt: skip


@njit(cache=True, inline="always")
def quat_mul(aw, ax, ay, az, bw, bx, by, bz):
    """a ⊗ b of two quaternions given by their components (w, x, y, z); the compiled form of :func:`quat_multiply`."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + bw * ax + ay * bz - az * by,
            aw * by + bw * ay + az * bx - ax * bz,
            aw * bz + bw * az + ax * by - ay * bx)  # fmt: skip


# --- Python API (for paths, tests, reports) -----------------------------------------------


def as_rotation(name: str, value: object) -> np.ndarray:
    """A rotation matrix (3, 3) from a matrix, a quaternion [w, x, y, z] or roll-pitch-yaw [rad].

    Raises :class:`ConfigError` naming ``name`` when the value is none of these.
    """
    arr = finite_array(name, value)
    if arr.shape == (3, 3):
        if not np.allclose(arr.T @ arr, np.eye(3), atol=1e-9) or np.linalg.det(arr) < 0:
            raise ConfigError(f"{name} must be a proper rotation matrix (orthonormal, det +1)")
        return arr.copy()
    if arr.shape == (4,):
        if not np.linalg.norm(arr) > 0.0:
            raise ConfigError(f"{name}: a quaternion [w, x, y, z] must not be zero")
        return matrix_from_quat(arr)
    if arr.shape == (3,):
        from .chain import transform_from_xyz_rpy

        return transform_from_xyz_rpy([0.0, 0.0, 0.0], arr.tolist())[:3, :3]
    raise ConfigError(
        f"{name} must be a 3×3 rotation matrix, a quaternion [w, x, y, z] or roll-pitch-yaw [r, p, y] in rad, "
        f"got shape {arr.shape}"
    )


def quat_from_matrix(R: object) -> np.ndarray:
    """The unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (3, 3)."""
    out = np.empty(4)
    quat_from_matrix_into(np.ascontiguousarray(R, dtype=float), out)
    return out


def matrix_from_quat(qt: object) -> np.ndarray:
    """The rotation matrix (3, 3) of a quaternion (w, x, y, z) (normalised first)."""
    out = np.empty((3, 3))
    matrix_from_quat_into(np.ascontiguousarray(qt, dtype=float), out)
    return out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ⊗ b for quaternions (…, 4) (broadcast)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + bw * ax + ay * bz - az * by
    y = aw * by + bw * ay + az * bx - ax * bz
    z = aw * bz + bw * az + ax * by - ay * bx
    return np.stack([w, x, y, z], axis=-1)


def skew(v: object) -> np.ndarray:
    """[v]×, the matrix with [v]× u = v × u."""
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_exp(v: object) -> np.ndarray:
    """Exp(v) = exp([v]×) (3, 3) of a rotation vector v [rad] (Rodrigues)."""
    v = np.asarray(v, dtype=float)
    th = float(np.linalg.norm(v))
    K = skew(v)
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1.0 - np.cos(th)) / th**2 * K @ K


def rotation_log(R: object) -> np.ndarray:
    """log(R) (3,) [rad], the rotation vector of angle in [0, π] (via the quaternion: exact at every angle)."""
    qt = quat_from_matrix(R)
    out = np.empty(3)
    quat_log_into(qt[0], qt[1], qt[2], qt[3], out, 0)
    return out


def orientation_error(R_d: object, R: object) -> np.ndarray:
    """e_R = log(R_d Rᵀ) (3,) [rad], world frame."""
    out = np.empty(3)
    orientation_error_into(quat_from_matrix(R_d), np.ascontiguousarray(R, dtype=float), out, 0)
    return out


def left_jacobian_inverse(e: object) -> np.ndarray:
    """J_l⁻¹(e) (3, 3): Exp(e + J_l⁻¹(e) δ) ≈ Exp(δ) Exp(e) for a small world-frame rotation δ."""
    e = np.asarray(e, dtype=float)
    th = float(np.linalg.norm(e))
    K = skew(e)
    if th < 1e-6:
        return np.eye(3) - 0.5 * K + K @ K / 12.0
    c = 1.0 / th**2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th))
    return np.eye(3) - 0.5 * K + c * K @ K


def right_jacobian_inverse(e: object) -> np.ndarray:
    """J_r⁻¹(e) = J_l⁻¹(−e) (3, 3): Exp(e + J_r⁻¹(e) δ) ≈ Exp(e) Exp(δ)."""
    return left_jacobian_inverse(-np.asarray(e, dtype=float))


def orientation_error_jacobian(R_d: object, R: object, J_omega: object) -> np.ndarray:
    """∂e_R/∂θ = −J_r⁻¹(e_R) J_ω (3, n) at the configuration where R and J_ω (3, n) are taken."""
    return -right_jacobian_inverse(orientation_error(R_d, R)) @ np.asarray(J_omega, dtype=float)


def orientation_error_rate(R_d: object, R: object, omega_d: object, omega: object) -> np.ndarray:
    """ė_R = J_l⁻¹(e_R) ω_d − J_r⁻¹(e_R) ω (3,) [rad/s] for world-frame angular velocities ω_d, ω."""
    e = orientation_error(R_d, R)
    return left_jacobian_inverse(e) @ np.asarray(omega_d, float) - right_jacobian_inverse(e) @ np.asarray(omega, float)
