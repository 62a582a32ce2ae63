"""Every weight and setting of a fit, in one documented place."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

VARIANTS = ("full", "mask_only", "rigid", "no_iuv", "no_hoi", "obj_kp", "oracle_parts")


@dataclass(frozen=True)
class Weights:
    """Weights of the terms (each term's residuals are multiplied by the
    square root of its weight; the objective is their sum of squares)."""

    keypoints: float = 1.0  # human 2D keypoints, Geman-McClure, per pixel at 256 px
    keypoint_sigma_px: float = 8.0  # Geman-McClure scale at 256 px (scales with the image)
    human_silhouette: float = 0.05  # human samples outside human | object masks, per pixel at 256 px
    silhouette_sigma_px: float = 8.0  # Geman-McClure scale of the silhouette distances at 256 px
    human_coverage: float = 0.2  # human mask contour points away from the model, per pixel at 256 px
    human_pose_prior: float = 2.0  # joint angles toward the relaxed pose, per radian
    object_silhouette: float = 0.05  # object samples outside object | human masks, per pixel at 256 px
    object_coverage: float = 1.0  # object mask not covered (search loss only)
    parts: float = 1.0  # part-mask disagreement (given part masks or the IUV proxy)
    object_keypoints: float = 0.0  # only with variant obj_kp: object part centres to 2D points
    scale_prior: float = 4.0  # (log scale)^2 toward the template's real-world size
    hoi: float = 2.0  # 1 - cos between keypoint->part-centre vectors and the expected ones
    interpenetration: float = 50.0  # depth of human samples inside the object and back, metres
    contact: float = 0.5  # object search: a wrist near the object's surface (contact categories), in [0, 1),
    # and the reach term with it, per (0.2 m beyond 0.5 m from both wrists)^2
    contact_joint: float = 45.0  # joint stage: the same (normalised Geman-McClure, scale 0.3 m)
    reach_joint: float = 50.0  # joint stage: contact categories, per (0.2 m beyond 0.5 m from both wrists)^2
    floor: float = 2.0  # object search, floor-standing objects: root height above the person's floor, metres^2
    floor_joint: float = 20.0  # joint stage: the same (the floor moves with the person's root), metres^2
    level_camera: float = 300.0  # a level camera: image-x component of the human's (and a standing object's) up axis
    shared_up: float = 300.0  # joint stage, floor-standing objects: the human's and the object's up axes agree


@dataclass(frozen=True)
class FitOptions:
    """Settings of :func:`sqfit.fit`.  ``variant`` switches terms on or off
    as the paper's table and ablations do (see docs/fitting.md)."""

    variant: str = "full"
    weights: Weights = field(default_factory=Weights)
    yaw_hypotheses: int = 24  # object rotation hypotheses about the up axis
    elevation_hypotheses: tuple = (5.0, 25.0)  # camera elevations tried, degrees
    keep_hypotheses: int = 3  # refined fully
    search_evals: int = 150  # NLopt evaluations per kept hypothesis
    max_nfev: int = 40  # residual evaluations per CasADi least-squares solve (scipy's max_nfev)
    proxy_rounds: int = 2  # IUV proxy re-segmentations during the object stage
    human_flip: bool = True  # try the 180-degree flipped body orientation too
    joint_stage: bool = True  # refine human and object together after the object search

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")

    # which terms a variant uses -------------------------------------------------
    @property
    def use_parts(self) -> bool:
        return self.variant not in ("mask_only",)

    @property
    def use_iuv(self) -> bool:
        return self.variant not in ("mask_only", "no_iuv", "oracle_parts")

    @property
    def use_hoi(self) -> bool:
        return self.variant not in ("mask_only", "no_hoi")

    @property
    def rigid(self) -> bool:
        return self.variant == "rigid"

    @property
    def use_object_keypoints(self) -> bool:
        return self.variant == "obj_kp"

    def with_overrides(self, **kw) -> "FitOptions":
        """A copy with options or weights replaced (unknown names raise)."""
        wnames = {f.name for f in fields(Weights)}
        onames = {f.name for f in fields(FitOptions)}
        w = {k: v for k, v in kw.items() if k in wnames}
        o = {k: v for k, v in kw.items() if k in onames}
        bad = set(kw) - wnames - onames
        if bad:
            raise ValueError(f"unknown fit options {sorted(bad)}; options: {sorted(onames)}, weights: {sorted(wnames)}")
        out = replace(self, **o)
        return replace(out, weights=replace(out.weights, **w)) if w else out
