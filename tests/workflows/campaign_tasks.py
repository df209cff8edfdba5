"""Toy campaign tasks for the campaign tests (importable by spawned workers)."""

import os
import time
from pathlib import Path


def square(sample):
    """Logs every call, so a test can tell whether a sample was computed twice."""
    log = os.environ.get("CAMPAIGN_TEST_LOG")
    if log:
        with open(log, "a") as f:
            f.write(f"{sample['id']}\n")
    time.sleep(sample.get("sleep", 0.0))
    if sample.get("fail"):
        raise RuntimeError(f"planned failure of sample {sample['id']}")
    return {"id": sample["id"], "value": sample["x"] ** 2 + sample.get("offset", 0), "pid": os.getpid()}


def run_cli(out, n, sleep):
    from inference.workflows.campaign import run_campaign

    samples = [{"id": i, "seed": 100 + i, "x": i, "sleep": sleep} for i in range(n)]
    run_campaign(square, samples, Path(out), executor="serial", progress=False)
