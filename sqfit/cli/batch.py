"""Batch fitting of a dataset split (``sqfit batch``).

Every sample becomes one file in the results folder, written atomically
(a temporary file in the same folder, then a rename):

- ``<id>.json``: the :class:`~sqfit.FitResult` record (the gt.json keys plus
  id, variant, success, message, terms, seconds) and a ``run`` entry (worker
  seconds, peak memory, host);
- ``<id>.error.json``: a sample that could not be fitted (a missing or
  corrupt file, a fit that did not converge, an exception), with the message;
- ``<id>.glb`` on request.

A result file is complete or absent, so an interrupted batch (Ctrl-C,
SIGTERM, kill -9) loses only the samples in flight, and ``resume=True``
fits just the samples without a result.  Samples run in a local process
pool (one process per core by default) or on a Dask distributed cluster;
the parent process alone writes the results folder, so Dask workers only
need to read the dataset.
"""

from __future__ import annotations

import logging
import os
import platform
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..datasets.format import (BATCH_FILE, RESULT, DatasetError, error_path, is_complete, load,
                               result_path, write_json)

log = logging.getLogger(__name__)

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def completed_ids(out, ids) -> set:
    """The ids among ``ids`` whose result in ``out`` is complete."""
    return {i for i in ids if is_complete(result_path(out, i))}


# --------------------------------------------------------------------------
# one sample (runs in a worker; never raises)
def sample_inputs(sample, variant):
    """The masks and extra keyword arguments :func:`sqfit.fit` gets for a
    benchmark sample under ``variant``: an empty mask counts as no
    detection; oracle_parts adds the GT part masks; obj_kp adds simulated
    object keypoint detections (:func:`~sqfit.datasets.corrupt.detect_object_keypoints`,
    seeded by the sample id)."""
    import zlib

    from ..datasets.corrupt import detect_object_keypoints

    masks = {k: m for k, m in sample.masks.items() if m.any()}
    kw = {}
    if variant == "oracle_parts":
        masks["parts"] = sample.part_masks("object")
    if variant == "obj_kp":
        if sample.gt is None:
            raise DatasetError(f"sample {sample.id}: obj_kp on the benchmark needs gt.json")
        centres = np.asarray([r["translation"] for r in sample.gt["object"]["primitives"]])
        rng = np.random.default_rng(zlib.crc32(sample.id.encode()))
        kw["object_keypoints"] = detect_object_keypoints(
            sample.camera.project(centres), (sample.camera.height, sample.camera.width), rng)
    kp = sample.keypoints
    keypoints = kp if kp is not None and np.any(kp[:, 2] > 0) else None
    return masks, keypoints, kw


def _png(rgb) -> bytes:
    import cv2

    return cv2.imencode(".png", rgb[:, :, ::-1])[1].tobytes()


