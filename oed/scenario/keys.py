"""Every key of a scenario file as data: its table, kind, default and meaning.

The parser (:mod:`oed.scenario.parse`, :mod:`oed.scenario.maneuver`) takes the allowed keys of
each table from :data:`KEYS`, so a key cannot be accepted without being documented here, and
the manual's scenario reference is generated from it (:func:`reference_markdown`, called by
the documentation build).  The defaults of the tables that are dataclasses (``[spacecraft]``,
``[prior]``, ``[design]``, ``[inference]``, ``[truth]``) are read from the dataclass itself;
the others are written here and checked against the parser by ``tests/core/test_scenario_keys.py``.

Examples:
    >>> sorted(table_keys("maneuver.campaign"))[:3]
    ['arg_latitude_deg', 'count', 'duty_cycle']
    >>> default_text(key("design", "criterion"))
    '"A"'
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from oed.scenario.model import (
    CRITERIA,
    DEFAULT_KERNEL,
    DESIGN_MODELS,
    KERNEL_MODES,
    OPTIMIZE,
    OUTLIER_ACTIONS,
    Design,
    InferenceSettings,
    Prior,
    Spacecraft,
    TruthSettings,
)

__all__ = ["Key", "Words", "KEYS", "TABLES", "DATACLASS_TABLES", "REQUIRED", "table_keys", "key", "default_of",
           "default_text", "reference_markdown"]

REQUIRED = "required"
"""The default of a key that must be given."""

NO_DEFAULT = "-"
"""The default of an optional key with no value when absent (an alternative of another key)."""


class Words(str):
    """A default described in words (printed as it is), not a TOML value."""

DATACLASS_TABLES = {"spacecraft": Spacecraft, "prior": Prior, "design": Design, "inference": InferenceSettings,
                    "truth": TruthSettings}
"""The tables parsed into a dataclass field by field: their defaults are the dataclass's."""


@dataclass(frozen=True)
class Key:
    """One scenario key.

    Attributes:
        table: ``""`` for the top level, else the table (``"orbit"``, ``"maneuver.campaign"``).
        name: the key.
        kind: what it takes (``number``, ``integer``, ``string``, ``boolean``, ``table``, lists).
        doc: what it means, with its unit (the unit is also in the key's suffix).
        default: the value when absent (:data:`REQUIRED`, :data:`NO_DEFAULT` or the value);
            ``None`` for a dataclass table, whose default is the dataclass's.
        when_absent: how an absent ``None`` default behaves, in words.
        choices: the accepted strings of a string key.
    """

    table: str
    name: str
    kind: str
    doc: str
    default: object = None
    when_absent: str = ""
    choices: tuple = ()


TABLES = {
    "": "The top level of the file: the scenario's name and its tables.",
    "orbit": "The initial osculating orbit in the inertial frame (GCRF/EME2000): either Keplerian elements "
             "or a circular orbit (`altitude_km` with `inclination_deg`).",
    "spacecraft": "Mass and surfaces of the spacecraft; the mass turns an estimated acceleration into a thrust "
                  "(mN) in every headline, the surfaces drive the truth simulator's drag and SRP.",
    "maneuver": "The measurement period and the thrust-on segments, each with one estimated acceleration "
                "magnitude; list the segments (`segments_h`) or give a firing pattern (`[maneuver.campaign]`).",
    "maneuver.campaign": "A firing pattern expanded into `maneuver.segments_h`: by period, every N revolutions "
                         "at an argument of latitude, or every N sunlit passes.",
    "measurements": "When the GPS fixes are taken and how noisy they are: exactly one of `count`, "
                    "`interval_min` or `times_s`.",
    "prior": "The designer's Gaussian prior (1-sigma; seed 001 Eq. 8). Omit a key, or the table, for no "
             "prior information on that group.",
    "design": "What `thrust-oed schedule` minimises and the mission's constraints on the plan.",
    "inference": "The inference engine (seed 000): priors, ensemble, the dynamics model and the "
                 "modelling-error kernel or covariance.",
    "inference.gp_bands": "Low-frequency components of the modelling-error kernel (`[[inference.gp_bands]]`, "
                          "one table per band; written by `thrust-oed calibrate --error full`).",
    "truth": "The independent high-fidelity truth of `thrust-oed simulate` (brahe).",
}
"""Each table and what it holds, in the order of the reference."""

