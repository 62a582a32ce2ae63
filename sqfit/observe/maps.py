"""Image evidence for the fit: distance transforms, mask contours, image
edges and the learned-free IUV proxy."""

from __future__ import annotations

import numpy as np

def outside_distance(mask):
    """Distance (pixels) from each pixel to the nearest pixel of ``mask``
    (0 inside it): the penalty for model points projecting outside."""
    import cv2

    m = np.asarray(mask, bool)
    if not m.any():
        return np.full(m.shape, float(max(m.shape)), np.float32)
    return cv2.distanceTransform((~m).astype(np.uint8), cv2.DIST_L2, 3).astype(np.float32)


def contour_points(mask, occluder=None, n=32, margin=3):
    """Up to ``n`` points (x, y) spread evenly along the outer contour of
    ``mask``, leaving out those within ``margin`` pixels of ``occluder``
    (there the contour may be the occluder's edge, not the mask's own)."""
    import cv2

    cs, _ = cv2.findContours(np.asarray(mask, np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cs:
        return np.zeros((0, 2))
    pts = np.vstack([c[:, 0, :] for c in cs]).astype(float)
    if occluder is not None and np.any(occluder):
        near = cv2.dilate(np.asarray(occluder, np.uint8), np.ones((2 * margin + 1,) * 2, np.uint8)).astype(bool)
        pts = pts[~near[pts[:, 1].astype(int), pts[:, 0].astype(int)]]
    if len(pts) > n:
        pts = pts[np.linspace(0, len(pts) - 1, n).astype(int)]
    return pts


def image_edges(image):
    """Edge strength in [0, 1] (H, W): Sobel gradient magnitude of the
    lightly smoothed grey image, the cue for seams between parts."""
    import cv2

    g = cv2.GaussianBlur(cv2.cvtColor(np.asarray(image, np.uint8), cv2.COLOR_RGB2GRAY), (3, 3), 0.8)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.sqrt(gx * gx + gy * gy)
    return mag / max(float(np.percentile(mag, 99)), 1e-6)


def iuv_proxy_labels(edges, object_mask, expected, erode_px=3):
    """The I channel of the learned-free IUV proxy.

    ``expected`` (H, W) int holds the part labels (>= 1, 0 elsewhere) that a
    pose hypothesis renders.  Each part's expected region, eroded so that its
    uncertain border is left open, seeds a watershed on the image's edge
    strength inside the observed object mask: the part boundaries move to the
    seams and colour edges actually seen in the image, while the template's
    expected layout decides which region is which part.  Returns labels
    (H, W) int (0 outside the object mask)."""
    import cv2
    from skimage.segmentation import watershed

    m = np.asarray(object_mask, bool)
    markers = np.zeros(m.shape, np.int32)
    k = np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8)
    for lab in np.unique(expected):
        if lab <= 0:
            continue
        region = cv2.erode(((expected == lab) & m).astype(np.uint8), k).astype(bool)
        if not region.any():
            region = (expected == lab) & m
        markers[region] = lab
    if markers.max() == 0:
        return np.zeros(m.shape, np.int32)
    return watershed(edges, markers, mask=m).astype(np.int32)


def proxy_agreement(edges, object_mask, layout, erode_px=3):
    """How much of a hypothesis' part layout the image's edges keep: the
    share of ``layout``'s labelled pixels (>= 1) inside ``object_mask``
    whose label the IUV proxy (:func:`iuv_proxy_labels` on ``edges``, seeded
    by ``layout``) leaves as it is; None without such pixels.  Near 1 when
    the image has seams where the layout has part boundaries, lower as the
    watershed moves them elsewhere (it moves a boundary at most
    ``erode_px`` pixels).

    >>> edges = np.zeros((20, 40)); edges[:, 20] = 1.0  # the image's seam
    >>> mask = np.ones((20, 40), bool)
    >>> split = lambda x: np.where(np.arange(40)[None, :] < x, 1, 2).repeat(20, 0)
    >>> proxy_agreement(edges, mask, split(20), 3), proxy_agreement(edges, mask, split(23), 3)
    (1.0, 0.95)
    """
    m = np.asarray(object_mask, bool)
    scored = m & (np.asarray(layout) > 0)
    if not scored.any():
        return None
    labels = iuv_proxy_labels(edges, m, layout, erode_px)
    return float(np.mean(labels[scored] == np.asarray(layout)[scored]))


def bounding_slices(mask, pad=0):
    """``(rows, cols)`` slices of the bounding box of ``mask``'s pixels grown
    by ``pad`` and clipped to the image (the first pixel for an empty mask).

    >>> m = np.zeros((5, 6), bool); m[1:3, 2] = True
    >>> bounding_slices(m, pad=1)
    (slice(0, 4, None), slice(1, 4, None))
    """
    m = np.asarray(mask, bool)
    if not m.any():
        return slice(0, 1), slice(0, 1)
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    return (slice(max(int(rows[0]) - pad, 0), min(int(rows[-1]) + pad + 1, m.shape[0])),
            slice(max(int(cols[0]) - pad, 0), min(int(cols[-1]) + pad + 1, m.shape[1])))


def interior_region(object_mask, human_mask, margin_px):
    """Where the object shows its own interior: the object mask eroded by
    ``margin_px`` and away (``margin_px``) from the human mask (may be
    None); near either outline an edge may be the outline's or the
    person's.  (H, W) bool."""
    import cv2

    k = np.ones((2 * margin_px + 1,) * 2, np.uint8)
    interior = cv2.erode(np.asarray(object_mask, np.uint8), k).astype(bool)
    if human_mask is not None:
        interior &= ~cv2.dilate(np.asarray(human_mask, np.uint8), k).astype(bool)
    return interior


def interior_edges(image, object_mask, human_mask, margin_px, thresholds):
    """The image's edges inside the object mask: Canny edges of each colour
    channel of the lightly smoothed image at ``thresholds`` (low, high), in
    the :func:`interior_region`.  These are the seams between parts, and
    the creases, that the object itself shows.  Returns ``(edges,
    interior)``, both (H, W) bool: the edges, and the region they were
    looked for in."""
    import cv2

    interior = interior_region(object_mask, human_mask, margin_px)
    blurred = cv2.GaussianBlur(np.asarray(image, np.uint8), (3, 3), 0.8)
    edges = np.zeros(interior.shape, bool)
    for c in range(blurred.shape[2]):  # a seam between parts of one grey can still differ in colour
        edges |= cv2.Canny(np.ascontiguousarray(blurred[:, :, c]), *thresholds).astype(bool)
    edges &= interior
    return edges, interior


def dark_line_strength(image, kernel_px):
    """How much darker each pixel is than its surroundings: the grey of the
    image's morphological closing (a disc of ``kernel_px`` pixels) less the
    pixel's grey, as a fraction of the closing (a black-hat relative to the
    local brightness), in [0, 1] (H, W) float32.  High on thin dark lines
    such as the gap between two parts; 0 on a step of brightness such as a
    crease between two faces of one part, which the closing keeps.

    >>> im = np.full((5, 7, 3), 200, np.uint8); im[:, 3] = 100
    >>> dark_line_strength(im, 5)[2].round(2).tolist()
    [0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    """
    import cv2

    grey = np.asarray(image, np.float32).mean(axis=2)
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (kernel_px, kernel_px))
    closed = cv2.morphologyEx(grey, cv2.MORPH_CLOSE, disc, borderType=cv2.BORDER_REPLICATE)
    return np.clip((closed - grey) / np.maximum(closed, 1.0), 0.0, 1.0)


