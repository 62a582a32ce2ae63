import subprocess
import sys

import pytest

from sqfit.cli.main import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "sqfit", *args], capture_output=True, text=True)


def test_help_and_version():
    r = run("--help")
    assert r.returncode == 0 and "demo" in r.stdout and "convert" in r.stdout
    assert run("--version").stdout.startswith("sqfit ")
    for sub in ("demo", "convert", "render"):
        assert run(sub, "--help").returncode == 0


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["nonsense"])
    assert e.value.code == 2
    assert main(["render", "fridge", "--out", "x.png"]) == 2
    assert "unknown template" in capsys.readouterr().err


def test_render_and_demo_write_pictures(tmp_path):
    out = tmp_path / "laptop.png"
    assert main(["-q", "render", "laptop", "--out", str(out), "--size", "64"]) == 0
    import cv2

    img = cv2.imread(str(out))
    assert img.shape == (64, 64, 3) and img.std() > 1  # something was drawn
    from sqfit.cli.demo import run_demo

    paths, table = run_demo(tmp_path / "demo", size=64, ids=["laptop_0001"])
    assert "| laptop_0001 | yes |" in table
    assert [p.name for p in paths] == ["laptop_0001.png", "laptop_0001.json", "contact_sheet.png"]
    tile = cv2.imread(str(paths[0]))
    # a caption over five panels: photo, observations, the fit, from the side, from above;
    # at least 256 px each, whatever size asks
    assert tile.shape == (26 + 256, 5 * 256, 3)
    import json

    d = json.loads(paths[1].read_text())
    assert d["category"] == "laptop" and d["object"]["primitives"]