_ENUM = ", ".join

KEYS: tuple[Key, ...] = (
    # -- top level ------------------------------------------------------------------------------
    Key("", "name", "string", "The scenario's name, used in messages and output files.",
        Words("the file's stem")),
    Key("", "orbit", "table", "The initial orbit.", REQUIRED),
    Key("", "spacecraft", "table", "Mass and surfaces.", Words("the `[spacecraft]` defaults")),
    Key("", "maneuver", "table", "Measurement period and thrust segments.", REQUIRED),
    Key("", "measurements", "table", "The measurement plan.", REQUIRED),
    Key("", "prior", "table", "The designer's prior.", Words("no prior information")),
    Key("", "design", "table", "The design goal and constraints.", Words("the `[design]` defaults")),
    Key("", "inference", "table", "The inference engine.", Words("the `[inference]` defaults")),
    Key("", "truth", "table", "The truth simulator.", Words("the `[truth]` defaults")),
    # -- [orbit] --------------------------------------------------------------------------------
    Key("orbit", "epoch", "string", "Epoch of the initial state, ISO 8601 (a trailing `Z` or no zone: UTC).",
        "2022-01-01T00:00:00Z"),
    Key("orbit", "semi_major_axis_km", "number", "Osculating semi-major axis, km.", NO_DEFAULT),
    Key("orbit", "eccentricity", "number", "Osculating eccentricity, 0 <= e < 1.", NO_DEFAULT),
    Key("orbit", "inclination_deg", "number", "Inclination, 0..180 deg.", REQUIRED),
    Key("orbit", "raan_deg", "number", "Right ascension of the ascending node, deg.", 0.0),
    Key("orbit", "arg_perigee_deg", "number", "Argument of perigee, deg.", NO_DEFAULT),
    Key("orbit", "mean_anomaly_deg", "number", "Mean anomaly, deg.", NO_DEFAULT),
    Key("orbit", "altitude_km", "number", "Circular orbit instead of the Keplerian elements: altitude above "
        "R = 6378.1363 km (the JGM-3 radius), km.", NO_DEFAULT),
    Key("orbit", "arg_latitude_deg", "number", "Circular orbit only: initial argument of latitude, deg.", 0.0),
    # -- [spacecraft] ---------------------------------------------------------------------------
    Key("spacecraft", "mass_kg", "number", "Mass, kg, in (0, 1e6]; F = m a in every headline."),
    Key("spacecraft", "drag_area_m2", "number", "Drag area, m^2, in [0, 1000]."),
    Key("spacecraft", "cd", "number", "Drag coefficient, in [0, 10]."),
    Key("spacecraft", "srp_area_m2", "number", "Solar-radiation-pressure area, m^2, in [0, 1000]."),
    Key("spacecraft", "cr", "number", "Reflectivity coefficient 1 + reflectivity, in [0, 2]."),
    Key("spacecraft", "mass_sigma_kg", "number", "1-sigma of the mass, kg, below the mass; carried into the "
        "thrust's sigma: sigma_F = sqrt((m sigma_a)^2 + (a sigma_m)^2)."),
    # -- [maneuver] -----------------------------------------------------------------------------
    Key("maneuver", "duration_h", "number", "Measurement period T, h.", REQUIRED),
    Key("maneuver", "segments_h", "list of [start, end]", "Thrust-on intervals, h, ordered and "
        "non-overlapping inside [0, T]; one acceleration parameter each.", Words("required without a campaign")),
    Key("maneuver", "campaign", "table", "A firing pattern instead of `segments_h` (`[maneuver.campaign]`).",
        NO_DEFAULT),
    Key("maneuver", "true_acceleration_um_s2", "list of numbers", "The true thrust acceleration per segment, "
        "um/s^2, used only by `simulate` (in a campaign one number serves every firing).", NO_DEFAULT),
    Key("maneuver", "estimate_drag", "boolean", "Estimate the drag; it needs a thrust-free phase (seed 001, "
        "Section III).", True),
    Key("maneuver", "thrust_pitch_deg", "list of numbers", "Planned thrust direction per segment: pitch from "
        "along-track toward +R, deg, |angle| <= 90.", Words("0 per segment (along-track)")),
    Key("maneuver", "thrust_yaw_deg", "list of numbers", "Planned thrust direction per segment: yaw toward "
        "+W (cross-track), deg, |angle| <= 90.", Words("0 per segment (along-track)")),
    Key("maneuver", "thrust_model", "string", "`\"common\"` (one thruster): the results also give the "
        "firings' common thrust, its drift and their spread, with a test that they share one thrust.",
        "per-firing", choices=("per-firing", "common")),
    Key("maneuver", "thrust_drift", "boolean", "`thrust_model = \"common\"`: estimate a linear drift of the "
        "common thrust.", Words("on from three firings")),
    Key("maneuver", "firing_spread_um_s2", "number", "`thrust_model = \"common\"`: the firing-to-firing "
        "spread of the thrust, um/s^2.", Words("integrated out")),
    # -- [maneuver.campaign] --------------------------------------------------------------------
    Key("maneuver.campaign", "first_start_h", "number", "The first firing starts here (or at the first "
        "trigger after it), h.", 0.0),
    Key("maneuver.campaign", "period_h", "number", "Start-to-start period of the firings, h; or "
        "`every_orbits`.", NO_DEFAULT),
    Key("maneuver.campaign", "every_orbits", "integer", "A firing every N revolutions (at `arg_latitude_deg`) "
        "or every N sunlit passes (`sunlit = true`); or `period_h`.", NO_DEFAULT),
    Key("maneuver.campaign", "arg_latitude_deg", "number", "`every_orbits`: each firing starts when the "
        "osculating argument of latitude (two-body + J2) reaches this angle, deg.", 0.0),
    Key("maneuver.campaign", "sunlit", "boolean", "`every_orbits`: start each firing at the exit from the "
        "Earth's shadow (conical, brahe's Sun).", False),
    Key("maneuver.campaign", "length_h", "number", "Length of each firing, h; or `duty_cycle`. A sunlit "
        "campaign without it fires for the whole pass.", NO_DEFAULT),
    Key("maneuver.campaign", "duty_cycle", "number", "Fraction of the period on, in (0, 1); or "
        "`length_h`.", NO_DEFAULT),
    Key("maneuver.campaign", "count", "integer", "Number of firings.",
        Words("every firing that ends within `duration_h`")),
    # -- [measurements] -------------------------------------------------------------------------
    Key("measurements", "count", "integer", "Uniform schedule `linspace(0, T, count)`, both ends included "
        "(seed 001's constant columns).", NO_DEFAULT),
    Key("measurements", "interval_min", "number", "A fix every interval from t = 0 up to T, min (seed 000: "
        "97 fixes over 16 h at 10 min).", NO_DEFAULT),
    Key("measurements", "times_s", "list of numbers", "Explicit times, s since the epoch.", NO_DEFAULT),
    Key("measurements", "min_spacing_min", "number", "Minimum spacing between fixes, min (a design "
        "constraint).", 0.0),
    Key("measurements", "sigma_m", "number", "1-sigma GPS position noise per axis, m.", REQUIRED),
    Key("measurements", "blackout_h", "list of [start, end]", "Windows where no fix can be taken, h.", []),
    # -- [prior] --------------------------------------------------------------------------------
    Key("prior", "position_sigma_m", "number", "Initial radial and along-track position, m.",
        when_absent="no prior information"),
    Key("prior", "velocity_sigma_m_s", "number", "Initial radial and along-track velocity, m/s.",
        when_absent="no prior information"),
    Key("prior", "acceleration_sigma_um_s2", "number", "Each thrust segment's acceleration and the drag, "
        "um/s^2.", when_absent="no prior information"),
    Key("prior", "drag_sigma_um_s2", "number", "Drag only, overriding `acceleration_sigma_um_s2`, um/s^2.",
        when_absent="`acceleration_sigma_um_s2`"),
    # -- [design] -------------------------------------------------------------------------------
    Key("design", "criterion", "string", "A-optimal (trace), D-optimal (log det) or one parameter's variance "
        "of the posterior covariance of `parameters`.", choices=CRITERIA),
    Key("design", "parameters", "list of strings", "The parameters the criterion covers (e.g. `[\"a2\"]`; "
        "`variance` takes exactly one).", when_absent="all thrust segments"),
    Key("design", "optimize", "string", "What is optimised: the measurement times, the segment timing or "
        "both.", choices=OPTIMIZE),
    Key("design", "min_segment_h", "number", "Segment timing: minimum firing length, h."),
    Key("design", "firing_budget_h", "number", "Segment timing: total firing time, h.",
        when_absent="the scenario's"),
    Key("design", "min_coast_h", "number", "Segment timing: final thrust-free phase, h, so drag and thrust "
        "stay separable.", when_absent="the scenario's"),
    Key("design", "grid_step_s", "number", "Time grid of the convex relaxation, s (its bound is certified on a "
        "10 s grid)."),
    Key("design", "multistart", "integer", "Random IPOPT starts on top of the relaxation's."),
    Key("design", "model", "string", "`\"cw\"`: Clohessy-Wiltshire with white GPS noise (seed 001); "
        "`\"full\"`: the full dynamics with the modelling error (`schedule --model full`).",
        choices=DESIGN_MODELS),
    Key("design", "optimize_direction", "boolean", "Full model: also design each segment's thrust pitch "
        "and yaw (`schedule --direction`)."),
    Key("design", "max_off_axis_deg", "number", "Bound on |pitch| and |yaw| from along-track, deg, in (0, 90]."),
    Key("design", "target_sigma_um_s2", "number", "In flight: the 1-sigma each thrust must reach, um/s^2 "
        "(`update` and `replan` say when it is met, or that it cannot be in the campaign).",
        when_absent="no target"),
    # -- [inference] ----------------------------------------------------------------------------
    Key("inference", "ensemble_size", "integer", "Members of the ensemble methods (a floor of "
        "max(d + 3, 10 p) applies)."),
    Key("inference", "seed", "integer", "Random seed of the ensemble."),
    Key("inference", "kernel", "string", "The modelling error: `\"empirical\"`, the covariance of this "
        "orbit's own model error (calibrated at first use and cached); `\"auto\"`, a kernel fitted the same "
        "way; `\"explicit\"`, the `gp_*` keys as given (seed 000 Table 3 where absent). The default is "
        "`\"empirical\"` when no `gp_*` key is given, else `\"explicit\"`.", choices=KERNEL_MODES),
    Key("inference", "gravity_degree", "integer", "Degree and order of the model's JGM-3 gravity."),
    Key("inference", "step_s", "number", "Integration step, s (the grid also passes through every fix and "
        "switch)."),
    Key("inference", "drag_density", "string", "`\"nrlmsise\"`: exponential in altitude times NRLMSISE-00's "
        "variation around and along the orbit; `\"exponential\"`: in altitude only; `\"constant\"`: seed 000 "
        "Eq. 9 (the built-ins).", choices=("constant", "exponential", "nrlmsise")),
    Key("inference", "drag_scale_height_km", "number", "Density scale height of the exponential, km.",
        when_absent="NRLMSISE-00's at the orbit, epoch and space weather"),
    Key("inference", "position_sigma_m", "number", "Prior: initial position about the first fix, 1-sigma, m."),
    Key("inference", "velocity_width_m_s", "number", "Prior: width of the initial velocity about a two-point "
        "fit, m/s."),
    Key("inference", "drag_range_um_s2", "[low, high]", "Prior: drag range, um/s^2."),
    Key("inference", "thrust_range_um_s2", "[low, high]", "Prior: thrust range, um/s^2."),
    Key("inference", "gp_scale_um_s2", "3 numbers", "Kernel scale, radial / along-track / cross-track, um/s^2 "
        "(default: seed 000 Table 3)."),
    Key("inference", "gp_length_s", "3 numbers", "Kernel length, radial / along-track / cross-track, s."),
    Key("inference", "gp_kernel", "3 strings", "Kernel shape per axis: `\"eq\"` (exponentiated quadratic) or "
        "`\"deq\"` (its derivative)."),
    Key("inference", "gp_floor_um_s2", "3 numbers", "White floor of the kernel per axis, um/s^2."),
    Key("inference", "gp_bands", "array of tables", "Low-frequency bands of the kernel "
        "(`[[inference.gp_bands]]`)."),
    Key("inference", "error_series", "string", "An `.npz` of calibration arcs' model error: the empirical "
        "covariance from that file (relative to the TOML).", when_absent="none (the kernel)"),
    Key("inference", "process_noise", "boolean", "Sample the modelling error in the ensemble members."),
    Key("inference", "position_prior", "string", "Prior kind of the initial position: `\"gaussian\"` or "
        "`\"uniform\"` (same mean and standard deviation)."),
    Key("inference", "velocity_prior", "string", "Prior kind of the initial velocity."),
    Key("inference", "drag_prior", "string", "Prior kind of the drag."),
    Key("inference", "thrust_prior", "string", "Prior kind of the thrust."),
    Key("inference", "chunk_size", "integer", "Members propagated per batch (bounds memory)."),
    Key("inference", "outliers", "string", "Glitched fixes: flag them, or reject them and refit "
        "(`infer --reject-outliers`).", choices=OUTLIER_ACTIONS),
    Key("inference", "outlier_sigma", "number", "Flag a fix whose glitch score exceeds this many equivalent "
        "normal sigmas."),
    # -- [[inference.gp_bands]] -----------------------------------------------------------------
    Key("inference.gp_bands", "frequency_cpr", "number", "Band centre, cycles per revolution, >= 0.", REQUIRED),
    Key("inference.gp_bands", "length_s", "number", "Envelope length, s.", REQUIRED),
    Key("inference.gp_bands", "scale_um_s2", "3 numbers", "Band scale, radial / along-track / cross-track, "
        "um/s^2.", REQUIRED),
    # -- [truth] --------------------------------------------------------------------------------
    Key("truth", "gravity_degree", "integer", "Degree and order of the truth's JGM-3 gravity."),
    Key("truth", "drag", "boolean", "NRLMSISE-00 drag."),
    Key("truth", "srp", "boolean", "Cannonball SRP with eclipses."),
    Key("truth", "third_body", "list of strings", "Third bodies: `\"sun\"` and/or `\"moon\"`."),
    Key("truth", "f107", "number", "Static F10.7 solar flux, sfu."),
    Key("truth", "f107a", "number", "Static 81-day mean F10.7, sfu."),
    Key("truth", "kp", "number", "Static Kp geomagnetic index."),
    Key("truth", "noise_sigma_m", "number", "GPS noise of the simulated fixes per axis, m.",
        when_absent="`measurements.sigma_m`"),
    Key("truth", "seed", "integer", "Random seed of the simulated noise."),
)
"""Every scenario key, table by table."""


