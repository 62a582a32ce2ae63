"""The pure formulas of the fit's terms: posed geometry and observations in,
residuals out.

Every formula takes posed geometry (numbers or CasADi expressions, through
:mod:`sqfit.geometry.backend`) and fixed observations, and returns a flat
list of residuals whose squares the optimiser sums; the weight is applied by
the caller as ``sqrt(weight) * residual``.  The same code evaluates numpy
values (for reporting and tests) and builds CasADi expressions (for the local
least squares).
"""

from __future__ import annotations

import math

import numpy as np

from ...geometry import superquadric as sq
from ...geometry.backend import TINY, is_symbolic, ops_for
from ...geometry.camera import project_xy
from ...templates.articulated import human_point, human_transforms, object_point
from ...templates.human import COCO17

#: Surface angles sampled on every primitive for silhouette and contact terms.
SAMPLE_ETA = np.repeat(np.linspace(-1.2, 1.2, 5), 8)
SAMPLE_OMEGA = np.tile(np.linspace(-np.pi, np.pi, 8, endpoint=False), 5)
#: A coarser set for the pairwise interpenetration term.
COARSE_ETA = np.repeat(np.linspace(-0.7, 0.7, 2), 5)
COARSE_OMEGA = np.tile(np.linspace(-np.pi, np.pi, 5, endpoint=False), 2)


def flat(values):
    """The scalars of ``values`` (arrays or CasADi columns) as one flat list."""
    out = []
    for v in values:
        if is_symbolic(v):
            out += [v[i] for i in range(v.numel())]
        else:
            out += list(np.ravel(v))
    return out


def human_keypoints_3d(template, values):
    """The 17 COCO keypoints as a list of (x, y, z), numbers or CasADi."""
    T = human_transforms(template, values)
    pts = []
    for name in COCO17:
        part, p = template.keypoints[name]
        w = human_point(template, values, part, p, T)
        pts.append((w[0], w[1], w[2]))
    return pts


def primitive_samples(raw, coarse=False):
    """Surface samples of posed primitives ``{name: (size, eps, t, R)}`` as a
    list of (x, y, z) arrays/expressions, one per primitive."""
    eta, om = (COARSE_ETA, COARSE_OMEGA) if coarse else (SAMPLE_ETA, SAMPLE_OMEGA)
    return [sq.surface(eta, om, *raw[name]) for name in raw]


# --------------------------------------------------------------------------
def keypoint_residuals(points3d, K, observed, sigma):
    """Geman-McClure residuals of projected 3D points against 2D detections.

    ``observed`` (n, 3): x, y, confidence (0 = missing).  Each residual is
    ``sqrt(c) * sigma * e / sqrt(sigma^2 + e^2)`` with ``e`` the pixel error,
    so its square is the Geman-McClure penalty: quadratic for small errors,
    bounded by ``c * sigma^2`` for outliers and left/right swaps.  Numeric
    observations skip missing keypoints; symbolic ones (the inputs of a
    reusable problem) keep them with their residual zeroed by ``c = 0``.
    """
    res = []
    for (x, y, z), (u0, v0, c) in zip(points3d, observed):
        symbolic_c = is_symbolic(c)
        if not symbolic_c and c <= 0:
            continue
        ops = ops_for(x, y, z, c, sigma)
        u, v = project_xy(K, x, y, z)
        e = ops.sqrt((u - u0) ** 2 + (v - v0) ** 2 + TINY)
        res.append((ops.sqrt(c) if symbolic_c else np.sqrt(c)) * sigma * e / ops.sqrt(sigma**2 + e**2))
    return res


def outside_residual(u, v, lookup, sigma=None):
    """The distance (pixels) outside the allowed region at pixels ``(u,
    v)``: ``lookup(u, v)`` interpolates an outside-distance map (0 inside
    the region), numbers or CasADi.  With ``sigma`` the distance ``d``
    becomes the Geman-McClure residual ``sigma * d / sqrt(sigma^2 + d^2)``:
    a sample a few pixels out costs as before, one far outside (where the
    mask lost a chunk of the body) costs at most ``sigma^2`` and no longer
    drags the model off its keypoints."""
    d = lookup(u, v)
    if sigma is None:
        return d
    ops = ops_for(d)
    return sigma * d / ops.sqrt(sigma**2 + d * d)


