"""The public API's docstrings, the README's example and the docs site."""

import doctest
import inspect
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest

import sqfit

ROOT = Path(__file__).resolve().parents[1]
PUBLIC = [n for n in sqfit.__all__ if n != "__version__"]


@pytest.mark.parametrize("name", PUBLIC)
def test_every_public_name_has_a_numpydoc_docstring_whose_examples_run(name):
    obj = getattr(sqfit, name)
    doc = inspect.getdoc(obj)
    assert doc and len(doc.splitlines()[0]) > 10, name
    if inspect.isfunction(obj):
        assert "Parameters\n----------" in doc or not inspect.signature(obj).parameters
        assert "Returns\n-------" in doc
    module = obj if isinstance(obj, types.ModuleType) else sys.modules[obj.__module__]
    tests = doctest.DocTestFinder(recurse=False).find(obj, name, globs=dict(vars(module)))
    assert sum(len(t.examples) for t in tests) > 0, f"{name} has no example"
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    for t in tests:
        runner.run(t)
    assert runner.summarize(verbose=False).failed == 0


def test_the_readme_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1 and len(blocks[0].strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {})
    assert (tmp_path / "laptop.glb").stat().st_size > 0


@pytest.mark.skipif(shutil.which("mkdocs") is None, reason="mkdocs is not installed (the docs extra)")
def test_the_docs_build_strictly(tmp_path):
    import os

    # the notebooks are run by tests/test_notebooks.py; here the site is built without running them
    env = {**os.environ, "SQFIT_DOCS_EXECUTE": "false"}
    r = subprocess.run(["mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")], cwd=ROOT,
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "index.html").exists()
    for name in ("uncertainty_analysis", "calibration"):
        assert (tmp_path / "site" / "notebooks" / name / "index.html").exists()
