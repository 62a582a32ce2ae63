"""The stage table, the term registry and the house rules they keep."""

import ast
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

import sqfit
from sqfit.datasets.synth import make_scene
from sqfit.fit import FitOptions, Weights, assembly, evidence, joint, recipes
from sqfit.fit import object as object_stage
from sqfit.fit.api import check_inputs
from sqfit.fit.scene import hoi_statistics
from sqfit.fit.terms import TERMS

PACKAGE = Path(sqfit.__file__).parent


def test_every_row_of_the_table_names_a_term_a_weight_and_known_conditions():
    wnames = {f.name for f in fields(Weights)}
    onames = {f.name for f in fields(FitOptions)}
    for stage in recipes.STAGES:
        assert stage.budget in onames and stage.keypoints[1] in wnames
        assert set(stage.free) <= set(recipes.GROUPS) and set(stage.when) <= set(recipes.CONDITIONS)
        for use in stage.terms:
            assert use.term in TERMS, (stage.name, use.term)
            assert use.weight in wnames, (stage.name, use.weight)
            assert set(use.when) <= set(recipes.CONDITIONS), (stage.name, use.when)
            # numbers-only terms (the fast renderer) serve the search only
            assert not TERMS[use.term].numeric or stage.solver == "search"


def test_a_term_switched_off_by_its_weight_leaves_the_stage():
    stage = recipes.stage("joint")
    every = recipes.active_terms(stage, lambda c: True, Weights())
    fewer = recipes.active_terms(stage, lambda c: True, Weights(hoi=0.0))
    assert [u.term for u in every if u.term != "hoi"] == [u.term for u in fewer]
    assert "floor" not in [u.term for u in recipes.active_terms(stage, lambda c: c != "stands_on_floor", Weights())]


@pytest.mark.parametrize("category, index", [("refrigerator", 1), ("laptop", 1), ("big_scissors", 2)])
def test_the_search_and_the_joint_stage_score_shared_terms_alike(category, index):
    """At the same pose, every term the search and the joint stage share
    (the scale prior, the floor or the object above it, contact, reach and
    near) has one value, since both evaluate the same registered function."""
    s = make_scene(category, index, 77, 128)
    h, t = sqfit.load_template("human"), sqfit.load_template(category)
    H, P = h.parameters(), t.parameters()
    for k, v in s.gt["human"]["parameters"].items():
        H.set(k, v, clip=True)
    for k, v in s.gt["object"]["parameters"].items():
        P.set(k, v)
    if category == "big_scissors":  # scissors lying on the floor, sunk into it: above_floor is not zero
        P.set("ty", P["ty"].value + 0.3)
    for leaf in t.leaves:  # the search ties the leaves' size to the root's
        for a in ("sx", "sy", "sz"):
            P.set(f"{leaf.name}.{a}", P[f"{t.root.name}.{a}"].value)
    obs = check_inputs(s.image, s.masks, category, s.keypoints, s.camera)
    opts = FitOptions()
    search = object_stage.make_search(t, obs, opts, H)
    searched = search.loss_terms(search.space.from_params(P))
    stage = recipes.stage("joint")
    uses = recipes.active_terms(stage, evidence.conditions(obs, opts, t, True), opts.weights)
    Qo = assembly.free_params(P, {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz", *(f"{t.root.name}.{a}" for a in "sx sy sz".split())})
    Qh = assembly.free_params(H, {"rot_x", "rot_y", "rot_z", "tx", "ty", "tz"})
    prob = joint.joint_problem(h, Qh, t, Qo, uses, evidence.StageEvidence(obs, opts, stage, human=H),
                                  hoi_statistics()[category])
    joint_terms = prob.terms(np.r_[Qo.vector(), Qh.vector()])
    weight = {u.term: getattr(opts.weights, u.weight) for u in uses}
    shared = set(searched) & set(joint_terms) - {"search_silhouette", "search_coverage", "search_parts"}
    expected = {"refrigerator": {"scale_prior", "floor", "contact", "reach"}, "laptop": {"scale_prior", "near"},
                "big_scissors": {"scale_prior", "above_floor", "contact", "reach"}}[category]
    assert shared >= expected
    for k in shared:
        assert joint_terms[k] / weight[k] == pytest.approx(searched[k], rel=1e-9, abs=1e-12), k
    assert category != "big_scissors" or searched["above_floor"] > 1e-3


def _functions():
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            yield path, tree, node


def test_no_function_in_the_package_is_longer_than_80_lines():
    long = [f"{p.relative_to(PACKAGE)}:{n.name} ({n.end_lineno - n.lineno + 1})" for p, _, n in _functions()
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno >= 80]
    assert long == []


def test_no_module_imports_another_modules_private_names():
    bad = [f"{p.relative_to(PACKAGE)}: {a.name} from {n.module}" for p, _, n in _functions()
           if isinstance(n, ast.ImportFrom) for a in n.names if a.name.startswith("_") and a.name != "__version__"]
    assert bad == []


def test_the_fitting_page_shows_the_table_as_the_code_has_it():
    page = (PACKAGE.parent / "docs" / "fitting.md")
    if not page.exists():
        pytest.skip("docs/ is not next to the package (an installed copy)")
    assert recipes.describe() in page.read_text()
