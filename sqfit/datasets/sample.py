"""The embedded sample dataset (2 train + 2 test scenes per category at
128 px), shipped in the package as ``sqfit/datasets/embedded`` and
regenerable with::

    sqfit synth sqfit/datasets/embedded --per-category 4 --seed 7 --size 128 --train-fraction 0.5 --overwrite
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def sample_path() -> Path:
    """Folder of the embedded sample (a sqfit dataset with train and test
    splits)."""
    p = Path(str(resources.files("sqfit.datasets").joinpath("embedded")))
    if not (p / "dataset.json").exists():
        raise FileNotFoundError(f"the embedded sample is missing from the installed package ({p})")
    return p