def _all_finite(obj) -> bool:
    if isinstance(obj, float):
        return bool(np.isfinite(obj))
    if isinstance(obj, dict):
        return all(_all_finite(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(_all_finite(v) for v in obj)
    return True


def _ignore_sigint():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def _peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def fit_sample(root, split, sample_id, variant="full", options=None, category=None, overlay=False,
               posterior=None) -> dict:
    """Fit one sample of ``root``'s ``split`` (a sqfit dataset or a photo
    folder, whose photos take ``category`` when given); with ``posterior``
    (a dict of :func:`sqfit.sample` keywords, possibly empty) also sample
    the fit's posterior, seeded by the sample's id.  Returns an outcome
    dict: ``{"id", "ok", "result" (the FitResult dict, or None), "error"
    (None or {"kind", "message", ...}), "run" {...}}``, and with ``overlay``
    the PNG bytes of the fit's picture (``"overlay_png"``).  Never raises: a
    missing or corrupt file, a failed fit and an exception are all outcomes."""
    from ..datasets.format import load
    from ..fit import fit

    t0 = time.perf_counter()
    out = {"id": sample_id, "ok": False, "result": None, "error": None}
    try:
        sample = load(root, split, category).sample(sample_id)
        masks, keypoints, kw = sample_inputs(sample, variant)
        res = fit(sample.image, masks, sample.category, keypoints, sample.camera, variant=variant,
                  id=sample.id, **kw, **(options or {}))
        if overlay and res.success:
            out["overlay_png"] = _png(res.overlay())
        posterior_error = _sample_posterior(res, posterior) if posterior is not None and res.success else None
        d = res.to_dict()
        if posterior_error:
            d["posterior_error"] = posterior_error
        finite = _all_finite(d)
        if not res.success:
            out["error"] = {"kind": "fit failed", "message": res.message}
        elif not finite:
            out["error"] = {"kind": "fit failed", "message": "the result holds a NaN or infinite value"}
        else:
            out["ok"] = True
        if not finite:  # no NaN reaches a results file
            d = None
        out["result"] = d
    except ValueError as exc:  # a DatasetError, or the API rejected the observations
        out["error"] = {"kind": "input", "message": str(exc)}
    except Exception as exc:  # noqa: BLE001 - one sample's failure must not end the batch
        out["error"] = {"kind": "exception", "message": f"{type(exc).__name__}: {exc}",
                        "traceback": traceback.format_exc()}
    out["run"] = {"seconds": time.perf_counter() - t0, "peak_rss_mb": _peak_rss_mb(),
                  "host": platform.node(), "pid": os.getpid()}
    return out


def _sample_posterior(res, settings):
    """Sample ``res``'s posterior in place (seeded by its id); returns None,
    or the reason when the sampler refused (the fit itself stands)."""
    import zlib

    from ..posterior import sample

    if res.object is None:
        return "no object to sample"
    try:
        sample(res, rng=zlib.crc32(str(res.id).encode()), **settings)
    except ValueError as exc:  # the sampler's named refusals: no finite start, degenerate draws
        return str(exc)
    return None


# --------------------------------------------------------------------------
# the batch
@dataclass
class BatchSummary:
    total: int  # samples in the selection
    skipped: int = 0  # already complete (resume)
    done: int = 0
    failed: int = 0
    interrupted: bool = False
    seconds: float = 0.0
    failures: list = field(default_factory=list)  # (id, message)
    peak_rss_mb: float = 0.0  # the largest peak of any worker

    @property
    def remaining(self) -> int:
        return self.total - self.skipped - self.done - self.failed

    def __str__(self) -> str:
        rate = self.done / self.seconds if self.seconds > 0 else 0.0
        s = (f"{self.done} fitted, {self.failed} failed, {self.skipped} already done, "
             f"{self.remaining} left of {self.total} in {self.seconds:.1f} s ({rate:.2f} samples/s)")
        if self.interrupted:
            s += "; interrupted: rerun with --resume to complete the rest"
        return s


def check_results_folder(out) -> Path:
    """Create ``out`` if needed and check that it is writable (OSError otherwise)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    probe = out / f".sqfit-write-test-{os.getpid()}"
    probe.write_text("")
    probe.unlink()
    return out


def existing_results(out) -> list:
    return sorted(p for p in Path(out).glob(f"*{RESULT}") if p.name != BATCH_FILE)


def sample_category(dataset, sample_id) -> str:
    """A sample's category, or "?" when it has none (its fit reports that)."""
    try:
        return dataset.category_of(sample_id)
    except DatasetError:
        return "?"


def select_ids(dataset, limit=None, per_category=None) -> list:
    """The split's ids in order; ``per_category`` keeps the first K of each
    category, then ``limit`` the first K of what is left."""
    ids = list(dataset.ids)
    if per_category:
        seen = {}
        keep = []
        for i in ids:
            c = sample_category(dataset, i)
            seen[c] = seen.get(c, 0) + 1
            if seen[c] <= per_category:
                keep.append(i)
        ids = keep
    return ids[:limit] if limit else ids


def _write_outcome(out, o, glb=False):
    sid = o["id"]
    if o.get("overlay_png"):
        from ..datasets.format import write_bytes

        write_bytes(Path(out) / f"{sid}.png", o["overlay_png"])
    if o["ok"]:
        d = dict(o["result"], run=o["run"])
        if glb:
            from ..fit.result import FitResult

            try:
                FitResult.from_dict(d).export(Path(out) / f"{sid}.glb")
            except Exception as exc:  # noqa: BLE001 - the JSON result still stands
                log.warning("%s: GLB export failed: %s", sid, exc)
        write_json(result_path(out, sid), d)
        error_path(out, sid).unlink(missing_ok=True)
    else:
        e = dict(o["error"], id=sid, run=o["run"])
        if o.get("result") is not None:
            e["result"] = o["result"]
        write_json(error_path(out, sid), e)


class _GroupQueue:
    """Pending tasks by group (a sample's category), in order.  :meth:`take`
    prefers the group of the worker that just finished, so each worker keeps
    to one category while it lasts and reuses the stage problems it built
    for it (see :mod:`sqfit.fit.problem`); a worker whose category is done
    starts one that no other worker has."""

    def __init__(self, tasks, groups):
        self._q = {}
        for t, g in zip(tasks, groups):
            self._q.setdefault(g, []).append(t)

    def __bool__(self):
        return any(self._q.values())

    def take(self, prefer, busy):
        """``(task, group)``: from ``prefer`` if it has tasks left, else from
        the first group not in ``busy``, else from the largest group."""
        left = [g for g, ts in self._q.items() if ts]
        if prefer in left:
            g = prefer
        else:
            idle = [g for g in left if g not in busy]
            g = idle[0] if idle else max(left, key=lambda k: len(self._q[k]))
        return self._q[g].pop(0), g


def _local_outcomes(tasks, workers, fn=fit_sample, groups=None) -> Iterator[dict]:
    """Outcomes from a local process pool, at most ``workers`` samples in
    flight.  ``groups`` (one key per task, the sample's category) keeps each
    worker on one group at a time (:class:`_GroupQueue`).  A worker that dies
    (a crash, the out-of-memory killer) breaks the pool: a new one is started
    and the samples that were in flight are retried, one at a time so that
    an innocent sample cannot die beside the culprit again; a sample that
    breaks the pool twice is reported as failed."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    tasks = list(tasks)
    queue = _GroupQueue(tasks, groups if groups is not None else range(len(tasks)))
    crashes = {}
    suspects = []  # samples in flight when a worker died: retried one at a time
    with _one_thread_each():
        while queue or suspects:
            pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_ignore_sigint)
            running = {}
            try:
                yield from _pool_outcomes(pool, running, queue, suspects, workers, fn)
            except BrokenProcessPool:
                yield from _salvage(running, crashes, suspects)
                log.warning("a worker process died; restarting the pool")
            finally:
                _stop_pool(pool)


def _pool_outcomes(pool, running, queue, suspects, workers, fn):
    """The outcomes of one pool until the tasks run out or a worker dies
    (BrokenProcessPool); ``running`` (``{future: (task, group)}``) holds
    the samples in flight."""
    from concurrent.futures import FIRST_COMPLETED, wait

    freed = [None] * workers  # the groups of the workers that just finished
    while queue or suspects or running:
        if suspects:
            # alone, so that a sample that kills its worker takes no other sample with it
            if not running:
                t, g = suspects.pop(0)
                running[pool.submit(fn, *t)] = (t, g)
        while queue and not suspects and len(running) < workers:
            # with at most `workers` in flight, the task goes to the worker that just finished
            t, g = queue.take(freed.pop(0) if freed else None, {g for _, g in running.values()})
            running[pool.submit(fn, *t)] = (t, g)
        finished, _ = wait(running, return_when=FIRST_COMPLETED)
        for f in finished:
            o = f.result()  # BrokenProcessPool when a worker died
            freed.append(running.pop(f)[1])
            yield o


def _salvage(running, crashes, suspects):
    """After a worker died, the samples that were in flight (``running``):
    the outcomes of those that finished, a failed outcome for a sample that
    has now broken the pool twice (``crashes`` counts per id), and the
    others appended to ``suspects``."""
    for f, (t, g) in running.items():
        if f.done() and not f.cancelled() and f.exception() is None:
            yield f.result()  # finished before the pool broke
            continue
        crashes[t[2]] = crashes.get(t[2], 0) + 1
        if crashes[t[2]] >= 2:
            yield {"id": t[2], "ok": False, "result": None,
                   "error": {"kind": "worker died",
                             "message": "the worker process died twice on this sample "
                                        "(a crash or the out-of-memory killer)"},
                   "run": {"seconds": 0.0, "peak_rss_mb": 0.0, "host": platform.node()}}
        else:
            suspects.append((t, g))


@contextmanager
def _one_thread_each():
    """The BLAS and OpenMP thread variables at 1 inside, restored after:
    the worker processes inherit them, and the processes are the
    parallelism."""
    saved = {v: os.environ.get(v) for v in _THREAD_VARS}
    for v in _THREAD_VARS:
        os.environ[v] = "1"
    try:
        yield
    finally:
        for v, val in saved.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val


def _stop_pool(pool):
    """Shut a process pool down now: queued tasks are cancelled and running
    workers killed (their samples have no result yet and are fitted on resume)."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.kill()
    for p in procs:
        p.join(timeout=5)


def _dask_outcomes(tasks, address, groups=None) -> Iterator[dict]:
    """Outcomes from a Dask distributed scheduler at ``address``.

    As many samples are in flight as the cluster has worker threads; each
    new sample goes to the worker that just finished one, from the same
    group (category) while it lasts (:class:`_GroupQueue`), so a worker
    reuses the stage problems it built.  The placement is loose: if that
    worker is lost, another takes the sample."""
    try:
        from distributed import Client, wait
    except ImportError:  # pragma: no cover - depends on the install
        raise ImportError("--dask needs Dask distributed: pip install 'sqfit[dask]'") from None
    tasks = list(tasks)
    queue = _GroupQueue(tasks, groups if groups is not None else range(len(tasks)))
    client = Client(address, timeout="30s")
    running = {}
    try:
        info = client.scheduler_info()["workers"]
        slots = max(sum(int(w.get("nthreads", 1)) for w in info.values()), 1)
        freed = [(None, None)] * slots  # (worker address, group) of the samples that just finished
        while queue or running:
            while queue and len(running) < slots:
                addr, prefer = freed.pop(0) if freed else (None, None)
                t, g = queue.take(prefer, {g for _, g in running.values()})
                pin = {"workers": [addr], "allow_other_workers": True} if addr else {}
                f = client.submit(fit_sample, *t, key=f"sqfit-fit-{t[2]}-{t[3]}", pure=False, **pin)
                running[f] = (t, g)
            done = wait(list(running), return_when="FIRST_COMPLETED").done
            for f in done:
                t, g = running.pop(f)
                try:
                    holders = client.who_has([f]).get(f.key, ())
                    o = f.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker, a serialisation error
                    holders = ()
                    o = {"id": t[2], "ok": False, "result": None,
                         "error": {"kind": "exception", "message": f"{type(exc).__name__}: {exc}"},
                         "run": {"seconds": 0.0, "peak_rss_mb": 0.0, "host": "?"}}
                freed.append((next(iter(holders), None), g))
                f.release()
                yield o
    finally:
        client.cancel([f for f in running if not f.done()])
        client.close()


def run_batch(dataset, out, *, split="test", variant="full", workers=None, limit=None, per_category=None,
              resume=False, dask=None, glb=False, overlays=False, category=None, progress=True,
              options=None, posterior=None) -> BatchSummary:
    """Fit the ``split`` of ``dataset`` (a sqfit dataset or a photo folder)
    into the folder ``out``.

    ``workers``: local processes (default: all cores); ``dask``: the address
    of a Dask distributed scheduler instead (``tcp://host:8786``);
    ``limit``: only the first K samples; ``per_category``: only the first K
    of each category; ``resume``: skip samples whose result
    is complete; ``glb``: also write ``<id>.glb``; ``overlays``: also write
    ``<id>.png``, the fit over the image with a side and a top view;
    ``category``: the category of every photo of a photo folder (else its
    categories.csv); ``options``: keyword
    options of :func:`sqfit.fit`; ``posterior``: sample every fit's
    posterior with these :func:`sqfit.sample` keywords (a dict, may be empty).  KeyboardInterrupt (Ctrl-C, or SIGTERM
    turned into one by the CLI) stops the batch after writing every finished
    result; the summary then says ``interrupted``.
    """
    workers = _check_batch_arguments(variant, workers, limit, per_category)
    ds = load(dataset, split, category)
    out = check_results_folder(out)
    for tmp in out.glob(".tmp-*"):  # left by a write that a kill -9 cut short
        tmp.unlink(missing_ok=True)
    ids = select_ids(ds, limit, per_category)
    summary = BatchSummary(total=len(ids))
    done_before = completed_ids(out, ids) if resume else set()
    summary.skipped = len(done_before)
    todo = [i for i in ids if i not in done_before]
    write_json(out / BATCH_FILE, {"dataset": str(Path(dataset).resolve()), "split": split, "variant": variant,
                                  "category": category,
                                  "options": options or {}, "posterior": posterior, "samples": len(ids),
                                  "sqfit_version": _version()})
    tasks = [(str(ds.root), split, i, variant, options, category, overlays, posterior) for i in todo]
    from tqdm import tqdm

    bar = tqdm(total=len(todo), disable=not progress, unit="img", dynamic_ncols=True, desc=f"sqfit {variant}")
    t0 = time.perf_counter()
    groups = [sample_category(ds, i) for i in todo]
    outcomes = _dask_outcomes(tasks, dask, groups) if dask else _local_outcomes(tasks, workers, groups=groups)
    try:
        for o in outcomes:
            _write_outcome(out, o, glb)
            _count(summary, o)
            bar.set_postfix(done=summary.done, failed=summary.failed, refresh=False)
            bar.update()
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        outcomes.close()
        bar.close()
        summary.seconds = time.perf_counter() - t0
    return summary


def _check_batch_arguments(variant, workers, limit, per_category):
    """Raise ValueError naming the argument that is out of range; returns
    the number of local workers (all cores when ``workers`` is None)."""
    from ..fit.options import VARIANTS

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if limit is not None and limit < 1:
        raise ValueError(f"limit must be >= 1, got {limit}")
    if per_category is not None and per_category < 1:
        raise ValueError(f"per_category must be >= 1, got {per_category}")
    return workers


def _count(summary, o):
    """Count one written outcome ``o`` in ``summary`` (a failure is logged
    with its message)."""
    summary.peak_rss_mb = max(summary.peak_rss_mb, o["run"].get("peak_rss_mb", 0.0))
    if o["ok"]:
        summary.done += 1
    else:
        summary.failed += 1
        summary.failures.append((o["id"], o["error"]["message"]))
        log.warning("%s failed: %s", o["id"], o["error"]["message"])


def _version():
    from .. import __version__

    return __version__
