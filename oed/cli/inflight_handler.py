"""The handler of ``thrust-oed update`` (in flight, downlink by downlink)."""

from __future__ import annotations

from pathlib import Path

from inference.estimation.sequential import STATE_FILE, ChainState
from inference.workflows.headline import verdict_exit_status
from inference.workflows.inflight import update
from oed.cli.handlers import _read, resolved_scenario
from oed.cli.options import positive
from oed.results import output_dir
from oed.scenario import load_scenario

__all__ = ["run_update"]


def run_update(args) -> int:
    """``thrust-oed update SCENARIO DATA --out DIR``: exit status 1 when the fit's verdict is FAILED."""
    if args.target is not None:
        positive(args.target, "--target")
    state_path = Path(args.out) / STATE_FILE
    state = None if args.restart or not state_path.exists() else ChainState.load(state_path)
    spec = load_scenario(args.scenario)
    if state is not None and state.scenario != spec.name:
        raise ValueError(f"--out: {args.out} holds the in-flight state of scenario {state.scenario!r}, not "
                         f"{spec.name!r} (another --out, or --restart to start again from this downlink)")
    meas = _read(args, spec)
    scenario, _ = resolved_scenario(spec)
    result = update(scenario, meas, state=state, target_sigma_um_s2=args.target)
    out = output_dir(args.out)
    files = result.write(out)
    d, p = result.downlink, result.prediction
    rep = f", {d['repeated_fixes']} already used" if d["repeated_fixes"] else ""
    print(f"update {scenario.name}: {d['new_fixes']} new fixes{rep}, {d['fixes_so_far']} so far to "
          f"{d['last_fix_h']:.2f} h, {result.timings_s['total_s']:.1f} s")
    for n in p["thrusts"]:
        mean, sigma = result.posterior.estimate(n)
        print(f"  {n} = {mean:.4f} +/- {sigma:.4f} um/s^2 now; {p['sigma_final'][n]:.4f} at the end of the plan "
              f"({p['end_s'] / 3600.0:g} h)")
    print(f"  verdict: {result.posterior.verdict['level']}: {result.posterior.verdict['message']}")
    print(f"  {result.target['answer']}")
    for f in files.values():
        print(f"  wrote {f}")
    return verdict_exit_status(result.posterior.verdict)
