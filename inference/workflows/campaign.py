"""Running many independent samples (Monte Carlo, sweeps) locally or on a Dask cluster,
resumably.

Every finished sample is written to ``OUT/samples/<id>.json`` the moment it arrives
(atomically), so an interrupted campaign resumes where it stopped and never recomputes or
loses a finished sample.  A failing sample is recorded in ``OUT/failed/<id>.json`` with its
seed and traceback and does not stop the others; a resumed campaign retries it.  A manifest
(``OUT/campaign.json``) pins the sample list so a resume with different samples is refused;
a list that extends the pinned one (more samples of the same draws) is accepted.

Executors: ``"serial"`` (in-process, for debugging), ``"local"`` (a process pool, the
default), ``"dask"`` (a ``distributed.LocalCluster``) or ``"dask=tcp://host:8786"`` (an
existing scheduler).  The task must be a module-level function taking one sample dict and
returning a JSON-serialisable dict.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing as mp
import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from tqdm.auto import tqdm

from oed.results import read_json, to_jsonable, write_json

__all__ = ["CampaignResult", "run_campaign", "parse_executor", "check_executor", "SCHEDULER_TIMEOUT_S"]

SCHEDULER_TIMEOUT_S = 5.0
"""How long :func:`check_executor` waits for a Dask scheduler to accept a connection, s."""


@dataclass
class CampaignResult:
    results: dict[str, dict]
    failed: dict[str, dict]
    computed: list[str] = field(default_factory=list)   # ids computed in this run
    reused: list[str] = field(default_factory=list)     # ids found on disk
    wall_time_s: float = 0.0


def parse_executor(spec: str) -> tuple[str, str | None]:
    """``"local"``, ``"serial"``, ``"dask"`` or ``"dask=ADDRESS"`` -> (kind, address)."""
    if spec in ("local", "serial", "dask"):
        return spec, None
    if spec.startswith("dask="):
        addr = spec[len("dask="):]
        if not addr:
            raise ValueError("--executor: 'dask=' needs a scheduler address, e.g. dask=tcp://10.0.0.5:8786")
        return "dask", addr
    raise ValueError(f"--executor: expected local, serial, dask or dask=SCHEDULER_ADDRESS, got {spec!r}")


def check_executor(spec: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> tuple[str, str | None]:
    """:func:`parse_executor`, and for ``dask=ADDRESS`` a TCP connection to the scheduler
    within ``timeout_s``, so an unreachable scheduler is an error before any work.

    Args:
        spec: the ``--executor`` value.
        timeout_s: connection timeout, s.

    Returns:
        ``(kind, address)``.

    Raises:
        ValueError: a bad spec, or a scheduler that does not answer (naming the address
            and the reason).
    """
    import socket
    from urllib.parse import urlsplit

    kind, address = parse_executor(spec)
    if address is None:
        return kind, address
    url = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        host, port = url.hostname, url.port or 8786
    except ValueError:
        host = port = None
    if not host or url.scheme not in ("tcp", "tls"):
        raise ValueError(f"--executor {spec}: expected a scheduler address tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        reason = f"no answer within {timeout_s:g} s" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise ValueError(f"--executor {spec}: no Dask scheduler answers at {host}:{port} ({reason.lower()}); "
                         "start one (`dask scheduler`) or use --executor local") from None
    return kind, address


def _run_one(task, sample, shared=None):
    """Worker-side wrapper: never raises, returns (id, ok, payload); ``shared`` (what every task
    needs, shipped once per worker on Dask) is merged into the sample."""
    try:
        return sample["id"], True, task(sample if not shared else {**sample, **shared})
    except Exception:  # noqa: BLE001 - reported with the sample's seed
        return sample["id"], False, {"error": traceback.format_exc(), "seed": sample.get("seed")}


def _check_manifest(out: Path, samples: list[dict]) -> None:
    manifest = out / "campaign.json"
    current = to_jsonable({"samples": samples})
    if manifest.exists():
        previous = read_json(manifest).get("samples")
        if previous == current["samples"]:
            return
        if previous != current["samples"][: len(previous or [])]:
            raise ValueError(
                f"{out}: holds a campaign with other samples (see {manifest}); use a new --out folder or delete it"
            )
        # the new list extends the old one (e.g. 100 -> 500 samples of the same draws): keep
        # the finished samples and run the rest
    write_json(manifest, current)


def run_campaign(task: Callable[[dict], dict], samples: list[dict], out: str | Path, executor: str = "local",
                 workers: int | None = None, progress: bool = True, desc: str = "samples",
                 shared: dict | None = None) -> CampaignResult:
    """Run ``task`` on every sample not finished yet in ``out`` and collect all results.

    Args:
        task: module-level function ``sample -> dict``.
        samples: dicts with a unique ``"id"`` (str or int) and usually a ``"seed"``.
        out: campaign folder (created); results in ``out/samples``.
        executor: ``"local"``, ``"serial"``, ``"dask"`` or ``"dask=ADDRESS"``.
        workers: processes (local) or Dask workers (LocalCluster); default: CPU count.
        shared: keys merged into every sample when it runs (data the task needs that a worker
            may not have, e.g. a calibration's error series: workers of a cluster share no
            filesystem); not in the manifest.  On Dask it is scattered to the workers once.
    """
    t0 = time.perf_counter()
    kind, address = parse_executor(executor)
    ids = [str(s["id"]) for s in samples]
    if len(set(ids)) != len(ids):
        raise ValueError("samples: every sample needs a unique 'id'")
    samples = [{**s, "id": str(s["id"])} for s in samples]
    out = Path(out)
    (out / "samples").mkdir(parents=True, exist_ok=True)
    (out / "failed").mkdir(parents=True, exist_ok=True)
    _check_manifest(out, samples)
    done: dict[str, dict] = {}
    for sid in ids:
        f = out / "samples" / f"{sid}.json"
        if f.exists():
            try:
                done[sid] = json.loads(f.read_text())
            except json.JSONDecodeError:
                f.unlink()  # a torn file cannot happen with atomic writes, but never trust it
    todo = [s for s in samples if s["id"] not in done]
    result = CampaignResult(results=dict(done), failed={}, reused=list(done))
    bar = tqdm(total=len(samples), initial=len(done), desc=desc, disable=not progress, unit="sample")

    def record(sid, ok, payload):
        if ok:
            write_json(out / "samples" / f"{sid}.json", payload)
            (out / "failed" / f"{sid}.json").unlink(missing_ok=True)
            result.results[sid] = to_jsonable(payload)
            result.computed.append(sid)
        else:
            write_json(out / "failed" / f"{sid}.json", payload)
            result.failed[sid] = payload
            bar.write(f"sample {sid} (seed {payload.get('seed')}) failed: {payload['error'].strip().splitlines()[-1]}")
        bar.update(1)

    try:
        if not todo:
            pass
        elif kind == "serial":
            for s in todo:
                record(*_run_one(task, s, shared))
        elif kind == "local":
            n = workers or os.cpu_count() or 1
            with cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn")) as pool:
                futures = [pool.submit(_run_one, task, s, shared) for s in todo]
                for fut in cf.as_completed(futures):
                    record(*fut.result())
        else:
            from distributed import Client, LocalCluster, as_completed

            cluster = None
            if address is None:
                cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                       processes=True, dashboard_address=None)
                client = Client(cluster)
            else:
                client = Client(address)
            try:
                common = client.scatter([shared], broadcast=True)[0] if shared else None  # one object, not its keys
                futures = [client.submit(_run_one, task, s, common, key=f"sample-{s['id']}-{id(out)}", pure=False)
                           for s in todo]
                for fut in as_completed(futures):
                    record(*fut.result())
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    finally:
        bar.close()
    order = {sid: i for i, sid in enumerate(ids)}
    result.results = dict(sorted(result.results.items(), key=lambda kv: order[kv[0]]))
    result.wall_time_s = time.perf_counter() - t0
    return result