def table_keys(table: str) -> set[str]:
    """The keys allowed in ``table`` (``""``: the top level), as the parser checks them."""
    return {k.name for k in KEYS if k.table == table}


def key(table: str, name: str) -> Key:
    """The :class:`Key` ``name`` of ``table``."""
    for k in KEYS:
        if k.table == table and k.name == name:
            return k
    raise KeyError(f"{table}.{name}")


def default_of(k: Key):
    """The default value of ``k``: the dataclass field's for a dataclass table, else ``k.default``."""
    cls = DATACLASS_TABLES.get(k.table)
    if cls is None:
        return k.default
    field = {f.name: f for f in dataclasses.fields(cls)}[k.name]
    if field.default is not dataclasses.MISSING:
        return field.default
    return field.default_factory()  # pragma: no cover - no such field today


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return f"{v:.6g}" if v != int(v) else f"{v:.1f}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return str(v)


def default_text(k: Key) -> str:
    """The default of ``k`` as the reference prints it (TOML for a value, words otherwise)."""
    v = default_of(k)
    if v is None:
        return k.when_absent or "none"
    if v in (REQUIRED, NO_DEFAULT):
        return v
    if isinstance(v, Words):
        return str(v)
    if (k.table, k.name) == ("inference", "kernel"):  # the parser's default without gp_* keys
        return f"{_toml(DEFAULT_KERNEL)} ({_toml(v)} with `gp_*` keys)"
    return _toml(v)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def reference_markdown(heading_level: int = 2) -> str:
    """The scenario reference: one Markdown table per scenario table, every key with its kind,
    default and meaning (the documentation build puts it into the manual)."""
    h = "#" * heading_level
    out = []
    for table, about in TABLES.items():
        title = "Top level" if not table else (f"[[{table}]]" if table == "inference.gp_bands" else f"[{table}]")
        out += [f"{h} `{title}`" if table else f"{h} {title}", "", about, "",
                "| key | kind | default | meaning |", "| --- | --- | --- | --- |"]
        for k in (k for k in KEYS if k.table == table):
            meaning = k.doc + (f" One of: {_ENUM(f'`{c}`' for c in k.choices)}." if k.choices else "")
            out.append(f"| `{k.name}` | {k.kind} | {_cell(default_text(k))} | {_cell(meaning)} |")
        out.append("")
    return "\n".join(out)