def silhouette_residuals(samples, K, lookup, sigma=None):
    """The :func:`outside_residual` of each projected sample (numbers; a
    problem evaluates the same formula a sample at a time, see
    :mod:`sqfit.fit.pointwise`)."""
    us, vs = sample_projections(samples, K)
    return list(np.ravel(outside_residual(np.asarray(us, float), np.asarray(vs, float), lookup, sigma)))


def sample_projections(samples, K):
    """Pixel coordinates of surface samples (a list of (x, y, z) arrays or
    expressions): two flat lists ``(us, vs)``."""
    us, vs = [], []
    for x, y, z in samples:
        u, v = project_xy(K, x, y, z)
        us += flat([u])
        vs += flat([v])
    return us, vs


def soft_coverage(U, V, px, py, tau):
    """The coverage residual of one observed contour point ``(px, py)``: the
    soft-minimum distance (pixels), ``-tau log sum exp(-d / tau)``, to the
    projected model samples ``(U, V)`` (vectors of numbers or one CasADi
    column each), floored at 0 (a point with samples all around it is
    covered)."""
    ops = ops_for(U, px)
    d = ops.sqrt((U - px) ** 2 + (V - py) ** 2 + 1e-6)
    # the soft minimum falls below the nearest distance where many samples
    # are near (down to -tau log n): a covered point costs 0
    return ops.maximum(-tau * ops.log(ops.total(ops.exp(-d / tau)) + 1e-30), 0.0)


def coverage_residuals(contour, samples, K, tau, valid=None):
    """Coverage, the other side of the silhouette: the :func:`soft_coverage`
    of each observed contour point (x, y) by the projected samples.  A model
    too small or too far for its mask leaves contour points uncovered.
    ``valid`` (0 or 1 per point) multiplies each residual: the padding of a
    fixed-size input."""
    us, vs = sample_projections(samples, K)
    if is_symbolic(*us):
        import casadi as ca

        U, V = ca.vertcat(*us), ca.vertcat(*vs)
    else:
        U, V = np.asarray(us, float), np.asarray(vs, float)
    res = [soft_coverage(U, V, px, py, tau) for px, py in contour]
    return res if valid is None else [r * c for r, c in zip(res, valid)]


def pose_prior_residuals(values, names, mean, std):
    """``(value - mean) / std`` for each named joint angle (radians)."""
    return [(values[n] - m) / s for n, m, s in zip(names, mean, std)]


def part_prior_residuals(states, limits, estimates):
    """Each leaf's state toward an estimate: ``((q - lo) / (hi - lo) - u) /
    s`` for the state ``q``, its joint limits ``(lo, hi)`` and the estimate
    ``(u, s)``, a fraction of the range and its spread."""
    return [((q - lo) / (hi - lo) - u) / s for q, (lo, hi), (u, s) in zip(states, limits, estimates)]


def scale_prior_residuals(log_scales, aspect_share=1.0):
    """Log scale factors toward 1 (the template's real-world size), split
    into the overall size (their mean, ``sqrt(n)`` times it) and the
    proportions (each less the mean, ``sqrt(aspect_share)`` times it),
    whose squares sum to ``sum(log_scales^2)`` at ``aspect_share`` 1 (where
    the log scales themselves are returned).  Below 1 the proportions, which
    the silhouette shows, are freer than the size, which trades against the
    depth."""
    if aspect_share == 1.0:
        return list(log_scales)
    n = len(log_scales)
    mean = sum(log_scales) / n
    w = math.sqrt(aspect_share)
    return [math.sqrt(n) * mean] + [w * (v - mean) for v in log_scales]


