"""The object's stage: the search over rotation hypotheses on the fast
renderer, with the IUV proxy's rounds (stage ``object_search`` of
:data:`sqfit.fit.recipes.STAGES`)."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..geometry.camera import Camera, resized_intrinsics
from ..geometry.rotations import matrix_turning
from ..geometry.view import view_angles, view_rotation
from . import evidence, recipes
from .contact import HANDS, contact_probabilities, gate_values, handle_inputs
from .context import HumanPose, TermContext
from .evidence import conditions
from .failures import check_depth
from .problem import NumericInputs
from .scene import (floor_from_human, hoi_statistics, human_template, part_label_map, person_height_px,
                    person_prior_weight)
from .search import ObjectSearch, initial_translation, rotation_hypotheses, turned
from .terms import TERMS, sum_of_squares


def search_view(obs, max_px):
    """``obs`` seen at most ``max_px`` pixels on its longer side: the image,
    masks and camera scaled down together (the search's terms are fractions
    of the mask's area, so they do not need the full resolution)."""
    import cv2

    H, W = obs.image.shape[:2]
    if max(H, W) <= max_px:
        return obs
    w, h = max(1, round(W * max_px / max(H, W))), max(1, round(H * max_px / max(H, W)))
    sx, sy = w / W, h / H
    shrink = lambda m: cv2.resize(m.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA) > 0.5  # noqa: E731
    K = resized_intrinsics(obs.camera.K, sx, sy)
    masks = {k: m for k, m in ((k, shrink(m)) for k, m in obs.masks.items()) if m.any()}
    if "object" in obs.masks and "object" not in masks:  # too small to see at max_px: search at full size
        return obs
    parts = {k: shrink(m) for k, m in obs.parts.items()} if obs.parts else None
    return replace(obs, image=cv2.resize(obs.image, (w, h), interpolation=cv2.INTER_AREA), masks=masks,
                   parts=parts, camera=Camera(K, w, h), keypoints=_scaled_points(obs.keypoints, sx, sy),
                   object_keypoints=_scaled_points(obs.object_keypoints, sx, sy))


def _scaled_points(points, sx, sy):
    """2D detections ``(n, 2 or 3)`` in an image scaled by ``(sx, sy)``: pixel
    centres map as the camera's do, confidences are kept."""
    if points is None:
        return None
    out = np.array(points, float)
    out[:, 0] = sx * (out[:, 0] + 0.5) - 0.5
    out[:, 1] = sy * (out[:, 1] + 0.5) - 0.5
    return out


def make_search(t, obs, options, ph, regression=None):
    """The object search of stage object_search on this image."""
    stage = recipes.stage("object_search")
    given = obs.parts if (obs.parts and options.flags.parts) else None
    labels = part_label_map(t, given) if given else None
    holds = conditions(obs, options, t, ph is not None, labels, regression)
    uses = recipes.active_terms(stage, holds, options.weights)
    human = None
    if ph is not None:
        human = HumanPose(human_template(), ph.values(), floor_point=floor_from_human(ph)[0],
                          hand_local=evidence.hand_local(ph) if options.contact_mirrored_arms else None)
    search = ObjectSearch(t, obs.camera, obs.masks["object"], obs.masks.get("human"), options, uses, human,
                          hoi_statistics().get(t.name), labels)
    search.regression = regression
    search.contact = contact_probabilities(obs, options)
    search.inputs.values["contact_p"] = gate_values(search.contact)
    search.inputs.values.update(handle_inputs(obs, options, search.contact))
    search.inputs.values["K"] = obs.camera.K
    if any(u.term == "search_edges" for u in uses):
        search.inputs.values.update(edge_inputs(obs, options))
    if any(u.term == "search_shading" for u in uses):
        search.inputs.values.update(shading_inputs(obs, options))
    if regression is not None:
        search.inputs.values["regressor_parts"] = evidence.part_estimates(t, regression, options)
    return search


def shading_inputs(obs, options):
    """The shading term's inputs on this view of the image: a camera on a
    grid ``shading_step`` pixels coarser (at 256 px), the flat indices of
    its cells that lie whole inside the object mask and away from the human
    mask grown by ``shading_margin_px``, and their colours in [0, 1] with
    their squares, (n, 6)."""
    import cv2

    scale = max(obs.image.shape[:2]) / 256.0
    step = max(1, round(options.shading_step * scale))
    H, W = obs.image.shape[:2]
    w, h = -(-W // step), -(-H // step)
    valid = np.asarray(obs.masks["object"], bool)
    if "human" in obs.masks:
        k = 2 * max(1, round(options.shading_margin_px * scale)) + 1
        valid = valid & ~cv2.dilate(obs.masks["human"].astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    whole = cv2.resize(valid.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA) > 0.99
    colours = cv2.resize(obs.image.astype(np.float32) / 255.0, (w, h), interpolation=cv2.INTER_AREA)
    idx = np.flatnonzero(whole)
    c = colours.reshape(-1, 3)[idx].astype(float)
    camera = Camera(resized_intrinsics(obs.camera.K, w / W, h / H), w, h)
    return {"shading_camera": camera, "shading_index": idx, "shading_moments": np.hstack([c, c * c])}


def edge_inputs(obs, options):
    """The edge term's inputs on this view of the image: the lines inside
    the object mask (Canny edges, or dark lines with ``edge_detector =
    "dark_lines"``), the region looked in, the distance to the nearest
    line and the cap, scaled from 256 px; the maps are cropped to the
    region's bounding box (``edge_box``), where the term renders its seams."""
    from ..observe.maps import bounding_slices, dark_lines, interior_edges, interior_region, outside_distance

    scale = max(obs.image.shape[:2]) / 256.0
    margin = max(1, round(options.edge_margin_px * scale))
    if options.edge_detector == "dark_lines":
        interior = interior_region(obs.masks["object"], obs.masks.get("human"), margin)
        kernel = 2 * round(options.line_kernel_px * scale / 2 - 0.5) + 1  # odd
        edges = dark_lines(obs.image, interior, kernel, options.line_contrast)
    else:
        edges, interior = interior_edges(obs.image, obs.masks["object"], obs.masks.get("human"), margin,
                                         options.edge_thresholds)
    box = bounding_slices(interior, pad=1)  # the term looks only here (seams' neighbours included)
    return {"interior_edges": edges[box], "edge_interior": interior[box], "edge_box": box,
            "edge_distance": outside_distance(edges[box]), "edge_cap": options.edge_cap_px * scale}


def hypotheses(search, options, regression=None):
    """The rotation hypotheses and the vector each starts from (its
    translation set later): the blind grid of yaws and elevations, or with a
    :class:`~sqfit.regressor.Regression` its most probable yaws along the
    mask's ray at its elevation and the grid's, with its size and part
    states.  The camera's elevation over the fitted person's floor
    (:func:`person_elevation`) is tried too when it is far from all of
    these (a high or a low camera)."""
    sp = search.space
    elevations = [regression.elevation] if regression is not None else []
    elevations += list(np.radians(options.elevation_hypotheses))
    person = person_elevation(search) if options.person_elevation else None
    if person is not None and min(abs(person - e) for e in elevations) > np.radians(options.person_elevation_gap):
        elevations.append(person)
    resting = rest_rotations(search, options.rest_yaws, elevations)
    if regression is None:
        return [(R, sp.start(R, np.zeros(3)))
                for R in rotation_hypotheses(options.yaw_hypotheses, np.degrees(elevations)) + resting]
    upright = [view_rotation(theta, e, regression.ray)
               for theta in regression.hypothesis_yaws(options.regressor_mass, options.regressor_min_yaws)
               for e in elevations]
    return [(R, regression_vector(sp, regression, R)) for R in upright + resting]


def rest_rotations(search, n_yaw, elevations):
    """Rotations of the object lying at rest on each of its template's
    ``rest_faces`` (that face's direction turned onto the template's up
    axis), at ``n_yaw`` yaws about the up axis, seen along the object mask's
    ray from each of the ``elevations`` (radians); none for a template
    without rest faces, or when a hand likely holds it (a contact
    probability above ``rest_contact``; undecided hands are 0.5)."""
    t = search.t
    held = search.contact is not None and max(search.contact[s] for s in HANDS) > search.options.rest_contact
    if not t.rest_faces or n_yaw <= 0 or held:
        return []
    ray = search.mask_geometry[1]
    return [view_rotation(2 * np.pi * k / n_yaw, e, ray) @ matrix_turning(face, t.up)
            for face in t.rest_faces for e in elevations for k in range(n_yaw)]


def person_elevation(search):
    """The camera's elevation (radians) over the floor the fitted person
    stands on, seen along the object mask's ray: the elevation of an
    upright object there; None without a person."""
    if search.ctx.human is None:
        return None
    return float(view_angles(np.asarray(search.ctx.human.R, float), search.mask_geometry[1])[1])


def regression_vector(space, regression, R):
    """The search vector of rotation ``R`` with the regressor's size and
    part states (translation zero)."""
    z = space.start(R, np.zeros(3))
    z[6:9] = np.clip(regression.log_scale, space.lo[6:9], space.hi[6:9])
    for k, n in enumerate(space.leaves):
        if n not in space.held:
            z[9 + k] = regression.part_states[n]
    return z


def search_starts(search, options, regression=None):
    """Rotation hypotheses (:func:`hypotheses`), each at the depth where its
    silhouette's area matches the mask's, and also at the depth of the
    keypoint (a watched object) or wrist (a held one) nearest the mask;
    sorted by loss."""
    near = []
    active = {u.term for u in search.uses}
    for term, points in (("near", "keypoints"), ("contact", "wrists")):
        if term in active:
            c, ray, _ = search.mask_geometry
            pts = np.asarray(getattr(search.ctx.human, points), float)
            p = pts[np.argmin(np.linalg.norm(search.cam.project(pts) - c, axis=1))]
            near.append(ray * (p[2] / ray[2]))
    hyps = []
    for R, z0 in hypotheses(search, options, regression):
        for start in [initial_translation(search, R, z0), *near]:
            z = z0.copy()
            z[3:6] = start
            hyps.append((search.loss(z), z))
    hyps.sort(key=lambda a: a[0])
    return hyps


def coarse_fits(search, hyps, options):
    """The best ``coarse_hypotheses`` starts of ``hyps`` with their
    translation and size fitted (``search_coarse_evals`` each); returns
    ``(loss, z)`` sorted."""
    sp = search.space
    starts = hyps[: max(options.coarse_hypotheses, options.keep_hypotheses)]
    return sorted((search.optimise(z, sp.indices("translation", "depth", "log_scale"), options.search_coarse_evals,
                                   sp.steps(options.search_steps_coarse))[::-1] for _, z in starts), key=lambda a: a[0])


def scan_parts(search, z, states, loss=None):
    """``z`` with each moving part, one after the other, at the lowest-loss
    of ``states`` values spread evenly over its range (ends included), the
    rest held; ``z`` itself when ``states`` is 0 or nothing moves.  A local
    solver started at one state does not cross to a door swung the other
    way; this puts it in the basin first.  ``loss``: ``z``'s, when known."""
    sp = search.space
    z = np.array(z, float)
    joints = sp.indices("joints")
    if states == 0 or not joints:
        return z
    best = search.loss(z) if loss is None else loss
    for k in joints:
        for q in np.linspace(sp.lo[k], sp.hi[k], states):
            c = z.copy()
            c[k] = q
            v = search.loss(c)
            if v < best:
                best, z = v, c
    return z


def full_fits(search, candidates, options):
    """Each ``(loss, z)`` of ``candidates``, its parts scanned first
    (:func:`scan_parts`, ``part_scan_states``), refined over every parameter
    (``search_evals`` each); returns ``(refined sorted, full indices, steps)``."""
    sp = search.space
    full, steps = sp.indices("rotation", "translation", "depth", "log_scale", "joints"), sp.steps(options.search_steps)
    refined = sorted((search.optimise(scan_parts(search, z, options.part_scan_states, v), full, options.search_evals,
                                      steps)[::-1] for v, z in candidates), key=lambda a: a[0])
    return refined, full, steps


def refine(search, hyps, options):
    """The best hypotheses: translation and size first (:func:`coarse_fits`),
    then everything for the best ``keep_hypotheses`` (:func:`full_fits`).
    Returns ``(refined, full, steps)``, ``refined`` the ``(loss, z)`` sorted."""
    return full_fits(search, coarse_fits(search, hyps, options)[: options.keep_hypotheses], options)


def uses_proxy(search, options):
    """Whether the object search re-segments its mask with the IUV proxy:
    no part labels given, the variant's proxy on, rounds to run, leaves to
    label."""
    return (search.part_labels is None and options.flags.iuv and options.proxy_rounds > 0
            and bool(search.t.leaves))


def proxy_labels(search, z, edges, obs, options):
    """The IUV proxy's part labels of the object mask, seeded by the part
    layout that ``z`` renders (``edges``: ``observe.maps.image_edges`` of
    ``obs.image``)."""
    from ..observe.maps import iuv_proxy_labels

    return iuv_proxy_labels(edges, obs.masks["object"], search.render(z), erode_px=options.proxy_erode_px)


def proxy_rounds(search, refined, full, steps, obs, options):
    """The learned-free IUV proxy: segment the object mask along image edges,
    seeded by the best hypothesis' part layout, then refit the best two."""
    from ..observe.maps import image_edges

    edges = image_edges(obs.image)
    for _ in range(options.proxy_rounds):
        search.part_labels = proxy_labels(search, refined[0][1], edges, obs, options)
        cand = sorted((search.optimise(z, full, options.search_evals // 2, steps) for _, z in refined[:2]),
                      key=lambda a: a[1])
        refined = [(cand[0][1], cand[0][0])] + refined[1:]
    return refined


def regression_of(t, obs, options):
    """The regressor's estimate for stage object_search, or None when the
    fit does not use it."""
    if not options.uses_regressor:
        return None
    from ..regressor import predict

    return predict(obs, t.name, options.regressor_model or None)


def placed(search, regression):
    """Variant regressor_only: the regressor's estimate on the mask's ray at
    the depth where its silhouette's area matches the mask's; ``(loss, z)``."""
    R = regression.rotation
    z = regression_vector(search.space, regression, R)
    z[3:6] = initial_translation(search, R, z)
    return search.loss(z), z


def fit_object(t, obs, options, ph=None):
    """Stage object_search; returns ``(params, info, search)``."""
    t0 = time.perf_counter()
    options, person_weight = person_weighted(options, obs, ph)
    regression = regression_of(t, obs, options)
    obs = search_view(obs, options.search_max_px)
    search = make_search(t, obs, options, ph, regression)
    if not options.flags.optimise_object:
        best_v, best_z = placed(search, regression)
        return _finish(search, best_v, best_z, options, t0, 1, regression)
    hyps = search_starts(search, options, regression)
    refined, full, steps = refine(search, hyps, options)
    use_proxy = uses_proxy(search, options)
    if use_proxy:
        refined = proxy_rounds(search, refined, full, steps, obs, options)
    best_v, best_z = refined[0]
    turn = None
    if options.turn_check:
        best_v, best_z, turn = turn_check(search, best_v, best_z, obs, options)
    evidence = parts_evidence(search, best_z, obs, options)
    search.parts_held = bool(evidence and evidence["held"])
    if search.parts_held:
        best_v, best_z = hold_parts(search, best_z, steps, options)
    P, info, search = _finish(search, best_v, best_z, options, t0, len(hyps), regression)
    info["iuv_proxy"] = bool(use_proxy)
    if person_weight is not None:
        info["person_weight"] = person_weight
    if evidence is not None:
        info["part_evidence"] = evidence
    if turn is not None:
        info["turn"] = turn
    return P, info, search


def person_weighted(options, obs, ph):
    """``options`` with the search's weights of :data:`~sqfit.fit.recipes.PERSON_PLACED`
    scaled by :func:`~sqfit.fit.scene.person_prior_weight` of the fitted
    person ``ph``'s height in the image; returns ``(options, weight)``, the
    weight None without a person."""
    if ph is None:
        return options, None
    w = person_prior_weight(person_height_px(ph, obs.camera, obs.scale), options.person_prior_px)
    if w >= 1.0:
        return options, w
    return options.with_overrides(**{n: getattr(options.weights, n) * w for n in recipes.PERSON_PLACED}), w


def parts_evidence(search, z, obs, options):
    """Whether the image's edges support the part layout of the search's
    best ``z``: :func:`~sqfit.observe.maps.proxy_agreement`, the share of
    its rendered part labels that the IUV proxy seeded by them keeps.  A
    hypothesis whose part boundaries lie where the image has no seams (an
    object turned over or the wrong side up, often) loses more of its
    layout to the watershed; so does a right one whose seams are faint,
    which is why the gate is off by default (docs/results.md).
    Returns ``{"agreement": a, "held": a < part_evidence_min}``, or None
    when the gate is off (``part_evidence_min`` 0), the object has no moving
    parts, its parts are held anyway (variant rigid), its part labels are
    given (part masks) or already the proxy's (the default), or it renders
    nothing inside its mask."""
    from ..observe.maps import image_edges, proxy_agreement

    if (options.part_evidence_min <= 0 or search.space.rigid or not search.t.leaves
            or search.part_labels is not None):
        return None
    a = proxy_agreement(image_edges(obs.image), obs.masks["object"], search.render(z), options.proxy_erode_px)
    return None if a is None else {"agreement": a, "held": a < options.part_evidence_min}


def hold_parts(search, z, steps, options):
    """``z`` with its leaves at their common states, its rotation,
    translation and size refined again (``search_evals`` // 2); ``(loss, z)``."""
    sp = search.space
    z = np.array(z, float)
    z[9:] = [search.t.part(n).joint.common for n in sp.leaves]
    z, loss = search.optimise(z, sp.indices("rotation", "translation", "depth", "log_scale"),
                              options.search_evals // 2, steps)
    return loss, z


def turn_check(search, loss, z, obs, options):
    """The search's best ``(loss, z)`` against its twin turned half about the
    up axis (:func:`~sqfit.fit.search.turned`, refined over every
    parameter): the two have nearly the same silhouette, so the thin dark
    lines inside the object mask (the gaps between its parts,
    :func:`~sqfit.observe.maps.dark_lines`) decide.  The twin is kept when
    its rendered seams explain those lines better by more than
    ``turn_margin`` (the edge term's value on the lines) and its search
    loss is at most ``turn_tolerance`` above the best's.  Returns ``(loss,
    z, info)``; ``info`` has both seam scores and whether it turned."""
    lines = NumericInputs(edge_inputs(obs, replace(options, edge_detector="dark_lines")))
    if not lines.values["interior_edges"].any():
        return loss, z, {"seams": None, "turned": False}
    sp = search.space
    full = sp.indices("rotation", "translation", "depth", "log_scale", "joints")
    twin, twin_loss = search.optimise(turned(search, z), full, options.search_evals, sp.steps(options.search_steps))

    def seams(v):
        ctx = TermContext(options, search.t, None, None, search.pose(v))
        return float(sum_of_squares(TERMS["search_edges"](ctx, lines)))

    scores = [seams(z), seams(twin)]
    keep = scores[0] - scores[1] > options.turn_margin and twin_loss <= loss + options.turn_tolerance
    info = {"seams": scores, "turned": bool(keep)}
    return (twin_loss, twin, info) if keep else (loss, z, info)


def _finish(search, loss, z, options, t0, n_hypotheses, regression):
    P = search.space.to_params(z)
    check_depth(P, "object", options)
    info = {"evaluations": search.evals, "seconds": time.perf_counter() - t0, "success": True,
            "message": "", "hypotheses": n_hypotheses, "loss": float(loss)}
    if search.space.held and not search.space.rigid:
        info["unseen_hinges"] = sorted(search.space.held)  # held at their common states: no image shows them
    if regression is not None:
        info["regression"] = regression.to_dict()
    return P, info, search
