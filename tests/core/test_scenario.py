"""The scenario file: the issue's keys accepted as written, and every bad input a clear
error naming the input."""

import dataclasses
import textwrap

import numpy as np
import pytest

from oed.cli import main
from oed.scenario import ScenarioError, load_scenario, scenario_from_dict

ISSUE_EXAMPLE = textwrap.dedent('''
    name = "single-segment"
    [orbit]
    epoch = "2022-01-01T00:00:00Z"        # UTC
    semi_major_axis_km = 6789.0488
    eccentricity = 0.0003393
    inclination_deg = 51.6441
    raan_deg = 76.2242
    arg_perigee_deg = 119.8379
    mean_anomaly_deg = 30.2224

    [spacecraft]
    mass_kg = 4.0
    drag_area_m2 = 0.1
    cd = 1.0
    srp_area_m2 = 0.1
    cr = 1.0

    [maneuver]
    duration_h = 10.0                     # measurement period T
    segments_h = [[0.0, 5.0]]             # thrust-on intervals, along-track; one acceleration parameter each
    true_acceleration_um_s2 = [25.0]      # used only by simulation

    [measurements]
    count = 50                            # or interval_min = 10, or times_s = [...]
    min_spacing_min = 5.0
    sigma_m = 33.333                      # 1-sigma per axis

    [prior]                               # Gaussian, 1-sigma; omit a key (or the table) for no prior information
    position_sigma_m = 33.333
    velocity_sigma_m_s = 0.33333
    acceleration_sigma_um_s2 = 8.3333
''')


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_issue_example_loads(tmp_path):
    sc = load_scenario(write(tmp_path, ISSUE_EXAMPLE))
    assert sc.name == "single-segment"
    assert sc.orbit.semi_major_axis_m == pytest.approx(6789048.8)
    assert sc.maneuver.segments_s.tolist() == [[0.0, 18000.0]]
    assert sc.measurement_count == 50
    assert sc.uniform_times_s()[-1] == 36000.0
    assert sc.prior.velocity_sigma_m_s == 0.33333


def test_circular_orbit_and_interval_schedule():
    sc = load_scenario("seed000-example")
    assert sc.measurement_count == 97  # seed 000: 97 measurements over 16 h at 10 min
    ss = load_scenario("single-segment")
    assert ss.orbit.eccentricity == 0 and ss.orbit.semi_major_axis_m == pytest.approx(6378136.3 + 425e3)


def test_all_builtins_load():
    for name in ("single-segment", "three-segment", "three-segment-a2", "seed000-example"):
        assert load_scenario(name).name == name


def replace(text, old, new):
    assert old in text, old
    return text.replace(old, new)


BAD = [
    ("count = 50", "count = 200", "measurements.count"),                      # m dt_min > T
    ("segments_h = [[0.0, 5.0]]", "segments_h = [[0.0, 5.0], [4.0, 6.0]]", "overlaps"),
    ("segments_h = [[0.0, 5.0]]", "segments_h = [[8.0, 12.0]]", "outside the measurement period"),
    ("segments_h = [[0.0, 5.0]]", "segments_h = [[0.0, 10.0]]", "drag and thrust cannot be"),
    ("sigma_m = 33.333", "sigma_m = 0.0", "measurements.sigma_m"),
    ("sigma_m = 33.333", "sigma_m = -1.0", "measurements.sigma_m"),
    ("position_sigma_m = 33.333", "position_sigma_m = 0", "prior.position_sigma_m"),
    ("eccentricity = 0.0003393", "ecentricity = 0.0003393", "did you mean 'eccentricity'"),
    ("mass_kg = 4.0", "mass_kg = \"four\"", "spacecraft.mass_kg"),
    ("[prior]", "[priors]", "unknown key 'priors'"),
    ("count = 50", "count = 50\ninterval_min = 10", "exactly one of"),
    ("true_acceleration_um_s2 = [25.0]", "true_acceleration_um_s2 = [25.0, 3.0]", "one value per segment"),
    ('epoch = "2022-01-01T00:00:00Z"', 'epoch = "yesterday"', "orbit.epoch"),
    ("semi_major_axis_km = 6789.0488", "semi_major_axis_km = 6000.0", "inside the Earth"),
]