def level_residuals(R):
    """Level camera: the image-x component of the model's up axis ``R e_y``
    (zero when the camera has no roll, as for most photographs; the camera
    frame has x right, y down)."""
    ops = ops_for(R)
    return [ops.entry(R, 0, 1)]


def shared_up_residuals(R_a, R_b):
    """Two models standing on one floor share the world's up direction:
    ``R_a e_y - R_b e_y`` (three residuals, about the sine of the angle
    between the two up axes)."""
    ops = ops_for(R_a, R_b)
    return up_residuals(R_a, [ops.entry(R_b, k, 1) for k in range(3)])


def up_residuals(R, up):
    """A model's up axis toward the direction ``up`` (unit, camera frame):
    ``R e_y - up``, three residuals whose squares sum to ``2 - 2 cos`` of
    the angle between the two."""
    ops = ops_for(R)
    return [ops.entry(R, k, 1) - up[k] for k in range(3)]


def hoi_residuals(kp3d, centres, R_obj, expected, gate):
    """The paper's HOI term: ``1 - cos(v_ij, v_hat_ij)`` with ``v_ij`` from
    human keypoint i to object part centre j, ``v_hat`` the expected direction
    in the object's frame (rotated by ``R_obj``), for the pairs with
    ``gate[i, j] > 0`` (pairs that are close in the category's training
    statistics)."""
    res = []
    for i, p in enumerate(kp3d):
        for j, c in enumerate(centres):
            g = gate[i][j]
            if g <= 0:
                continue
            e = expected[i][j]
            ops = ops_for(p[0], c[0], R_obj)
            vx, vy, vz = c[0] - p[0], c[1] - p[1], c[2] - p[2]
            ex = ops.entry(R_obj, 0, 0) * e[0] + ops.entry(R_obj, 0, 1) * e[1] + ops.entry(R_obj, 0, 2) * e[2]
            ey = ops.entry(R_obj, 1, 0) * e[0] + ops.entry(R_obj, 1, 1) * e[1] + ops.entry(R_obj, 1, 2) * e[2]
            ez = ops.entry(R_obj, 2, 0) * e[0] + ops.entry(R_obj, 2, 1) * e[1] + ops.entry(R_obj, 2, 2) * e[2]
            n = ops.sqrt(vx * vx + vy * vy + vz * vz + TINY)
            res.append(np.sqrt(g) * (1.0 - (vx * ex + vy * ey + vz * ez) / n))
    return res


def penetration_depth(point, size, eps, t, R):
    """Depth (metres) of ``point`` (x, y, z: numbers, arrays or CasADi)
    inside one primitive: ``max(0, |x| (F^(-e1/2) - 1))``, the distance from
    the point out to the surface along the ray from the primitive's centre
    (bounded by the primitive's size), from the superquadric's own implicit
    function (no voxels, no SDF)."""
    local = sq.world_to_local(point, t, R)
    ops = ops_for(*local, size, t)
    F = sq.inside_outside_local(local, size, eps)
    r = ops.sqrt(local[0] ** 2 + local[1] ** 2 + local[2] ** 2 + TINY)
    e1 = ops.param(eps, 0)
    cap = ops.param(size, 0) + ops.param(size, 1) + ops.param(size, 2)
    return ops.minimum(ops.maximum(0.0, r * (F ** (-e1 / 2.0) - 1.0)), cap)


def interpenetration_residuals(samples, raw_other):
    """The :func:`penetration_depth` of every sample in every primitive of
    the other model, for each sample set of ``samples`` and each primitive
    of ``raw_other`` in turn."""
    res = []
    for xyz in samples:
        pts = list(xyz) if is_symbolic(*xyz) else np.stack([np.asarray(c, float) for c in xyz], axis=-1)
        for size, eps, t, R in raw_other.values():
            res += flat([penetration_depth(pts, size, eps, t, R)])
    return res


#: Entries of :func:`primitive_vector`: size (3), exponents (2), centre (3), rotation (9, row-major).
PRIMITIVE_VECTOR = 17


