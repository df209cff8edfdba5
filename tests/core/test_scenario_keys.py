"""The scenario-key table (oed.scenario.keys) against the parser: the same keys in every table,
the same defaults, and a reference that lists them all."""

from __future__ import annotations

import copy
import dataclasses
import re

import pytest

from oed.scenario import ScenarioError, load_scenario, scenario_from_dict
from oed.scenario.keys import DATACLASS_TABLES, KEYS, NO_DEFAULT, REQUIRED, TABLES, Words, default_of, key, \
    reference_markdown, table_keys

BASE = {
    "orbit": {"altitude_km": 425.0, "inclination_deg": 52.0},
    "maneuver": {"duration_h": 10.0, "segments_h": [[0.0, 5.0]]},
    "measurements": {"count": 50, "sigma_m": 10.0},
}


def _doc(**tables) -> dict:
    d = copy.deepcopy(BASE)
    for name, t in tables.items():
        d[name] = t
    return d


def _allowed_in_error(doc: dict) -> set[str]:
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(doc)
    m = re.search(r"\(allowed in \[.*?\]: ([^)]*)\)$", str(exc.value))
    assert m, str(exc.value)
    return set(m.group(1).split(", "))


@pytest.mark.parametrize("table", [t for t in TABLES if t])
def test_the_parser_allows_exactly_the_keys_of_the_table(table):
    """A misspelt key is refused with the allowed list, which is the table's."""
    if table == "maneuver.campaign":
        doc = _doc(maneuver={"duration_h": 10.0, "campaign": {"periodh": 3.0}})
    elif table == "inference.gp_bands":
        doc = _doc(inference={"gp_bands": [{"frequency_cpr": 1.0, "length_s": 5e3, "scale_um_s2": [1, 1, 1],
                                            "lenght_s": 1.0}]})
    else:
        doc = _doc(**{table: {**BASE.get(table, {}), "no_such_key": 1}})
    assert _allowed_in_error(doc) == table_keys(table)
    top = _allowed_in_error({**BASE, "no_such_table": {}})
    assert top == table_keys("")


@pytest.mark.parametrize("table", sorted(DATACLASS_TABLES))
def test_dataclass_tables_take_their_defaults_from_the_dataclass(table):
    cls = DATACLASS_TABLES[table]
    assert table_keys(table) == {f.name for f in dataclasses.fields(cls)}
    for k in (k for k in KEYS if k.table == table):
        assert k.default is None, f"{table}.{k.name}: the dataclass holds the default, not the table"
        assert default_of(k) == getattr(cls(), k.name)


def test_written_defaults_are_the_parsers():
    """Every default written in the table (not in words) is what the parser gives an absent key."""
    sc = scenario_from_dict(_doc())
    assert sc.orbit.epoch.isoformat().replace("+00:00", "Z") == default_of(key("orbit", "epoch"))
    assert sc.orbit.raan_deg == default_of(key("orbit", "raan_deg"))
    assert sc.orbit.mean_anomaly_deg == default_of(key("orbit", "arg_latitude_deg"))  # circular: u stored as M
    assert sc.measurements.min_spacing_min == default_of(key("measurements", "min_spacing_min"))
    assert list(sc.measurements.blackout_h) == default_of(key("measurements", "blackout_h"))
    assert sc.maneuver.estimate_drag is default_of(key("maneuver", "estimate_drag"))
    assert sc.maneuver.thrust_model == default_of(key("maneuver", "thrust_model"))
    assert sc.maneuver.thrust_pitch_deg == sc.maneuver.thrust_yaw_deg == (0.0,)
    assert sc.inference.kernel == "empirical"  # the reference's "empirical (explicit with gp_* keys)"
    camp = {"period_h": 3.0, "length_h": 1.0, "count": 2}
    sc = scenario_from_dict(_doc(maneuver={"duration_h": 10.0, "campaign": camp}))
    assert sc.maneuver.segments_h[0][0] == default_of(key("maneuver.campaign", "first_start_h"))
    written = [k for k in KEYS if k.table not in DATACLASS_TABLES and not isinstance(k.default, Words)
               and k.default not in (REQUIRED, NO_DEFAULT)]
    checked = {("orbit", "epoch"), ("orbit", "raan_deg"), ("orbit", "arg_latitude_deg"),
               ("measurements", "min_spacing_min"), ("measurements", "blackout_h"), ("maneuver", "estimate_drag"),
               ("maneuver", "thrust_model"), ("maneuver.campaign", "first_start_h"),
               ("maneuver.campaign", "arg_latitude_deg"), ("maneuver.campaign", "sunlit")}
    assert {(k.table, k.name) for k in written} == checked


def test_required_keys_are_required():
    for k in (k for k in KEYS if k.default == REQUIRED and k.table in ("", "orbit", "maneuver", "measurements")):
        doc = _doc()
        if k.table:
            doc[k.table] = {n: v for n, v in doc[k.table].items() if n != k.name}
        else:
            del doc[k.name]
        with pytest.raises(ScenarioError, match=k.name):
            scenario_from_dict(doc)


def test_the_reference_lists_every_key_and_the_builtins_use_only_listed_keys():
    text = reference_markdown()
    for k in KEYS:
        assert f"| `{k.name}` |" in text
    for t in TABLES:
        if t:
            assert f"`[{t}]`" in text or f"`[[{t}]]`" in text
    sc = load_scenario("campaign-4day")
    assert set(sc.raw["maneuver"]["campaign"]) <= table_keys("maneuver.campaign")
