"""The notebooks: committed without outputs, and they run (nbclient) on the
embedded sample."""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ("uncertainty_analysis.ipynb", "calibration.ipynb")
# what a test run sets after a notebook's "parameters" cell (as papermill
# would): the calibration notebook's 18 fits and posteriors take about four
# minutes, a quarter of the suite, and four of them exercise every cell; the
# uncertainty notebook's chains run 60 steps, just past the sampler's
# 50-step pilot, so that its modes still stop or go on as they would
OVERRIDES = {"calibration.ipynb": "SCENES = 4", "uncertainty_analysis.ipynb": "NSTEPS = 60"}


def _with_overrides(nb, name):
    if name not in OVERRIDES:
        return nb
    tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1, f"{name} needs one cell tagged 'parameters'"
    nb.cells.insert(tagged[0] + 1, nbformat.v4.new_code_cell(OVERRIDES[name]))
    return nb


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_committed_without_outputs(name):
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


def _text(cell):
    out = []
    for o in cell.get("outputs", []):
        out.append(o.get("text", "") if o.output_type == "stream" else str(o.get("data", {}).get("text/plain", "")))
    return "".join(out)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, tmp_path):
    nb = _with_overrides(nbformat.read(ROOT / "notebooks" / name, as_version=4), name)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors, errors
    text = "".join(_text(c) for c in nb.cells if c.cell_type == "code")
    images = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    assert images >= 2
    if name == "uncertainty_analysis.ipynb":
        assert text.count("flip probability") >= 2
    else:
        assert "in 90% interval" in text and "depth" in text
        assert 0 < text.count("  flip p ") <= 4  # one line per scene: the override held
