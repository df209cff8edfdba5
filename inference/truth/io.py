"""Truth files: measurement schedules read in, and the outputs of ``thrust-oed simulate``
written out (``measurements.csv``, ``measurements.oem``, ``truth.json``, ``truth.png``).

Schedule times go through the one time validator :func:`oed.measurements.check_times`;
every bad input names the file and the line (or the JSON entry).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from inference.truth.simulate import TruthResult
from oed.measurements import check_times, write_measurements_csv, write_measurements_oem
from oed.results import output_dir, write_json

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["load_times_file", "plot_truth", "write_truth_outputs"]


def _find_key(obj: Any, key: str, depth: int = 0):
    if depth > 4:
        return None
    if isinstance(obj, dict):
        if key in obj:
            return obj[key]
        for v in obj.values():
            found = _find_key(v, key, depth + 1)
            if found is not None:
                return found
    return None


def load_times_file(path: str | Path, scenario: "Scenario | None" = None) -> np.ndarray:
    """Measurement times from a schedule file.

    Args:
        path: a JSON result (e.g. a ``design`` command's ``result.json``) holding a
            ``measurement_times_s`` list (top level or nested), or a text/CSV file with one
            time in seconds per line (an optional ``time_s`` header; further columns ignored).
        scenario: when given, times must lie in the maneuver [0, T].

    Returns:
        (m,) times, s, strictly increasing.

    Raises:
        ValueError: naming the file (and the line for text files).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"schedule file {path}: no such file")
    text = path.read_text()
    if text.lstrip().startswith(("{", "[")):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON: {exc}") from None
        raw = data if isinstance(data, list) else _find_key(data, "measurement_times_s")
        if raw is None:
            raise ValueError(f"{path}: no 'measurement_times_s' list in this JSON file")
        try:
            times = np.asarray(raw, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: measurement_times_s must be a list of numbers") from None
        where = [f"measurement_times_s[{i}]" for i in range(times.size)]
    else:
        vals, where = [], []
        for lineno, line in enumerate(text.splitlines(), start=1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            first = s.split(",")[0].strip()
            if first == "time_s" and not vals:
                continue
            try:
                vals.append(float(first))
            except ValueError:
                raise ValueError(f"{path}: line {lineno}: expected a time in seconds, got {first!r}") from None
            where.append(f"line {lineno}")
        times = np.asarray(vals, dtype=float)
    T = None if scenario is None else scenario.maneuver.duration_s
    return check_times(times, str(path), where=where, duration_s=T, nonnegative=scenario is not None)


def plot_truth(truth: TruthResult, path: str | Path) -> Path:
    """Radial distance over time with measurement markers (like seed 000, Fig. 5).

    Args:
        truth: the simulated truth.
        path: the PNG to write.

    Returns:
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    r_km = np.linalg.norm(truth.dense_states[:, :3], axis=1) / 1e3
    ax.plot(truth.dense_times_s / 3600.0, r_km, lw=0.8, color="C0", label="truth")
    ax.plot(
        truth.times_s / 3600.0,
        np.linalg.norm(truth.measured_positions_m, axis=1) / 1e3,
        "o",
        ms=3,
        color="C3",
        label=f"measurements ({truth.times_s.size}, sigma {truth.noise_sigma_m:.3g} m/axis)",
    )
    for (a, b), acc in zip(truth.segments_s, truth.accelerations_um_s2):
        if acc:
            ax.axvspan(a / 3600.0, b / 3600.0, color="C2", alpha=0.12, lw=0)
    ax.set_xlabel("time since epoch [h]")
    ax.set_ylabel("radial distance [km]")
    ax.set_title(f"{truth.scenario_name}: truth trajectory (thrust on: shaded)")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_truth_outputs(truth: TruthResult, out_dir: str | Path, *, figure: bool = True) -> dict[str, Path]:
    """Write ``measurements.csv``, ``measurements.oem``, ``truth.json`` (and ``truth.png``).

    Args:
        truth: the simulated truth.
        out_dir: output folder (created).
        figure: also draw ``truth.png`` (:func:`plot_truth`).

    Returns:
        ``{"measurements_csv", "measurements_oem", "truth_json"[, "truth_png"]}`` -> path.
    """
    out = output_dir(out_dir)
    files = {
        "measurements_csv": write_measurements_csv(out / "measurements.csv", truth.times_s, truth.measured_positions_m),
        "measurements_oem": write_measurements_oem(
            out / "measurements.oem",
            truth.times_s,
            truth.measured_positions_m,
            truth.epoch,
            velocities_m_s=truth.states[:, 3:],
            object_name=truth.scenario_name,
        ),
    }
    files["truth_json"] = write_json(out / "truth.json", truth.to_json_dict())
    if figure:
        files["truth_png"] = plot_truth(truth, out / "truth.png")
    return files
