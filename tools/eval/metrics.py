"""Quaternion helpers and the heading error metric of data/README.md.

Quaternions are numpy arrays [..., 4] in the order [w, x, y, z], Hamilton product, and rotate
sensor-frame vectors into the reference frame (ENU here).
"""

import numpy as np


def multiply(p, q):
    """Hamilton product p * q, row by row."""
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=-1)


def conjugate(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def about_z(angle_rad):
    """The rotation by angle_rad about the vertical (z) axis."""
    half = 0.5 * np.asarray(angle_rad, dtype=float)
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


def wrap180(deg):
    return (np.asarray(deg) + 180.0) % 360.0 - 180.0


def heading_error_deg(q_est, q_ref):
    """The rotation about the vertical of e = q_est * inverse(q_ref), wrapped to +-180 deg.

    e is the error expressed in the reference frame; its rotation about the vertical is the
    twist angle of its swing-twist decomposition about z: 2 atan2(e_z, e_w). The sign of a
    quaternion does not matter: the wrap takes care of the 360 deg it adds.
    """
    e = multiply(q_est, conjugate(q_ref))
    return wrap180(np.degrees(2.0 * np.arctan2(e[..., 3], e[..., 0])))


def scored_mask(moving, q_ref):
    """The samples the metric scores: moving = 1 and a valid (finite) reference."""
    return (moving == 1) & np.all(np.isfinite(q_ref), axis=-1)


def rmse_and_max(error_deg, mask):
    scored = error_deg[mask]
    if scored.size == 0 or not np.all(np.isfinite(scored)):
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(scored ** 2))), float(np.max(np.abs(scored)))


def sigma_coverage(error_deg, sigma_deg, mask):
    """(share of masked samples with |error| <= 3 sigma, median sigma) over the samples where both
    are finite: whether a filter's published uncertainty covers its actual error."""
    both = mask & np.isfinite(error_deg) & np.isfinite(sigma_deg)
    if not np.any(both):
        return float("nan"), float("nan")
    error, sigma = np.abs(error_deg[both]), sigma_deg[both]
    return float(np.mean(error <= 3.0 * sigma)), float(np.median(sigma))


def self_check():
    """Fails loudly if the metric itself is wrong: a known heading offset must come back."""
    rng = np.random.default_rng(1)
    q_ref = rng.normal(size=(100, 4))
    q_ref /= np.linalg.norm(q_ref, axis=1, keepdims=True)
    offset_deg = 7.5
    q_est = multiply(about_z(np.radians(offset_deg)), q_ref)  # turned about the ENU vertical
    error = heading_error_deg(q_est, q_ref)
    assert np.allclose(error, offset_deg), f"heading error of a {offset_deg} deg offset: got {error[:3]}"
    assert np.allclose(heading_error_deg(-q_est, q_ref), offset_deg), "quaternion sign changed the error"
    share, median = sigma_coverage(np.array([1.0, -2.5, 10.0, 0.0]), np.array([1.0, 1.0, 1.0, np.nan]),
                                   np.array([True, True, True, True]))
    assert np.isclose(share, 2.0 / 3.0) and median == 1.0, f"3-sigma coverage: got {share}, {median}"
