"""Rotations and quaternions of scene objects (numpy, no CasADi).
"""
from __future__ import annotations

import numpy as np


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of quaternions (N, 4), x y z w, normalised first: in
    numpy, bit for bit as scipy's Rotation computes them (IPOPT's path, and a Bullet
    replay, can turn on the last bit), without the 0.25 s import of scipy.spatial; the grasp
    evaluator converts its hand's every pose with them."""
    q = np.asarray(q, float)
    x, y, z, w = (q / np.sqrt(np.sum(q * q, axis=1, keepdims=True))).T
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.stack([np.stack([x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)], axis=-1),
                     np.stack([2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)], axis=-1),
                     np.stack([2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2], axis=-1)], axis=-2)


def matrix_quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (x y z w) of a rotation matrix, by the largest of its four
    candidate components (Shepperd's method), bit for bit as scipy's Rotation."""
    R = np.asarray(R, float)
    d = np.array([R[0, 0], R[1, 1], R[2, 2], R[0, 0] + R[1, 1] + R[2, 2]])
    k = int(np.argmax(d))
    q = np.empty(4)
    if k == 3:
        q[:] = [R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1], 1 + d[3]]
    else:
        i, j, m = k, (k + 1) % 3, (k + 2) % 3
        q[i] = 1 - d[3] + 2 * R[i, i]
        q[j] = R[j, i] + R[i, j]
        q[m] = R[m, i] + R[i, m]
        q[3] = R[m, j] - R[j, m]
    return q / np.sqrt(np.sum(q * q))


def rotation_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