@pytest.mark.parametrize("old,new,message", BAD)
def test_bad_inputs_name_the_input(tmp_path, old, new, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(write(tmp_path, replace(ISSUE_EXAMPLE, old, new)))


def test_unknown_criterion_and_parameter(tmp_path):
    with pytest.raises(ScenarioError, match="design.criterion"):
        load_scenario(write(tmp_path, ISSUE_EXAMPLE + '\n[design]\ncriterion = "E"\n'))
    with pytest.raises(ScenarioError, match="unknown parameter 'a7'"):
        load_scenario(write(tmp_path, ISSUE_EXAMPLE + '\n[design]\nparameters = ["a7"]\n'))


def test_unreadable_and_missing_files(tmp_path):
    with pytest.raises(ScenarioError, match="not readable as TOML"):
        load_scenario(write(tmp_path, "name = [unterminated"))
    with pytest.raises(ScenarioError, match="no such file and not a built-in"):
        load_scenario(tmp_path / "nope.toml")


def test_times_s_validation(make_scenario):
    """measurements.times_s goes through oed.measurements.check_times: the message names
    the entry as a key and prints plain numbers."""

    def scenario(times_s, **measurements):  # seed 001's orbit, 1 h, explicit times
        return make_scenario("single-segment", name="scenario", prior=None,
                             **{"maneuver.duration_h": 1.0, "maneuver.segments_h": [[0.0, 0.5]],
                                "maneuver.true_acceleration_um_s2": None},
                             measurements={"times_s": times_s, "sigma_m": 1.0, **measurements})

    with pytest.raises(ScenarioError, match=r"^measurements.times_s\[2\]: time goes backwards: 50 s after 100 s"):
        scenario([0.0, 100.0, 50.0])
    with pytest.raises(ScenarioError, match=r"^measurements.times_s\[2\]: time 4000 s lies outside the maneuver "
                                            r"\[0, 3600\] s$"):
        scenario([0.0, 100.0, 4000.0])
    with pytest.raises(ScenarioError, match=r"^measurements.times_s\[2\]: duplicate time"):
        scenario([0.0, 100.0, 100.0])
    with pytest.raises(ScenarioError, match=r"^measurements.times_s\[0\]: time -1 s is before the scenario epoch"):
        scenario([-1.0, 100.0])
    with pytest.raises(ScenarioError, match=r"^measurements.times_s\[1\]: expected a number"):
        scenario([0.0, "100"])
    with pytest.raises(ScenarioError, match=r"^measurements.times_s\[1\]: 100 s follows 0 s by 100 s, less than "
                                            r"min_spacing_min = 2 min$"):
        scenario([0.0, 100.0, 200.0], min_spacing_min=2.0)
    sc = scenario([0.0, 120.0, 3000.0], min_spacing_min=2.0)
    np.testing.assert_array_equal(sc.uniform_times_s(), [0.0, 120.0, 3000.0])


def test_builtins_are_the_packaged_toml_files():
    """Every file in oed/scenario/builtin is a listed built-in and vice versa; each file's
    text is what `thrust-oed scenarios NAME` prints and parses to that scenario."""
    import tomllib
    from importlib import resources

    from oed.scenario import BUILTIN_SCENARIOS, builtin_toml

    files = {p.name for p in resources.files("oed.scenario").joinpath("builtin").iterdir()}
    assert files == {f"{n}.toml" for n in BUILTIN_SCENARIOS}
    for name in BUILTIN_SCENARIOS:
        text = builtin_toml(name)
        assert tomllib.loads(text)["name"] == name
        sc = load_scenario(name)
        assert sc.source == f"builtin:{name}"
        assert sc == scenario_from_dict(tomllib.loads(text), source=f"builtin:{name}")
    a2 = load_scenario("three-segment-a2")
    assert (a2.design.criterion, a2.design.parameters) == ("variance", ("a2",))
    assert a2.measurements.sigma_m == pytest.approx(100.0 / 3.0, rel=1e-15)  # seed 001, Eq. 9
    with pytest.raises(ScenarioError, match="'nope': not a built-in scenario"):
        builtin_toml("nope")


def test_scenarios_command_prints_the_toml(capsys):
    from oed.scenario import builtin_toml

    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "single-segment     T = 10 h, segments [[0.0, 5.0]] h, 50 measurements",
        "three-segment      T = 16 h, segments [[0.0, 4.0], [4.0, 8.0], [8.0, 12.0]] h, 50 measurements",
        "three-segment-a2   T = 16 h, segments [[0.0, 4.0], [4.0, 8.0], [8.0, 12.0]] h, 50 measurements",
        "seed000-example    T = 16 h, segments [[0.0, 8.0]] h, 97 measurements",
        "seed000-calibrated T = 16 h, segments [[0.0, 8.0]] h, 97 measurements",
        "campaign-4day      T = 96 h, 8 firings of 3 h, from 1.00 h to 88.00 h, 2881 measurements",
        "campaign-7day      T = 168 h, 16 firings of 3 h, from 0.90 h to 166.04 h, 10081 measurements",
    ]
    assert main(["scenarios", "seed000-example"]) == 0
    out = capsys.readouterr().out
    assert out == builtin_toml("seed000-example").strip() + "\n"
    assert "interval_min = 10.0" in out and out.startswith('name = "seed000-example"')
    assert main(["scenarios", "nope"]) == 2
    assert "not a built-in scenario" in capsys.readouterr().err