def primitive_vector(size, eps, t, R):
    """A posed primitive as a flat list of :data:`PRIMITIVE_VECTOR` entries
    (numbers or CasADi scalars)."""
    ops = ops_for(size, eps, t, R)
    return ([ops.param(size, i) for i in range(3)] + [ops.param(eps, i) for i in range(2)]
            + [ops.param(t, i) for i in range(3)] + [ops.entry(R, i, j) for i in range(3) for j in range(3)])


def primitive_from_vector(v):
    """``(size, eps, t, R)`` of a :func:`primitive_vector` ``v``."""
    ops = ops_for(v)
    return v[0:3], v[3:5], v[5:8], ops.matrix3([v[8 + k] for k in range(9)])


def surface_weights(points, raw, tau):
    """Per point, ``sum exp(-d / tau)`` over the primitives of ``raw`` of its
    EMS radial distances ``d`` (numeric points: all at once per primitive;
    CasADi points: one at a time): what :func:`soft_min_distances` and
    :func:`soft_min_distance` take, computed once for both."""
    def weights(pts):
        acc = None
        for size, eps, t, R in raw.values():
            d = sq.radial_distance(pts, size, eps, t, R)
            e = ops_for(d).exp(-d / tau)
            acc = e if acc is None else acc + e
        return acc

    if any(is_symbolic(*p) for p in points):
        return [weights(list(p)) for p in points]
    return flat([weights(np.asarray(points, float).reshape(-1, 3))])


def soft_min_distances(weights, tau):
    """Each point's soft-minimum distance ``-tau log w`` from its
    :func:`surface_weights` ``w``."""
    return [-tau * ops_for(w).log(w + 1e-200) for w in weights]


def soft_min_distance(weights, tau):
    """The soft minimum over all the points of :func:`soft_min_distances`:
    ``-tau log sum w``."""
    total = weights[0]
    for x in weights[1:]:
        total = total + x
    return -tau * ops_for(total).log(total + 1e-200)


def contact_distances(points, raw, tau):
    """The soft-minimum distance (metres) from each of ``points`` to the
    surface of the nearest primitive of ``raw`` ``{name: (size, eps, t,
    R)}``: ``-tau log sum exp(-d / tau)`` over the primitives of the EMS
    radial distance ``d`` (along the ray through a primitive's centre, from
    the superquadric's own implicit function), smooth for CasADi (at most
    14 m, so an object far from a hand cannot overflow)."""
    return soft_min_distances(surface_weights(points, raw, tau), tau)


def contact_distance(points, raw, tau):
    """The soft minimum over all of ``points`` (the wrists) of
    :func:`contact_distances`: the nearest point's distance to the object."""
    return soft_min_distance(surface_weights(points, raw, tau), tau)


def quadrature(a, b):
    """``sqrt(a^2 + b^2)`` (numbers or CasADi): two independent
    uncertainties together."""
    ops = ops_for(a, b)
    return ops.sqrt(a**2 + b**2)


def contact_residuals(d, sigma):
    """Contact: the :func:`contact_distance` ``d`` (metres) of the wrists to
    the object as one normalised Geman-McClure residual ``d / sqrt(sigma^2 +
    d^2)`` in [0, 1): about ``d / sigma`` for a hand near the object,
    bounded by 1 for a scene where nobody touches it."""
    ops = ops_for(d)
    return [d / ops.sqrt(sigma**2 + d**2)]


