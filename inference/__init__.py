"""Full-dynamics thrust inference (seed 000): CasADi orbital dynamics with truncated
spherical-harmonic gravity, drag, thrust and Gaussian-process modelling error inside an
ensemble Kalman update; brahe provides the independent high-fidelity truth.

Python API (loaded on first use, so ``import inference.dynamics`` stays cheap):

* :func:`simulate` -- brahe truth and noisy GPS positions
  (:func:`inference.truth.simulate.simulate_truth`);
* :func:`infer` -- the posterior of the initial state, drag and thrust by any of the
  methods ``ensemble``, ``es-mda``, ``linearized``, ``batch``
  (:func:`inference.estimation.methods.infer`);
* :func:`diagnose` -- which unmodelled effects the residuals call for
  (:func:`inference.workflows.diagnose.diagnose`);
* :func:`update` -- in flight: the posterior of the fixes downlinked so far and the predicted
  end of the campaign, downlink by downlink (:func:`inference.workflows.inflight.update`);
* :func:`resolve_kernel` -- a ``[inference] kernel = "auto"`` scenario with its kernel
  calibrated on its own orbit (cached), and which kernel it is
  (:func:`inference.workflows.auto_kernel.resolve_kernel`); ``infer`` and ``diagnose``
  take the resolved scenario.

Example (seed 000's example, fast settings)::

    from oed import load_scenario
    from inference import simulate, infer

    sc = load_scenario("seed000-example")
    truth = simulate(sc)                                    # brahe truth, 97 positions over 16 h
    post = infer(sc, truth.measurements(), ensemble_size=300, seed=0)   # ~10 s; default 2500 members
    mean, sigma = post.estimate("a1")
    print(f"thrust {mean:.2f} +/- {sigma:.2f} um/s^2 (true {truth.accelerations_um_s2[0]:g})")
    # thrust 25.08 +/- 0.27 um/s^2 (true 25)

(``tests/cli/test_api.py`` runs it.)
"""

__all__ = ["simulate", "infer", "diagnose", "update", "resolve_kernel"]


def __getattr__(name: str):
    if name == "simulate":
        from inference.truth.simulate import simulate_truth as value
    elif name == "infer":
        from inference.estimation.methods import infer as value
    elif name == "diagnose":
        from inference.workflows.diagnose import diagnose as value
    elif name == "update":
        from inference.workflows.inflight import update as value
    elif name == "resolve_kernel":
        from inference.workflows.auto_kernel import resolve_kernel as value
    else:
        raise AttributeError(f"module 'inference' has no attribute {name!r} (the API is {', '.join(__all__)})")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