def dark_lines(image, interior, kernel_px, contrast):
    """Thin dark lines of the image inside ``interior``: the pixels whose
    :func:`dark_line_strength` is above ``contrast``.  A gap between two
    parts (a door and its body, a lid and its base) is such a line; a
    crease between two faces of one part is a step of brightness, which the
    closing keeps, so it is not.  (H, W) bool.

    >>> im = np.full((9, 9, 3), 200, np.uint8); im[:, 4] = 100; im[:, 6:] = 50
    >>> sorted(set(np.nonzero(dark_lines(im, np.ones((9, 9), bool), 5, 0.15))[1].tolist()))
    [4]
    """
    return (dark_line_strength(image, kernel_px) > contrast) & np.asarray(interior, bool)


def part_seams(labels):
    """Pixels (H, W) bool where two different parts meet in a label image
    (labels >= 1, 0 for background): both pixels of each pair of
    4-neighbours with different non-zero labels."""
    lab = np.asarray(labels)
    out = np.zeros(lab.shape, bool)
    across = (lab[:, :-1] != lab[:, 1:]) & (lab[:, :-1] > 0) & (lab[:, 1:] > 0)
    out[:, :-1] |= across
    out[:, 1:] |= across
    down = (lab[:-1] != lab[1:]) & (lab[:-1] > 0) & (lab[1:] > 0)
    out[:-1] |= down
    out[1:] |= down
    return out


def region_variance_share(values, labels, moments=None):
    """The share of the variance of ``values`` (n, c) that the regions
    ``labels`` (n,) int leave unexplained: over the entries whose label is
    positive (the others are left out), the sum of squared deviations from
    each region's mean over those from their overall mean, in [0, 1] (1 for
    one region, constant values or fewer than two entries).  ``moments``
    may hold ``[values, values ** 2]`` (n, 2 c), computed once.

    >>> v = np.array([[0.0], [0.0], [1.0], [1.0], [5.0]])
    >>> region_variance_share(v, np.array([1, 1, 2, 2, 0])), region_variance_share(v, np.array([1, 1, 1, 1, 0]))
    (0.0, 1.0)
    """
    labels = np.asarray(labels)
    if moments is None:
        values = np.asarray(values, float).reshape(len(labels), -1)
        moments = np.hstack([values, values * values])
    k = moments.shape[1]
    nl = int(labels.max(initial=0)) + 1
    sums = np.bincount((labels[:, None] * k + np.arange(k)).ravel(), moments.ravel(), minlength=nl * k).reshape(nl, k)
    n = np.bincount(labels, minlength=nl).astype(float)
    sums, n = sums[1:], n[1:]
    seen = n.sum()
    if seen < 2:
        return 1.0
    s1, s2 = sums[:, : k // 2], sums[:, k // 2:]
    total = float(s2.sum() - (s1.sum(0) ** 2).sum() / seen)
    within = float(s2.sum() - (s1[n > 0] ** 2 / n[n > 0, None]).sum())
    return float(min(max(within / total, 0.0), 1.0)) if total > 1e-12 else 1.0


def capped_mean_distance(points, distance, cap):
    """The mean of ``distance`` (H, W) over the pixels ``points`` (H, W)
    bool, each capped at ``cap`` and divided by it (0 without points)."""
    d = distance[points]
    return float(np.minimum(d, cap).mean() / cap) if d.size else 0.0
