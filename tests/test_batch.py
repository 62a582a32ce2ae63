"""sqfit batch / eval / fit: results, resume after kill -9, failure isolation,
the Dask path, evaluation tables."""

import csv
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sqfit.cli.batch import completed_ids, fit_sample, run_batch
from sqfit.datasets.format import ERROR
from sqfit.cli.main import main

# a cheap fit: the batch machinery is under test here, not the fit's accuracy (so the
# mask guard, which a cheap search may not satisfy, is off: tests/test_fit_stages.py has it)
FAST = dict(yaw_hypotheses=4, keep_hypotheses=1, search_evals=40, max_nfev=10, human_flip=False,
            joint_stage=False, object_iou_min=0.0)
FAST_ARGS = [a for k, v in FAST.items() for a in ("--option", f"{k}={json.dumps(v)}")]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from sqfit.datasets.synth import synthesize

    root = tmp_path_factory.mktemp("ds") / "ds"
    synthesize(root, 3, 99, size=96, train_fraction=0, categories=["laptop", "door"], progress=False)
    return root


@pytest.fixture(scope="module")
def finished(dataset, tmp_path_factory):
    """A complete local batch of the whole split with one corrupted image."""
    ds = tmp_path_factory.mktemp("corrupt") / "ds"
    shutil.copytree(dataset, ds)
    (ds / "samples" / "door_0001" / "image.png").write_bytes(b"\x89PNG\r\n\x1a\n not an image")
    out = tmp_path_factory.mktemp("res") / "full"
    summary = run_batch(ds, out, workers=2, progress=False, options=FAST)
    return ds, out, summary


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "sqfit", *args], capture_output=True, text=True, **kw)


def test_batch_isolates_a_corrupt_sample(finished):
    ds, out, summary = finished
    assert (summary.total, summary.done, summary.failed) == (6, 5, 1)
    err = json.loads((out / f"door_0001{ERROR}").read_text())
    assert err["kind"] == "input" and "corrupt image image.png" in err["message"]
    ids = [i for i in os.listdir(ds / "samples") if i != "door_0001"]
    for i in ids:
        d = json.loads((out / f"{i}.json").read_text())
        assert d["id"] == i and d["success"] and d["object"]["primitives"] and d["run"]["peak_rss_mb"] > 0
    assert not list(out.glob(".tmp-*"))


def test_batch_result_is_the_api_result(finished, dataset):
    """What a worker writes is what fit_sample gives in this process: the fit
    is deterministic and nothing is lost on the way to the file."""
    _, out, _ = finished
    here = fit_sample(dataset, "test", "laptop_0001", "full", FAST)["result"]
    there = json.loads((out / "laptop_0001.json").read_text())
    for k in ("human", "object"):
        assert np.allclose(list(here[k]["parameters"].values()), list(there[k]["parameters"].values()))


def test_batch_cli_exit_codes_and_resume(finished, tmp_path):
    ds, out, _ = finished
    r = _cli("batch", str(ds), "--out", str(out), "--quiet")
    assert r.returncode == 2 and "--resume" in r.stderr  # results present, no --resume
    copy = tmp_path / "res"
    shutil.copytree(out, copy)
    before = {p.name: p.stat().st_mtime_ns for p in copy.glob("*.json")}
    # resume: the five results stay as they are, the corrupt sample fails again
    r = _cli("batch", str(ds), "--out", str(copy), "--resume", "--quiet", *FAST_ARGS)
    assert r.returncode == 1, r.stderr
    assert "0 fitted, 1 failed, 5 already done" in r.stdout and "door_0001" in r.stderr
    after = {p.name: p.stat().st_mtime_ns for p in copy.glob("*.json") if not p.name.endswith(ERROR)}
    assert all(before[k] == v for k, v in after.items() if k != "batch.json")


