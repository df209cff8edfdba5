"""The truth's geomagnetic storm (inference/truth/storm.py): a storm over the whole arc is
brahe's own NRLMSISE-00 drag at the storm's Kp, nothing changes before it, the ramp is a
raised cosine; and the brahe behaviour that made it necessary (its NRLMSISE-00 takes the
daily Ap of a space-weather file, not the 3-hourly ap)."""

from __future__ import annotations

import numpy as np
import pytest

from inference.dynamics import atmosphere
from inference.truth import forces
from inference.truth.simulate import simulate_truth
from inference.truth.storm import RAMP_S, storm_weight


def test_storm_weight_is_a_raised_cosine_ramp():
    w = (100.0, 200.0)
    assert storm_weight(150.0, w) == 1.0 and storm_weight(100.0, w) == 1.0 and storm_weight(200.0, w) == 1.0
    assert storm_weight(100.0 - RAMP_S / 2, w) == pytest.approx(0.5)
    assert storm_weight(200.0 + RAMP_S / 4, w) == pytest.approx(0.5 * (1 + np.cos(np.pi / 4)))
    assert storm_weight(100.0 - RAMP_S, w) == 0.0 and storm_weight(200.0 + 2 * RAMP_S, w) == 0.0


def test_a_storm_over_the_arc_is_brahe_drag_at_its_kp(make_scenario, short_arc):
    storm = simulate_truth(short_arc, seed=1, noise_sigma_m=0.0,
                           include={"storm_kp": 7.0, "storm_window_s": (-2 * RAMP_S, 1e6)})
    static = simulate_truth(make_scenario(short_arc, **{"truth.kp": 7.0}), seed=1, noise_sigma_m=0.0)
    quiet = simulate_truth(short_arc, seed=1, noise_sigma_m=0.0)
    moved = np.linalg.norm(quiet.positions_m - static.positions_m, axis=1).max()
    assert moved > 5.0  # Kp 7 against 3 over 3 h: metres of extra decay
    assert np.linalg.norm(storm.positions_m - static.positions_m, axis=1).max() < 5e-3
    # a storm starting at 2 h changes nothing before its ramp (1.5 h)
    late = simulate_truth(short_arc, seed=1, noise_sigma_m=0.0,
                          include={"storm_kp": 7.0, "storm_window_s": (7200.0 + RAMP_S, 1e6)})
    before = quiet.times_s <= 7200.0
    assert np.abs(late.positions_m[before] - quiet.positions_m[before]).max() < 1e-6
    assert np.linalg.norm(late.positions_m[-1] - quiet.positions_m[-1]) > 0.1


def test_storm_inputs_are_checked(short_arc):
    with pytest.raises(ValueError, match="storm_kp: expected 0..9, got 12"):
        forces.ForceToggles(storm_kp=12.0, storm_window_s=(0.0, 1.0))
    with pytest.raises(ValueError, match="storm_window_s: expected .start, end. in s with end > start"):
        forces.ForceToggles(storm_kp=7.0, storm_window_s=(5.0, 5.0))
    with pytest.raises(ValueError, match="it needs drag on"):
        simulate_truth(short_arc, include={"storm_kp": 7.0, "storm_window_s": (0.0, 3600.0), "drag": False})


def _cssi_line(day, kp8, f107=150.0) -> str:
    ap8 = [int(round(atmosphere.kp_to_ap(k))) for k in kp8]
    kp = [int(round(10 * k)) for k in kp8]
    return (f"{day.year:4d}{day.month:3d}{day.day:3d}{2600:5d}{1:3d}" + "".join(f"{k:3d}" for k in kp)
            + f"{sum(kp):4d}" + "".join(f"{a:4d}" for a in ap8) + f"{int(round(np.mean(ap8))):4d}"
            + f"{0.0:4.1f}{0:2d}{100:4d}{f107:6.1f}{0:2d}" + "".join(f"{f107:6.1f}" for _ in range(5)))


def test_brahe_nrlmsise_takes_the_daily_ap_of_a_space_weather_file(tmp_path):
    import datetime as dt

    import brahe as bh

    from oed.frames import brahe_epoch

    start = dt.date(2021, 12, 1)
    days = [start + dt.timedelta(days=i) for i in range(70)]
    storm_day = dt.date(2022, 1, 1)  # Kp 7 from 06 to 12 UTC, 3 otherwise: daily Ap 44
    lines = [_cssi_line(d, [3, 3, 7, 7, 3, 3, 3, 3] if d == storm_day else [3] * 8) for d in days]
    path = tmp_path / "sw.txt"
    path.write_text("BEGIN OBSERVED\n" + "\n".join(lines) + "\nEND OBSERVED\n")
    e7 = brahe_epoch(dt.datetime(2022, 1, 1, 7, tzinfo=dt.timezone.utc))
    x = np.array([bh.R_EARTH + 400e3, 0.0, 0.0])
    key = atmosphere.current_space_weather()
    try:
        bh.set_global_space_weather_provider(bh.FileSpaceWeatherProvider.from_file(str(path), "Hold"))
        assert bh.get_global_ap(e7.mjd()) == 132.0 and bh.get_global_ap_daily(e7.mjd()) == 44.0
        rho_file = bh.density_nrlmsise00(e7, x)
        rho = {}
        for ap in (44.0, 132.0):
            bh.set_global_space_weather_provider(
                bh.StaticSpaceWeatherProvider.from_values(kp=7.0, ap=ap, f107=150.0, f107a=150.0, s=100))
            rho[ap] = bh.density_nrlmsise00(e7, x)
    finally:  # put the truth's provider back
        atmosphere._SPACE_WEATHER[0] = None
        if key is not None:
            atmosphere.set_space_weather(*key[:3])
    assert rho_file == pytest.approx(rho[44.0], rel=1e-12)
    assert rho[132.0] / rho_file > 1.3
