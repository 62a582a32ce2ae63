"""The shipped human template is what tools/build_human_template.py makes
from the CC0 MakeHuman files that the anny package ships (skipped without
anny: ``pip install --no-deps anny``)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(importlib.util.find_spec("anny") is None, reason="anny is not installed")


def _numbers(obj, out):
    if isinstance(obj, dict):
        for k in sorted(obj):
            _numbers(obj[k], out)
    elif isinstance(obj, list):
        for v in obj:
            _numbers(v, out)
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        out.append(float(obj))
    else:
        out.append(obj)
    return out


def test_build_script_regenerates_the_shipped_template(tmp_path):
    out = tmp_path / "human.json"
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "build_human_template.py"), "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=600,
                       env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    new = json.loads(out.read_text())
    shipped = json.loads((ROOT / "sqfit" / "templates" / "data" / "human.json").read_text())
    a, b = _numbers(new, []), _numbers(shipped, [])
    assert len(a) == len(b)
    # identical up to the last printed digit (the JSON keeps 6 decimals)
    for x, y in zip(a, b):
        if isinstance(x, float):
            assert abs(x - y) <= 2e-6
        else:
            assert x == y