def test_batch_usage_errors(dataset, tmp_path):
    assert _cli("batch", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")).returncode == 2
    r = _cli("batch", str(dataset), "--out", str(tmp_path / "o"), "--variant", "best")
    assert r.returncode == 2 and "--variant" in r.stderr
    r = _cli("batch", str(dataset), "--out", str(tmp_path / "o"), "--workers", "0")
    assert r.returncode == 2 and "--workers" in r.stderr
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = _cli("batch", str(dataset), "--out", str(blocker / "sub"))
    assert r.returncode == 2 and "not writable" in r.stderr
    (tmp_path / "nosplit").mkdir()
    (tmp_path / "nosplit" / "dataset.json").write_text("{}")
    r = _cli("batch", str(tmp_path / "nosplit"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "split" in r.stderr
    for sub in ("batch", "eval", "fit", "synth"):
        assert _cli(sub, "--help").returncode == 0


def _start_batch(dataset, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "sqfit", "batch", str(dataset), "--out", str(out),
                             "--workers", "1", "--quiet", *FAST_ARGS, *extra], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_results(out, n, proc, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if len([p for p in out.glob("*_*.json")]) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("no result appeared")


def test_resume_after_kill_9(dataset, tmp_path):
    out = tmp_path / "res"
    proc = _start_batch(dataset, out)
    _wait_for_results(out, 2, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the batch and its worker, mid-sample
    proc.wait()
    results = sorted(out.glob("*_*.json"))
    assert 2 <= len(results) < 6
    for p in results:
        assert json.loads(p.read_text())["id"] == p.stem  # whole files only
    r = _cli("batch", str(dataset), "--out", str(out), "--resume", "--quiet", *FAST_ARGS)
    assert r.returncode == 0, r.stderr
    assert f"{6 - len(results)} fitted, 0 failed, {len(results)} already done" in r.stdout
    assert completed_ids(out, [f"{c}_000{k}" for c in ("laptop", "door") for k in range(3)]) == {
        f"{c}_000{k}" for c in ("laptop", "door") for k in range(3)}
    assert not list(out.glob(".tmp-*"))


def test_sigterm_stops_cleanly(dataset, tmp_path):
    out = tmp_path / "res"
    proc = _start_batch(dataset, out)
    _wait_for_results(out, 1, proc)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "--resume" in stdout
    for p in out.glob("*_*.json"):
        assert json.loads(p.read_text())["id"] == p.stem


def test_dask_local_cluster(dataset, finished, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        out = tmp_path / "dask"
        summary = run_batch(dataset, out, dask=cluster.scheduler_address, limit=2, progress=False, options=FAST)
    assert (summary.done, summary.failed) == (2, 0)
    _, local, _ = finished
    for i in ("laptop_0000", "laptop_0001"):
        a = json.loads((out / f"{i}.json").read_text())
        b = json.loads((local / f"{i}.json").read_text())
        assert a["object"]["parameters"] == pytest.approx(b["object"]["parameters"])


def test_eval_tables_and_plots(finished, tmp_path, capsys):
    ds, out, _ = finished
    # a second "variant" folder: the same results relabelled, to check the side-by-side report
    other = tmp_path / "rigid"
    other.mkdir()
    for p in out.glob("*.json"):
        d = json.loads(p.read_text())
        d["variant"] = "rigid"
        (other / p.name).write_text(json.dumps(d))
    assert main(["eval", str(out), str(other), "--dataset", str(ds), "--format", "md",
                 "--plots", str(tmp_path / "plots")]) == 0
    md = capsys.readouterr().out
    assert "| full | 5 | 1 |" in md and "| rigid | 5 | 1 |" in md
    assert "### full: per category" in md and "| laptop | 3 |" in md and "| door | 2 |" in md
    assert "door_0001: " in md  # the failure is listed with its message
    for name in ("per_category.png", "visibility.png", "overlays_full.png", "overlays_rigid.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 5000
    assert main(["eval", str(out), "--format", "csv"]) == 0  # the dataset from batch.json
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    cats = {r["category"]: r for r in rows}
    assert set(cats) == {"door", "laptop", "mean", "median"} and cats["laptop"]["n"] == "3"
    assert float(cats["laptop"]["object_chamfer_cm"]) > 0
    assert main(["eval", str(out), "--format", "json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["summaries"]["full"]["failed"] == 1 and len(js["samples"]["full"]) == 6
    # every fit's mask IoU against its own masks (these cheap fits cover about half of them; a wrong
    # camera or frame would give about 0)
    ious = [r["object_mask_iou"] for r in js["samples"]["full"] if r["success"]]
    assert len(ious) == 5 and all(0.0 <= v <= 1.0 for v in ious) and np.median(ious) > 0.5
    assert "object mask IoU" in md


def test_fit_cli_writes_result_glb_and_overlay(dataset, tmp_path):
    s = dataset / "samples" / "laptop_0000"
    out = tmp_path / "one"
    r = _cli("fit", str(s / "image.png"), "--human-mask", str(s / "human_mask.png"), "--object-mask",
             str(s / "object_mask.png"), "--category", "laptop", "--keypoints", str(s / "keypoints.json"),
             "--camera", str(s / "camera.json"), "--out", str(out), "-q", *FAST_ARGS)
    assert r.returncode == 0, r.stderr
    d = json.loads((out / "image.json").read_text())
    assert d["category"] == "laptop" and d["success"] and d["camera"]["width"] == 96
    assert (out / "image.glb").stat().st_size > 1000
    import cv2

    assert cv2.imread(str(out / "image_overlay.png")).shape == (256, 3 * 256, 3)  # the fit, side, top
    r = _cli("fit", str(s / "image.png"), "--object-mask", str(s / "object_mask.png"), "--category", "fridge",
             "--out", str(out))
    assert r.returncode == 2 and "category" in r.stderr
    r = _cli("fit", str(s / "missing.png"), "--object-mask", str(s / "object_mask.png"), "--category", "laptop",
             "--out", str(out))
    assert r.returncode == 2 and "IMAGE" in r.stderr


def test_per_category_selection_and_common_samples(finished, tmp_path):
    from sqfit.cli.batch import select_ids
    from sqfit.datasets.format import Dataset
    from sqfit.evaluation.report import evaluate

    ds, out, _ = finished
    assert select_ids(Dataset(ds), per_category=1) == ["laptop_0000", "door_0000"]
    assert select_ids(Dataset(ds), limit=2, per_category=2) == ["laptop_0000", "laptop_0001"]
    part = tmp_path / "part"
    part.mkdir()
    for i in ("laptop_0000", "door_0000"):
        d = json.loads((out / f"{i}.json").read_text())
        d["variant"] = "no_iuv"
        (part / f"{i}.json").write_text(json.dumps(d))
    rows = evaluate([out, part], ds, common=True)
    assert {k: [r["id"] for r in v] for k, v in rows.items()} == {
        "full": ["door_0000", "laptop_0000"], "no_iuv": ["door_0000", "laptop_0000"]}
    assert len(evaluate([out, part], ds)["full"]) == 6
    (part / "door_0000.json").unlink()  # no_iuv failed on it: the full fit is left out too
    (part / f"door_0000{ERROR}").write_text(json.dumps({"kind": "fit", "message": "Diverged: far",
                                                         "result": {"variant": "no_iuv"}}))
    rows = evaluate([out, part], ds, fitted_by_all=True)
    assert {k: [r["id"] for r in v] for k, v in rows.items()} == {"full": ["laptop_0000"], "no_iuv": ["laptop_0000"]}
    assert [r["id"] for r in evaluate([out, part], ds, common=True)["no_iuv"]] == ["door_0000", "laptop_0000"]


def crash_on_bad(root, split, sample_id, variant, options):
    """A stand-in worker: kills its own process on the sample "bad"."""
    if sample_id == "bad":
        os._exit(3)
    return {"id": sample_id, "ok": True, "result": {"id": sample_id}, "error": None,
            "run": {"seconds": 0.0, "peak_rss_mb": 1.0, "host": "x"}}


def test_a_worker_that_dies_fails_only_its_sample():
    from sqfit.cli.batch import _local_outcomes

    tasks = [("root", "test", i, "full", None) for i in ("a", "bad", "b", "c")]
    for _ in range(3):  # the samples in flight beside "bad" differ from run to run
        outcomes = {o["id"]: o for o in _local_outcomes(tasks, 2, fn=crash_on_bad)}
        assert set(outcomes) == {"a", "bad", "b", "c"}
        assert outcomes["bad"]["error"]["kind"] == "worker died"
        assert all(outcomes[i]["ok"] for i in ("a", "b", "c"))


def test_group_queue_keeps_a_worker_on_its_category():
    """The next task goes to the category of the worker that just finished
    while it has samples left, then to a category nobody works on."""
    from sqfit.cli.batch import _GroupQueue

    q = _GroupQueue(["a1", "a2", "a3", "b1", "b2", "c1"], ["a", "a", "a", "b", "b", "c"])
    t1, g1 = q.take(None, set())
    t2, g2 = q.take(None, {g1})
    assert (t1, t2) == ("a1", "b1")  # two workers start on two categories
    assert q.take("a", {"b"}) == ("a2", "a")
    assert q.take("b", {"a"}) == ("b2", "b")
    assert q.take("b", {"a"}) == ("c1", "c")  # b is done: a category nobody has
    assert q.take("c", {"a"}) == ("a3", "a")  # only a is left: share it
    assert not q


def test_posterior_from_the_command_line(dataset, tmp_path):
    quick = ["--posterior", "--posterior-option", "nsteps=20", "--posterior-option", "mode_evals=40",
             "--posterior-option", "proposal_draws=200"]
    out = tmp_path / "post"
    r = _cli("batch", str(dataset), "--out", str(out), "--limit", "2", "--workers", "2", "-q", *FAST_ARGS, *quick)
    assert r.returncode == 0, r.stderr
    d = json.loads((out / "laptop_0000.json").read_text())
    post = d["posterior"]
    assert post["nsteps"] == 20 and 0.0 <= post["flip_probability"] <= 1.0 and "chain" not in post
    assert json.loads((out / "batch.json").read_text())["posterior"]["nsteps"] == 20
    # the sample's id seeds its sampler: refitted by a resumed batch, it has the same posterior
    (out / "laptop_0000.json").unlink()
    r = _cli("batch", str(dataset), "--out", str(out), "--limit", "2", "--workers", "2", "-q", "--resume",
             *FAST_ARGS, *quick)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "laptop_0000.json").read_text())["posterior"]["modes"] == post["modes"]
    r = _cli("eval", str(out), "--plots", str(tmp_path / "plots"), "-q")
    assert r.returncode == 0, r.stderr
    assert "posterior calibration (2 sampled fits)" in r.stdout and "in 90% interval" in r.stdout
    assert (tmp_path / "plots" / "reliability.png").stat().st_size > 1000
    s = dataset / "samples" / "door_0000"
    r = _cli("fit", str(s / "image.png"), "--object-mask", str(s / "object_mask.png"), "--category", "door",
             "--out", str(tmp_path / "one"), "-q", *FAST_ARGS, *quick)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "one" / "image.json").read_text())["posterior"]["modes"]
    assert (tmp_path / "one" / "image_modes.png").stat().st_size > 1000
    for bad, what in ((["--posterior-option", "nsteps=20"], "needs --posterior"),
                      (["--posterior", "--posterior-option", "temprature=1"], "unknown"),
                      (["--posterior", "--posterior-option", "nsteps=many"], "nsteps must be int")):
        r = _cli("batch", str(dataset), "--out", str(tmp_path / "bad"), *bad)
        assert r.returncode == 2 and what in r.stderr, r.stderr
