"""FitResult: what a fit returns, its JSON form, export and pictures."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..geometry.rotations import matrix_from_axis_angle, quaternion_from_matrix


@dataclass
class FitResult:
    """The outcome of :func:`sqfit.fit`.

    Attributes
    ----------
    category, variant : str
    human, object : PosedModel or None
        The posed models (:class:`~sqfit.templates.template.PosedModel`), None
        when the image had no such evidence or the fit failed.
    success : bool
        False with the reason in ``message`` when a stage diverged.
    message : str
    terms : dict
        The final value of each term, ``"<stage>/<term>"``.
    stages : dict
        Per stage: evaluations, seconds, success and message.
    id : str or None
    image : (H, W, 3) uint8 or None
    camera : Camera or None
    posterior : Posterior or None
        Set by :func:`sqfit.sample`; the JSON form keeps its summary (modes,
        flip probability, credible intervals, effective sample sizes), not
        its chain.
    observations, options
        The checked inputs and the options of the fit (what
        :func:`sqfit.sample` needs); not part of the JSON form.

    Examples
    --------
    A result's JSON form is the ground truth's record format and reads back:

    >>> import json
    >>> r = FitResult(category="laptop", variant="full", success=False, message="no evidence")
    >>> d = r.to_dict()
    >>> d["success"], d["object"], FitResult.from_dict(json.loads(json.dumps(d))).message
    (False, None, 'no evidence')
    """

    category: str
    variant: str
    human: object = None
    object: object = None
    success: bool = True
    message: str = ""
    terms: dict = field(default_factory=dict)
    stages: dict = field(default_factory=dict)
    id: str | None = None
    image: np.ndarray | None = None
    camera: object = None
    posterior: object = None
    observations: object = field(default=None, repr=False)
    options: object = field(default=None, repr=False)

    @property
    def part_states(self) -> dict:
        return self.object.template.part_states(self.object.params) if self.object is not None else {}

    @property
    def up(self):
        """The scene's up axis (3,) in the camera frame: a floor-standing
        object's (a crouching person's pelvis is tilted), else the fitted
        person's, else the object's, else None."""
        from .terms.priors import stands_on_floor

        standing = self.object if self.object is not None and stands_on_floor(self.object.template) else None
        for m in (standing, self.human, self.object):
            if m is not None:
                return matrix_from_axis_angle([m.params[f"rot_{a}"].value for a in "xyz"]) @ np.array([0.0, 1.0, 0.0])
        return None

    @property
    def seconds(self) -> float:
        return float(sum(s.get("seconds", 0.0) for s in self.stages.values()))

    def _model_dict(self, m, kind):
        if m is None:
            return None
        d = {"primitives": m.records(), "parameters": {p.name: p.value for p in m.params}}
        if kind == "object":
            R = matrix_from_axis_angle([m.params[f"rot_{a}"].value for a in "xyz"])
            d.update(part_states=self.part_states, rotation=quaternion_from_matrix(R).tolist(),
                     translation=[m.params[f"t{a}"].value for a in "xyz"],
                     joint_types={p.name: p.joint.type for p in m.template.leaves})
        return d

    @property
    def regression(self):
        """The feature regressor's estimate the object stage started from
        (:class:`sqfit.regressor.Regression`), or None."""
        d = self.stages.get("object", {}).get("regression")
        if d is None:
            return None
        from ..regressor import Regression

        return Regression.from_dict(d)

    @property
    def posture(self):
        """The pose prior's posture the human's fit kept (a name of
        :func:`sqfit.templates.postures.load_postures`), or None when the
        person was not fitted."""
        return self.stages.get("human", {}).get("posture") if self.human is not None else None

    @property
    def contact(self):
        """The probability that each hand touches the object, ``{"left": p,
        "right": p, "gaps": {...}, "from": {...}}`` (:mod:`sqfit.fit.contact`;
        "from" names the keypoint each hand was judged by, the wrist or, for a
        missing wrist, the elbow; 0.5 and None for a hand with neither, or
        when no wrist was detected), or None when the object stage did not run."""
        return self.stages.get("object", {}).get("contact")

    def to_dict(self) -> dict:
        """The gt.json keys (category, human.primitives, object.primitives,
        object.part_states, object.rotation) plus id, variant, success,
        message, terms and seconds."""
        d = {
            "id": self.id,
            "category": self.category,
            "variant": self.variant,
            "success": bool(self.success),
            "message": self.message,
            "human": self._model_dict(self.human, "human"),
            "object": self._model_dict(self.object, "object"),
            "terms": {k: float(v) for k, v in self.terms.items()},
            "seconds": self.seconds,
            "stages": self.stages,
        }
        if self.camera is not None:
            d["camera"] = self.camera.to_dict()
        if self.posterior is not None:
            d["posterior"] = self.posterior.to_dict()
        return d

    def to_json(self, path=None) -> str:
        s = json.dumps(self.to_dict(), indent=1)
        if path is not None:
            Path(path).write_text(s + "\n")
        return s

    @classmethod
    def from_dict(cls, d: dict) -> "FitResult":
        """Rebuild a result (posed models from the named parameters)."""
        from ..geometry.camera import Camera
        from ..posterior.posterior import Posterior
        from ..templates.template import load_template

        def model(md, name):
            if not md:
                return None
            t = load_template(name)
            return t.pose(t.parameters_at(md["parameters"]))

        return cls(category=d["category"], variant=d.get("variant", "full"),
                   human=model(d.get("human"), "human"), object=model(d.get("object"), d["category"]),
                   success=bool(d.get("success", True)), message=d.get("message", ""),
                   terms=dict(d.get("terms", {})), stages=dict(d.get("stages", {})), id=d.get("id"),
                   camera=Camera.from_dict(d["camera"]) if d.get("camera") else None,
                   posterior=Posterior.from_dict(d["posterior"]) if d.get("posterior") else None)

    # output ----------------------------------------------------------------------
    def export(self, path) -> Path:
        """Write the fitted human and object as GLB, OBJ or PLY (named parts)."""
        import trimesh

        from ..templates.export import export_scene

        scene = trimesh.Scene()
        for m in (self.human, self.object):
            if m is not None:
                sub = m.to_trimesh()
                for node in sub.graph.nodes_geometry:
                    T, g = sub.graph[node]
                    scene.add_geometry(sub.geometry[g], node_name=node, geom_name=node, transform=T)
        return export_scene(scene, path)

    def overlay(self, image=None, alpha=0.55, views=True, size=256) -> np.ndarray:
        """A picture of the fit (uint8 RGB).

        Parameters
        ----------
        image : (H, W, 3) uint8, optional
            The photo (default: the fitted one).
        alpha : float
            Opacity of the models over the photo.
        views : bool
            True: three labelled panels, ``size`` px high: the fit over the
            photo, the scene from the side and from above, about the fitted
            person's up axis (depth, posture and contact errors show only
            there; the red dot is the photo's camera, when in view).  False: the photo with the models over it, at its size.
        size : int
            Panel height in pixels (``views=True``).
        """
        from ..render.pictures import fit_views, overlay_records

        img = self.image if image is None else image
        if img is None or self.camera is None:
            raise ValueError("overlay needs the image and camera (pass image=...)")
        records = {k: m.records() for k, m in (("human", self.human), ("object", self.object)) if m is not None}
        if views:
            return fit_views(img, self.camera, records, size, alpha, up=self.up)
        return overlay_records(img, self.camera, records, alpha) if records else np.asarray(img).copy()

    def _repr_html_(self) -> str:
        import base64

        import cv2

        rows = "".join(f"<tr><td>{k}</td><td>{v:.4g}</td></tr>" for k, v in self.terms.items())
        states = ", ".join(f"{k} = {v:.3f}" for k, v in self.part_states.items())
        img = ""
        if self.image is not None and self.camera is not None:
            ok, buf = cv2.imencode(".png", self.overlay()[:, :, ::-1])
            if ok:
                img = f'<img src="data:image/png;base64,{base64.b64encode(buf).decode()}"/>'
        status = "success" if self.success else f"failed: {self.message}"
        return (f"<div><b>sqfit FitResult</b> {self.category} ({self.variant}), {status}, "
                f"{self.seconds:.2f} s<br>part states: {states}<br>{img}"
                f"<table><tr><th>term</th><th>value</th></tr>{rows}</table></div>")

    def __repr__(self) -> str:
        return (f"FitResult({self.category!r}, variant={self.variant!r}, success={self.success}, "
                f"part_states={ {k: round(v, 3) for k, v in self.part_states.items()} }, "
                f"seconds={self.seconds:.2f})")
