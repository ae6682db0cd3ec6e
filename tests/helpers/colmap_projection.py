"""COLMAP's projection written from the format's description, for tests: an independent check of the
package's mapping of COLMAP poses, cameras and pixels."""

from __future__ import annotations

import numpy as np

#: Parameter names of the camera models, in file order.
PARAMETERS = {"SIMPLE_PINHOLE": "f cx cy", "PINHOLE": "fx fy cx cy", "SIMPLE_RADIAL": "f cx cy k1",
              "RADIAL": "f cx cy k1 k2", "OPENCV": "fx fy cx cy k1 k2 p1 p2"}


def rotation_of(quaternion_wxyz) -> np.ndarray:
    """R of a Hamilton quaternion (QW, QX, QY, QZ), normalised."""
    w, x, y, z = np.asarray(quaternion_wxyz, dtype=float) / np.linalg.norm(quaternion_wxyz)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def distorted(model: str, params, u, v):
    """(u_d, v_d): the model's radial-tangential distortion of the normalised point (u, v)."""
    p = dict(zip(PARAMETERS[model].split(), params))
    k1, k2, p1, p2 = (p.get(k, 0.0) for k in ("k1", "k2", "p1", "p2"))
    r2 = u * u + v * v
    radial = k1 * r2 + k2 * r2 * r2
    return (u + u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u),
            v + v * radial + 2 * p2 * u * v + p1 * (r2 + 2 * v * v))


def normalised(quaternion_wxyz, t, xyz):
    """(u, v, z) of points: x_cam = R X + t, u = x/z, v = y/z."""
    cam = np.asarray(xyz, dtype=float) @ rotation_of(quaternion_wxyz).T + np.asarray(t, dtype=float)
    return cam[:, 0] / cam[:, 2], cam[:, 1] / cam[:, 2], cam[:, 2]


def colmap_pixel(model: str, params, quaternion_wxyz, t, xyz):
    """(pixels (n, 2) with the top-left corner at 0, depths z (n,)): x_cam = R X + t, u = x/z, v = y/z,
    the model's radial-tangential distortion, X = f_x u_d + c_x, Y = f_y v_d + c_y."""
    u, v, z = normalised(quaternion_wxyz, t, xyz)
    p = dict(zip(PARAMETERS[model].split(), params))
    ud, vd = distorted(model, params, u, v)
    fx, fy = p.get("fx", p.get("f")), p.get("fy", p.get("f"))
    return np.column_stack([fx * ud + p["cx"], fy * vd + p["cy"]]), z
