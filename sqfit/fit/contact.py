"""Contact as a decision from the image: a probability per hand that gates
the contact, reach and HOI terms (it does not come from the category).

The evidence is 2D: the distance of each detected wrist to the object mask,
in units of the person's height in the image (a hand is about a tenth of
it), read from the mask's outside-distance map.  A wrist on or beside the
mask is likely in contact, one a body length away is not.

A wrist the detector missed (confidence 0) while it found the other one
(hidden by the object, often, or by the person's own body) is judged from
its elbow: the elbow's gap less a forearm (``contact_forearm``, 0.146 of
the height, the Drillis-Contini segment proportion), on a logistic curve
twice as wide, as the hand may point anywhere from the elbow.  With every
wrist missing the keypoints say nothing of the hands, and a hand without
wrist or elbow is undecided too: probability 0.5, its terms at half weight.

The depth of the hand against the object's visible surface is not used: a
person standing in front of the object, with a hand over its mask in the
image, is taken for a person touching it, and a hand that touches the
object behind the person's back is missed.  The fit's own depths were
measured as that evidence (``benchmarks/contact_depth.py``) and told the
two apart worse than the 2D gaps alone.
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from ..templates.human import COCO17

HANDS = ("left", "right")
#: Interactions (template data) that operate a moving part by its handle:
#: the handle term ties a touching hand to a handle in these categories.
HANDLE_INTERACTIONS = ("pull_handle", "open_door", "squat")
_WRIST = {side: COCO17.index(f"{side}_wrist") for side in HANDS}
_ELBOW = {side: COCO17.index(f"{side}_elbow") for side in HANDS}
_SHOULDER = {side: COCO17.index(f"{side}_shoulder") for side in HANDS}
#: How many places :func:`mirrored_wrists` gives each wrist.
MIRRORS = 4


def mirrored_wrists(keypoints):
    """Where each wrist (left, right) would be with its arm mirrored in
    depth, (2, 4, 3) in the camera frame: as fitted, the forearm mirrored
    (the wrist's depth through the elbow's), the upper arm mirrored (the
    elbow's through the shoulder's, the forearm's depth step kept), and
    both.  Each stays on its own line of sight, so its pixel is kept; no
    image tells these apart, as a 2D keypoint gives a bone's length in
    depth but not its sign.  ``keypoints`` (17, 3), camera frame."""
    kp = np.asarray(keypoints, float).reshape(17, 3)
    out = np.zeros((2, MIRRORS, 3))
    for k, side in enumerate(HANDS):
        zs, ze, w = kp[_SHOULDER[side], 2], kp[_ELBOW[side], 2], kp[_WRIST[side]]
        depths = np.array([w[2], 2 * ze - w[2], w[2] + 2 * (zs - ze), 2 * zs - w[2]])
        out[k] = w[None, :] * (np.maximum(depths, 0.1 * w[2]) / w[2])[:, None]
    return out


def person_height_px(obs):
    """The person's height in pixels: the human mask's, or the keypoints'
    vertical extent (times 1.15 for the head and feet beyond them)."""
    m = obs.masks.get("human")
    if m is not None and m.any():
        ys = np.flatnonzero(m.any(axis=1))
        return float(ys[-1] - ys[0] + 1)
    kp = obs.keypoints
    ok = kp[:, 2] > 0 if kp is not None else np.zeros(0, bool)
    return float(1.15 * np.ptp(kp[ok, 1])) if np.count_nonzero(ok) >= 2 else float(max(obs.camera.height, 1))


def wrist_gaps(obs):
    """Per hand, the wrist's distance to the object mask over the person's
    height in pixels (0 on the mask), or None for a wrist not detected."""
    return _keypoint_gaps(obs, (_WRIST,))[0]


def _keypoint_gaps(obs, joints):
    """For each ``{side: keypoint index}`` of ``joints``, :func:`wrist_gaps`
    of those keypoints (one distance map for all)."""
    from ..observe.maps import outside_distance
    from .dense import bilinear

    kp, m = obs.keypoints, obs.masks.get("object")
    if kp is None or m is None or not m.any():
        return [{side: None for side in HANDS} for _ in joints]
    dist = outside_distance(m)
    height = max(person_height_px(obs), 1.0)
    out = []
    for joint in joints:
        out.append({})
        for side in HANDS:
            u, v, c = kp[joint[side]]
            out[-1][side] = None if c <= 0 else float(bilinear(dist, np.array([u]), np.array([v]))[0][0] / height)
    return out


def hand_gaps(obs, options):
    """``(gaps, sources)``: per hand the gap that decides its contact, the
    wrist's, or for a missing wrist when the other was found, its elbow's
    less ``contact_forearm`` (not below 0); the source names which
    (``"wrist"``, ``"elbow"`` or None: undecided)."""
    gaps, elbows = _keypoint_gaps(obs, (_WRIST, _ELBOW))
    sources = {side: "wrist" if gaps[side] is not None else None for side in HANDS}
    if any(g is not None for g in gaps.values()) and options.contact_forearm > 0:
        for side in HANDS:
            if gaps[side] is None and elbows[side] is not None:
                gaps[side], sources[side] = max(elbows[side] - options.contact_forearm, 0.0), "elbow"
    return gaps, sources


def contact_probabilities(obs, options):
    """``{"left": p, "right": p, "gaps": {...}, "from": {...}}``: the
    probability that each hand touches the object, ``1 / (1 + exp((gap -
    contact_gap) / scale))`` of its :func:`hand_gaps` gap, ``scale`` being
    ``contact_gap_scale`` for a wrist's gap and twice that for an elbow's;
    0.5 for a hand with neither."""
    gaps, sources = hand_gaps(obs, options)
    out = {}
    for side in HANDS:
        g, scale = gaps[side], options.contact_gap_scale * (2.0 if sources[side] == "elbow" else 1.0)
        out[side] = 0.5 if g is None else float(expit((options.contact_gap - g) / scale))
    out["gaps"], out["from"] = gaps, sources
    return out


def gate_values(probabilities):
    """The input ``contact_p`` of the terms: (left, right, either), either
    being the larger of the two (the HOI term's gate)."""
    p = [float(probabilities[side]) for side in HANDS]
    return np.array(p + [max(p)])


def handle_inputs(obs, options, probabilities):
    """The handle term's inputs: ``hand_wrists`` (2, 2), the detected wrists
    in pixels (left, right); ``hand_gates`` (2,), each hand's contact
    probability, 0 for a wrist not detected (1 for a detected one without
    ``contact_gating``); and ``hand_sigma`` (1,), the Geman-McClure scale in
    pixels, ``handle_sigma`` of the person's height."""
    kp = obs.keypoints
    wrists, gates = np.zeros((2, 2)), np.zeros(2)
    for k, side in enumerate(HANDS):
        u, v, c = kp[_WRIST[side]] if kp is not None else (0.0, 0.0, 0.0)
        if c > 0:
            wrists[k] = (u, v)
            gates[k] = float(probabilities[side]) if options.contact_gating else 1.0
    return {"hand_wrists": wrists, "hand_gates": gates,
            "hand_sigma": np.array([options.handle_sigma * max(person_height_px(obs), 1.0)])}