def handle_residuals(handles, K, wrist, sigma):
    """Hand on the handle: the soft-minimum pixel distance ``d`` from a
    detected wrist ``(u, v)`` to the projections through ``K`` of the
    moving parts' handle points ``handles`` (a list of (x, y, z)), as one
    normalised Geman-McClure residual ``d / sqrt(sigma^2 + d^2)`` in [0, 1).
    The soft minimum, ``-tau log sum exp(-d_j / tau)`` at ``tau = sigma / 4``,
    lets the hand choose its part; with one handle it is that distance."""
    tau = 0.25 * sigma
    ds = []
    for x, y, z in handles:
        ops = ops_for(x, y, z, *wrist, sigma)
        u, v = project_xy(K, x, y, z)
        ds.append(ops.sqrt((u - wrist[0]) ** 2 + (v - wrist[1]) ** 2 + TINY))
    if len(ds) == 1:
        d = ds[0]
    else:
        w = ops.exp(-ds[0] / tau)
        for dj in ds[1:]:
            w = w + ops.exp(-dj / tau)
        d = -tau * ops.log(w + 1e-200)
    return [d / ops.sqrt(sigma**2 + d**2)]


def gated_residuals(residuals, gate):
    """``sqrt(gate) * r`` for each residual: a term at the weight of a
    probability (numbers or CasADi)."""
    ops = ops_for(gate, *residuals)
    return [ops.sqrt(gate) * r for r in residuals]


def reach_residuals(d, reach, scale):
    """Reach: ``max(0, d - reach) / scale`` for a :func:`contact_distance`
    ``d`` (metres).  Where the contact term is bounded (it tolerates a scene
    with no touch), this one is not: an object of a contact category placed
    metres from both hands (a small mask read as a large object far away)
    pays for every metre."""
    ops = ops_for(d)
    return [ops.maximum(d - reach, 0.0) / scale]


def hands_front_residuals(wrist, shoulders, forward, margin, scale):
    """A touching hand in front of the body: ``max(0, margin - (w - c) . f)
    / scale``, ``w`` the wrist, ``c`` the midpoint of the two ``shoulders``
    and ``f`` the body's forward axis (three numbers or CasADi expressions
    each; metres).  Zero for a wrist ``margin`` or more in front of the
    shoulders' plane.  A keypoint fixes the wrist in the image but not
    whether the arm reaches forward or back; a hand on an object is in front
    of the body."""
    ops = ops_for(*wrist, *shoulders[0], *shoulders[1], *forward)
    ahead = sum((wrist[k] - 0.5 * (shoulders[0][k] + shoulders[1][k])) * forward[k] for k in range(3))
    return [ops.maximum(margin - ahead, 0.0) / scale]


def floor_residuals(t_object, up_human, up_object, floor_point, expected_height):
    """Floor: the height (metres) of the object's root ``t_object`` above the
    floor through ``floor_point`` (under the person's feet), less the height
    it stands at, ``expected_height``.  Both models stand on that floor, so
    its normal is the mean of the person's and the object's up axes (three
    numbers or CasADi expressions each)."""
    ops = ops_for(*t_object, *up_human, *up_object, *floor_point)
    n = [up_human[k] + up_object[k] for k in range(3)]
    norm = ops.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + TINY)
    h = sum((t_object[k] - floor_point[k]) * n[k] for k in range(3)) / norm
    return [h - expected_height]


def below_floor_residuals(samples, up, floor_point, margin):
    """How far each surface sample lies below the floor, beyond ``margin``
    (metres): ``max(0, -(p - floor_point) . up - margin)`` over the points
    ``p`` of ``samples`` (one (x, y, z) set per primitive: arrays or CasADi),
    the floor through ``floor_point`` with the normal ``up``; each over the
    square root of the number of samples, so that the sum of squares is
    their mean square.  Zero for an object on or above the floor."""
    n = sum(len(flat([xs])) for xs, _, _ in samples)
    res = []
    for xs, ys, zs in samples:
        ops = ops_for(xs, ys, zs, *up, *floor_point)
        h = (xs - floor_point[0]) * up[0] + (ys - floor_point[1]) * up[1] + (zs - floor_point[2]) * up[2]
        res += flat([ops.maximum(0.0, -h - margin) / math.sqrt(n)])
    return res


def object_part_centres(template, values):
    """Posed centres of the object's parts (the paper's object keypoints)."""
    return [tuple(object_point(template, values, p.name, p.translation)[k] for k in range(3))
            for p in template.parts]
