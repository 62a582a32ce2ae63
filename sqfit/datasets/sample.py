"""The embedded sample dataset (2 train + 2 test scenes per category at
128 px), regenerable with::

    sqfit synth data/sample --per-category 4 --seed 7 --size 128 --train-fraction 0.5 --overwrite
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_REPO_DATA = Path(__file__).resolve().parents[2] / "data" / "sample"


def sample_path() -> Path:
    """Folder of the embedded sample: the repository's data/sample in a
    checkout, the installed copy otherwise."""
    if (_REPO_DATA / "dataset.json").exists():
        return _REPO_DATA
    try:
        p = Path(str(resources.files("sqfit._sample").joinpath("sample")))
    except ModuleNotFoundError:
        p = None
    if p is None or not (p / "dataset.json").exists():
        raise FileNotFoundError("the embedded sample is not installed (expected data/sample or sqfit._sample)")
    return p
