"""The parameter registry (oed.parameters): the names and order of seed 001 Eq. 1 (phi) and
seed 000 Eq. 4 (psi), their units, groups, scales and statuses, the name questions
(``is_thrust``, ``parameter_group``, ``parameter_unit``) on edge cases, and bad inputs."""

import math

import pytest

from oed.parameters import (
    GROUPS,
    STATUSES,
    Parameter,
    ParameterSet,
    design_parameters,
    is_thrust,
    model_parameters,
    parameter_group,
    parameter_unit,
    thrust_index,
    thrust_name,
)

# seed 001 Eq. 1: phi = [dr0, ds0, dvr0, dvs0, a_d, a_1 .. a_n]
PHI_STATE = ["dr0", "ds0", "dvr0", "dvs0"]
# seed 000 Eq. 4: psi = [x(0), y(0), z(0), vx(0), vy(0), vz(0), a_d, a_p] (one a_p per segment here)
PSI_STATE = ["x0", "y0", "z0", "vx0", "vy0", "vz0"]


@pytest.mark.parametrize("n", [0, 1, 3, 12])
def test_design_parameters_are_seed001_eq1(n):
    ps = design_parameters(n)
    thrusts = [f"a{k}" for k in range(1, n + 1)]
    assert ps.names == PHI_STATE + ["drag"] + thrusts
    assert len(ps) == n + 5  # the (n + 5) x (n + 5) prior of seed 001 Eq. 8
    assert [p.unit for p in ps] == ["m", "m", "m/s", "m/s"] + ["um/s^2"] * (n + 1)
    assert [p.group for p in ps] == ["position"] * 2 + ["velocity"] * 2 + ["drag"] + ["thrust"] * n
    assert ps.scales == [10.0, 10.0, 0.01, 0.01, 1.0] + [10.0] * n
    assert all(p.status == "estimate" for p in ps)
    assert [p.segment for p in ps] == [None] * 5 + list(range(n))
    assert ps.thrust == thrusts and ps.accelerations == ["drag"] + thrusts
    assert ps["drag"].bounds == (0.0, math.inf)
    assert ps.index("dvs0") == 3 and ps.index("drag") == 4


def test_design_parameters_without_drag():
    ps = design_parameters(2, estimate_drag=False)
    assert ps.names == PHI_STATE + ["a1", "a2"]  # no drag column in H (seed 001, Section III)
    assert ps.accelerations == ["a1", "a2"]
    with pytest.raises(KeyError, match="'drag' is not one of dr0, ds0, dvr0, dvs0, a1, a2"):
        ps.index("drag")


@pytest.mark.parametrize("n", [1, 3])
def test_model_parameters_are_seed000_eq4(n):
    ps = model_parameters(n)
    assert ps.names == PSI_STATE + ["drag"] + [f"a{k}" for k in range(1, n + 1)]
    assert ps.units == {**{p: "m" for p in PSI_STATE[:3]}, **{p: "m/s" for p in PSI_STATE[3:]},
                        "drag": "um/s^2", **{f"a{k}": "um/s^2" for k in range(1, n + 1)}}
    assert ps.group("position").names == ["x0", "y0", "z0"]
    assert ps.group("velocity").names == ["vx0", "vy0", "vz0"]
    assert ps.group("drag", "thrust").names == ps.accelerations
    assert ps.scales == [10.0] * 3 + [0.01] * 3 + [1.0] + [10.0] * n
    assert ps.estimated().names == ps.names


def test_drag_is_fixed_when_not_estimated():
    """The forward model always has a drag slot (seed 000 Eq. 4); without drag estimation
    its status is "fixed" and it drops out of the estimated set only."""
    ps = model_parameters(2, estimate_drag=False)
    assert ps.names == PSI_STATE + ["drag", "a1", "a2"]
    assert ps["drag"].status == "fixed"
    assert ps.with_status("fixed").names == ["drag"]
    assert ps.estimated().names == PSI_STATE + ["a1", "a2"]
    assert ps.with_status("consider").names == []