def test_cli_reports_scenario_errors(tmp_path, capsys):
    bad = write(tmp_path, replace(ISSUE_EXAMPLE, "sigma_m = 33.333", "sigma = 33.333"))
    code = main(["schedule", str(bad), "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err
    assert "measurements.sigma" in err


def test_test_arc_factory(make_scenario, seed000, short_arc):
    """The conftest factory: a built-in's document with keys set, tables replaced and keys
    removed, validated like any scenario file."""
    assert make_scenario("seed000-example") == seed000.replace(source="<dict>")
    assert short_arc.name == "short-arc" and short_arc.orbit == seed000.orbit
    assert (short_arc.maneuver.duration_h, short_arc.maneuver.segments_h) == (3.0, ((0.0, 1.5),))
    assert short_arc.measurement_count == 19 and short_arc.measurements == seed000.measurements
    sc = make_scenario("single-segment", prior=None, measurements={"interval_min": 10.0, "sigma_m": 2.0},
                       **{"orbit.altitude_km": 410.0, "maneuver.true_acceleration_um_s2": None})
    assert sc.orbit.semi_major_axis_m == pytest.approx(6378136.3 + 410e3)
    assert sc.prior.position_sigma_m is None and sc.measurements.min_spacing_min == 0.0
    assert sc.maneuver.true_acceleration_um_s2 is None and sc.measurement_count == 61
    derived = make_scenario(short_arc, **{"measurements.interval_min": 5.0})
    assert derived.name == "short-arc" and derived.measurement_count == 37
    with pytest.raises(KeyError, match="'prior.drag_sigma_um_s2': the scenario has no such key"):
        make_scenario("single-segment", **{"prior.drag_sigma_um_s2": None})
    with pytest.raises(ScenarioError, match="did you mean 'duration_h'"):
        make_scenario("seed000-example", **{"maneuver.duration": 3.0})


def test_thrust_direction_keys(make_scenario):
    """maneuver.thrust_pitch_deg / thrust_yaw_deg: one angle per segment, |angle| <= 90,
    default along-track; Maneuver.thrust_direction_rsw is u = [cos y sin p, cos y cos p,
    sin y] (re-derived here)."""
    two = {"maneuver.segments_h": [[0.0, 1.0], [1.5, 2.5]], "maneuver.true_acceleration_um_s2": [25.0, 20.0]}
    m = make_scenario(**two).maneuver
    assert m.thrust_pitch_deg == (0.0, 0.0) and m.thrust_yaw_deg == (0.0, 0.0) and m.along_track
    np.testing.assert_array_equal(m.thrust_direction_rsw, [[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    m = make_scenario(**two, **{"maneuver.thrust_pitch_deg": [30.0, -90.0], "maneuver.thrust_yaw_deg": [10.0, 0]}
                      ).maneuver
    p, y = np.radians([30.0, -90.0]), np.radians([10.0, 0.0])
    np.testing.assert_allclose(m.thrust_direction_rsw,
                               np.c_[np.cos(y) * np.sin(p), np.cos(y) * np.cos(p), np.sin(y)], rtol=0, atol=1e-15)
    assert not m.along_track and m.thrust_pitch_deg == (30.0, -90.0)
    bad = [
        ({"maneuver.thrust_pitch_deg": [30.0]}, r"^maneuver.thrust_pitch_deg: expected one angle in degrees per "
                                                r"segment \(2\), got \[30.0\]"),
        ({"maneuver.thrust_yaw_deg": [0.0, 95.0]}, r"^maneuver.thrust_yaw_deg\[1\]: expected an angle in \[-90, 90\] "
                                                   r"deg, got 95$"),
        ({"maneuver.thrust_pitch_deg": [-90.5, 0.0]}, r"^maneuver.thrust_pitch_deg\[0\]: .*got -90.5$"),
        ({"maneuver.thrust_pitch_deg": [0.0, float("nan")]}, r"^maneuver.thrust_pitch_deg\[1\]: expected a finite"),
        ({"maneuver.thrust_yaw_deg": [0.0, "10"]}, r"^maneuver.thrust_yaw_deg\[1\]: expected a number"),
        ({"maneuver.thrust_pich_deg": [0.0, 0.0]}, "did you mean 'thrust_pitch_deg'"),
    ]
    for override, message in bad:
        with pytest.raises(ScenarioError, match=message):
            make_scenario(**two, **override)
    with pytest.raises(ScenarioError, match=r"^maneuver.thrust_yaw_deg: expected one angle per segment \(2\), got 1"):
        dataclasses.replace(m, thrust_yaw_deg=(1.0,))
