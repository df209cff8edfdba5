"""Shared fixtures: the built-in scenarios, short test arcs derived from them, and one
simulated brahe arc.

* ``builtin(name)``, ``seed000``, ``single_segment``: the packaged scenarios
  (:data:`oed.scenario.BUILTIN_SCENARIOS`) loaded once per session with
  :func:`oed.scenario.load_scenario`;
* ``make_scenario(base, name=..., **overrides)``: a built-in's TOML document
  (:func:`oed.scenario.builtin_toml`), or a scenario made here, with overrides, validated by
  :func:`oed.scenario.scenario_from_dict` (see :func:`scenario_document` for the override
  keys), so a test arc is written as "seed 000's orbit, 3 h, one 1.5 h firing" and not retyped;
* ``short_arc``: seed 000's orbit (Table 2) for 3 h with 25 um/s^2 over the first 1.5 h,
  measurements every 10 min (19), sigma 3.33 m;
* ``simulated_arc``: ``(scenario, truth)``, the short arc simulated once with brahe
  (:func:`inference.truth.simulate.simulate_truth`, truth seed 4), for the tests that only
  need some realistic measured data.
"""

from __future__ import annotations

import copy
import tomllib

import pytest

from oed.scenario import (
    BUILTIN_SCENARIOS,
    Scenario,
    builtin_toml,
    load_scenario,
    scenario_from_dict,
)

# the short arc of seed 000's orbit (overrides of the built-in "seed000-example")
SHORT_ARC = {"maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.0, 1.5]]}


def scenario_document(base: "str | Scenario" = "seed000-example", **overrides) -> dict:
    """A built-in scenario's TOML document with overrides applied.

    Args:
        base: a built-in name (:data:`oed.scenario.BUILTIN_SCENARIOS`), or a scenario made
            by this factory (its validated document ``raw`` is the starting point).
        **overrides: ``"table.key": value`` sets one key of a table (``"maneuver.duration_h"``,
            ``"measurements.sigma_m"``, ``"orbit.raan_deg"``, ``"truth.gravity_degree"``);
            ``table=value`` (no dot: ``name``, ``prior``, ``truth``, ...) replaces a
            top-level value or whole table.  ``None`` removes the key or table.

    Returns:
        The document (a fresh dict), not yet validated.

    Raises:
        KeyError: removing a key or table the document does not have, or a dotted key
            deeper than ``table.key``.
    """
    doc = copy.deepcopy(base.raw) if isinstance(base, Scenario) else tomllib.loads(builtin_toml(base))
    for key, value in overrides.items():
        table, _, field = key.partition(".")
        if "." in field:
            raise KeyError(f"override {key!r}: expected 'table.key' or a top-level name")
        target, name = (doc, table) if not field else (doc.setdefault(table, {}), field)
        if value is None:
            if name not in target:
                raise KeyError(f"override {key!r}: the scenario has no such key to remove")
            del target[name]
        else:
            target[name] = copy.deepcopy(value)
    return doc


def synthetic_error_arcs(seed: int, arcs: int = 2, hours: float = 6.0, amplitude=(0.3, 1.5), along_from_radial=0.0,
                         period_s: float = 5553.0, window_s: float | None = None, noise: float = 0.0):
    """Smooth synthetic calibration arcs for the empirical covariance (``ErrorArcs``, 5 s): sinusoids
    at 0.3, 1 and 2 cycles per ``period_s`` of random amplitude and phase per axis, the along-track
    axis plus ``along_from_radial`` times the radial one (correlated axes), white ``noise``."""
    import numpy as np

    from inference.noise.empirical import ErrorArcs

    rng = np.random.default_rng(seed)
    t = np.arange(0.0, hours * 3600.0 + 1e-9, 5.0)
    out = []
    for _ in range(arcs):
        x = np.zeros((t.size, 3))
        for f_cpr in (0.3, 1.0, 2.0):
            x += rng.uniform(*amplitude, 3) * np.cos(2 * np.pi * f_cpr * t[:, None] / period_s + rng.uniform(0, 2 * np.pi, 3))
        x[:, 1] += along_from_radial * x[:, 0]
        out.append(x + (rng.normal(0.0, noise, x.shape) if noise else 0.0))
    return ErrorArcs(np.stack(out), 5.0, tuple(90.0 * k for k in range(arcs)), window_s=window_s)


def build_scenario(base: "str | Scenario" = "seed000-example", **overrides) -> Scenario:
    """:func:`scenario_document` validated into a :class:`~oed.scenario.Scenario`
    (source ``"<dict>"``); every override key and value is checked by the parser."""
    return scenario_from_dict(scenario_document(base, **overrides))


@pytest.fixture(scope="session")
def builtin():
    """``builtin(name)``: the built-in scenario ``name``, loaded once per session."""
    cache: dict[str, Scenario] = {}

    def get(name: str) -> Scenario:
        if name not in BUILTIN_SCENARIOS:
            raise KeyError(f"{name!r} is not a built-in scenario ({', '.join(BUILTIN_SCENARIOS)})")
        if name not in cache:
            cache[name] = load_scenario(name)
        return cache[name]

    return get


@pytest.fixture(scope="session")
def seed000(builtin) -> Scenario:
    """Seed 000's example (Table 2, Section 7): 97 measurements over 16 h, 8 h firing."""
    return builtin("seed000-example")


@pytest.fixture(scope="session")
def single_segment(builtin) -> Scenario:
    """Seed 001's single-segment case (Section IV.A / Table 1)."""
    return builtin("single-segment")


@pytest.fixture(scope="session")
def make_scenario():
    """The factory :func:`build_scenario`: ``make_scenario(base, **overrides)``."""
    return build_scenario


@pytest.fixture(scope="session")
def short_arc() -> Scenario:
    """Seed 000's orbit, 3 h, 25 um/s^2 over [0, 1.5] h, 19 measurements (10 min)."""
    return build_scenario("seed000-example", name="short-arc", **SHORT_ARC)


@pytest.fixture(scope="session")
def simulated_arc():
    """``(scenario, truth)``: the short arc (truth seed 4) simulated once with brahe's
    high-fidelity truth (JGM-3 70x70, NRLMSISE-00, SRP, Sun and Moon)."""
    from inference.truth.simulate import simulate_truth

    sc = build_scenario("seed000-example", name="short-arc", **SHORT_ARC, **{"truth.seed": 4})
    return sc, simulate_truth(sc)