def test_scenario_parameters_come_from_the_registry(builtin):
    three = builtin("three-segment")
    assert three.design_parameters.names == PHI_STATE + ["drag", "a1", "a2", "a3"]
    assert three.model_parameters.names == PSI_STATE + ["drag", "a1", "a2", "a3"]
    assert three.model_parameters.thrust == ["a1", "a2", "a3"]
    seed000 = builtin("seed000-example")
    assert seed000.model_parameters.names == PSI_STATE + ["drag", "a1"]


@pytest.mark.parametrize("name,thrust,index", [
    ("a1", True, 0), ("a2", True, 1), ("a10", True, 9), ("a123", True, 122),
    ("a0", False, None), ("a01", False, None), ("a1x", False, None), ("a", False, None), ("A1", False, None),
    ("drag", False, None), ("x0", False, None), ("srp.cr_area_to_mass_m2_kg", False, None),
])
def test_is_thrust_and_thrust_index(name, thrust, index):
    assert is_thrust(name) is thrust
    assert thrust_index(name) == index


def test_thrust_name_round_trip():
    assert [thrust_name(k) for k in (0, 1, 9)] == ["a1", "a2", "a10"]
    assert all(thrust_index(thrust_name(k)) == k for k in range(25))


@pytest.mark.parametrize("name,group,unit", [
    ("dr0", "position", "m"), ("ds0", "position", "m"), ("dvr0", "velocity", "m/s"), ("dvs0", "velocity", "m/s"),
    ("x0", "position", "m"), ("vz0", "velocity", "m/s"), ("drag", "drag", "um/s^2"),
    ("a1", "thrust", "um/s^2"), ("a10", "thrust", "um/s^2"),
])
def test_parameter_group_and_unit(name, group, unit):
    assert parameter_group(name) == group
    assert parameter_unit(name) == unit


def test_effect_names_are_the_effect_group():
    assert parameter_group("srp.cr_area_to_mass_m2_kg") == "effect"
    assert parameter_group("measurement_bias.bias_x_m") == "effect"


@pytest.mark.parametrize("name", ["a0", "a1x", "drag2", "", "thrust"])
def test_unknown_names_are_refused(name):
    with pytest.raises(KeyError, match=f"parameter {name!r}: not a parameter of the registry"):
        parameter_group(name)
    with pytest.raises(KeyError, match="not a parameter of the registry"):
        parameter_unit(name)


def test_parameter_set_lookups():
    ps = design_parameters(2)
    assert ps["a2"] is ps[6] and ps["a2"].segment == 1
    assert ps[-1].name == "a2" and isinstance(ps.group("thrust"), ParameterSet)
    with pytest.raises(KeyError, match="parameter 'a3' is not one of"):
        ps["a3"]


def test_bad_parameters_are_refused():
    assert GROUPS == ("position", "velocity", "drag", "thrust", "effect")
    assert STATUSES == ("estimate", "consider", "fixed")
    with pytest.raises(ValueError, match=r"^group: expected one of position, velocity, drag, thrust, effect, got 'mass'$"):
        Parameter("m", "kg", "mass")
    with pytest.raises(ValueError, match=r"^status: expected one of estimate, consider, fixed, got 'free'$"):
        Parameter("a1", "um/s^2", "thrust", status="free")
    for scale in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="scale: expected a positive number for a1"):
            Parameter("a1", "um/s^2", "thrust", scale=scale)
    a1 = Parameter("a1", "um/s^2", "thrust", 10.0)
    with pytest.raises(ValueError, match=r"parameters: duplicate names in \['a1', 'drag', 'a1'\]"):
        ParameterSet([a1, Parameter("drag", "um/s^2", "drag"), a1])
    for n in (-1, 1.5, "2"):
        with pytest.raises(ValueError, match="n_segments: expected a non-negative integer"):
            design_parameters(n)
        with pytest.raises(ValueError, match="n_segments: expected a non-negative integer"):
            model_parameters(n)
