"""Joint positions -> bone rotations, vectorised over frames (numpy only; no bpy).

The armature's bones follow core.body.BONES; ``spine`` is the one root bone, and ``hip_l`` /
``hip_r`` (which start at the pelvis, like the spine) are its unconnected children.

For frame t, every bone b gets a world "delta" rotation D_b (rest orientation -> posed orientation):
- root (spine): the body frame spanned by the spine direction y = (chest - pelvis) and the hip line
  x = (hip_l - hip_r) made orthogonal to y; D = B_posed B_rest^T with B = [x, y, x X y];
- any other bone: its parent's delta carries the rest direction to d' = D_p d_rest; the smallest
  rotation S turning d' onto the observed direction d gives D_b = S D_p (no twist beyond the
  parent's, which joint positions alone cannot tell).
Blender's pose-local rotation of b (its ``rotation_quaternion``) then follows from the rest
matrices M (bone.matrix_local, 3 x 3): L_b = M_b^T D_p^T D_b M_b, and L_root = M^T D M.
"""

import numpy as np


def unit(v, axis=-1):
    """v / |v| along ``axis``; zero vectors stay zero."""
    n = np.linalg.norm(v, axis=axis, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def rotation_between(a, b):
    """(..., 3, 3) rotations turning unit vectors a (..., 3) onto unit vectors b (..., 3).

    Rodrigues with axis a x b: R = I + [k]x + [k]x^2 / (1 + a.b); for a = -b it turns by 180
    degrees about an axis perpendicular to a. Where either vector is zero, R = I.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    k = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    kx = np.zeros(a.shape[:-1] + (3, 3))
    kx[..., 0, 1], kx[..., 0, 2] = -k[..., 2], k[..., 1]
    kx[..., 1, 0], kx[..., 1, 2] = k[..., 2], -k[..., 0]
    kx[..., 2, 0], kx[..., 2, 1] = -k[..., 1], k[..., 0]
    eye = np.broadcast_to(np.eye(3), kx.shape)
    opposite = c < -1.0 + 1e-9
    scale = np.where(opposite, 0.0, 1.0 / np.where(opposite, 1.0, 1.0 + c))
    r = eye + kx + (kx @ kx) * scale[..., None, None]
    if np.any(opposite):
        # 180 degrees about p, a unit vector perpendicular to a: R = 2 p p^T - I
        helper = np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        p = unit(np.cross(a, helper))
        flip = 2.0 * p[..., :, None] * p[..., None, :] - eye
        r = np.where(opposite[..., None, None], flip, r)
    degenerate = (np.linalg.norm(a, axis=-1) < 1e-12) | (np.linalg.norm(b, axis=-1) < 1e-12)
    return np.where(degenerate[..., None, None], eye, r)


def body_basis(up, across):
    """(..., 3, 3) orthonormal frames with columns [x, y, z]: y = up, x = across made orthogonal
    to y (Gram-Schmidt), z = x X y."""
    y = unit(up)
    x = unit(across - np.sum(across * y, axis=-1, keepdims=True) * y)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def quaternions_from_matrices(m):
    """(..., 3, 3) rotations -> (..., 4) unit quaternions (w, x, y, z), w >= 0 where possible."""
    m = np.asarray(m, dtype=np.float64)
    t = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # the largest of 4w^2 = 1 + t, 4x^2 = 1 + 2 m00 - t, ... keeps the division well conditioned
    cand = np.stack([1 + t, 1 + 2 * m[..., 0, 0] - t, 1 + 2 * m[..., 1, 1] - t,
                     1 + 2 * m[..., 2, 2] - t], axis=-1)
    pick = np.argmax(cand, axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(cand, pick[..., None], -1)[..., 0], 1e-12)) * 2.0
    q = np.empty(m.shape[:-2] + (4,))
    w_ = (m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1])
    cases = [
        (s / 4.0, w_[0] / s, w_[1] / s, w_[2] / s),
        (w_[0] / s, s / 4.0, (m[..., 0, 1] + m[..., 1, 0]) / s, (m[..., 0, 2] + m[..., 2, 0]) / s),
        (w_[1] / s, (m[..., 0, 1] + m[..., 1, 0]) / s, s / 4.0, (m[..., 1, 2] + m[..., 2, 1]) / s),
        (w_[2] / s, (m[..., 0, 2] + m[..., 2, 0]) / s, (m[..., 1, 2] + m[..., 2, 1]) / s, s / 4.0),
    ]
    for index, case in enumerate(cases):
        sel = pick == index
        q[sel] = np.stack([c[sel] for c in case], axis=-1)
    q *= np.where(q[..., :1] < 0, -1.0, 1.0)
    return unit(q)


def continuous(q):
    """(F, ..., 4) quaternions with signs flipped so each is on the side of the one before it."""
    q = q.copy()
    for t in range(1, len(q)):
        q[t] *= np.where(np.sum(q[t] * q[t - 1], axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return q


def pose_rotations(world, joint_index, bones, parents, rest_matrices):
    """Local pose rotations of every bone over a clip.

    world: (F, 16, 3) joint positions, metres, armature space; joint_index: {joint: column};
    bones: (name, head, tail) in parent-first order; parents: {bone: parent bone or None};
    rest_matrices: {bone: (3, 3) rest rotation in armature space, bone.matrix_local}.
    Returns {bone: (F, 4) quaternions (w, x, y, z)}, sign-continuous over frames.
    """
    delta = {}
    local = {}
    for name, head, tail in bones:
        m = np.asarray(rest_matrices[name], dtype=np.float64)
        observed = unit(world[:, joint_index[tail]] - world[:, joint_index[head]])
        parent = parents[name]
        if parent is None:
            across = world[:, joint_index["hip_l"]] - world[:, joint_index["hip_r"]]
            # hip_l and hip_r start at the pelvis: their rest directions span the rest hip line
            rest_hips = (np.asarray(rest_matrices["hip_l"])[:, 1]
                         - np.asarray(rest_matrices["hip_r"])[:, 1])
            rest_basis = body_basis(m[:, 1], rest_hips)
            d = body_basis(observed, across) @ rest_basis.T
            delta[name] = d
            local[name] = m.T @ d @ m
        else:
            carried = delta[parent] @ m[:, 1]
            d = rotation_between(carried, observed) @ delta[parent]
            delta[name] = d
            local[name] = m.T @ np.swapaxes(delta[parent], -1, -2) @ d @ m
    return {name: continuous(quaternions_from_matrices(r)) for name, r in local.items()}

