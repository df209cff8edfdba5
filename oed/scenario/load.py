"""Loading a scenario: from a TOML file or by the name of a built-in.

The built-ins are TOML files shipped with the package (``oed/scenario/builtin/*.toml``, read
with :mod:`importlib.resources`, so they work from an installed wheel too):

* ``single-segment``: seed 001, Section IV.A / Table 1;
* ``three-segment``: seed 001, Section IV.B / Table 2;
* ``three-segment-a2``: seed 001, Section IV.C / Table 3 (variance of a2);
* ``seed000-example``: seed 000, Table 2 and Section 7 (97 measurements over 16 h).
"""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path

from oed.scenario.model import Scenario, ScenarioError
from oed.scenario.parse import scenario_from_dict

__all__ = ["BUILTIN_SCENARIOS", "builtin_toml", "document_with_kernel", "load_scenario"]

# the names of the built-in scenarios, in the order `thrust-oed scenarios` lists them
BUILTIN_SCENARIOS: tuple[str, ...] = ("single-segment", "three-segment", "three-segment-a2", "seed000-example",
                                      "seed000-calibrated", "campaign-4day", "campaign-7day")


def builtin_toml(name: str) -> str:
    """The TOML text of a built-in scenario.

    Args:
        name: one of :data:`BUILTIN_SCENARIOS`.

    Returns:
        The file ``oed/scenario/builtin/NAME.toml`` as text.

    Raises:
        ScenarioError: ``name`` is not a built-in.
    """
    if name not in BUILTIN_SCENARIOS:
        raise ScenarioError(f"scenario {name!r}: not a built-in scenario (built-ins: {', '.join(BUILTIN_SCENARIOS)})")
    return resources.files("oed.scenario").joinpath("builtin", f"{name}.toml").read_text(encoding="utf-8")


def load_scenario(spec: "str | Path | Scenario") -> Scenario:
    """Load a scenario from a TOML file or a built-in name.

    Args:
        spec: a built-in name (:data:`BUILTIN_SCENARIOS`), a path to a TOML file, or a
            :class:`Scenario` (returned as is).

    Returns:
        The validated :class:`Scenario`; ``source`` is ``builtin:NAME`` or the path.

    Raises:
        ScenarioError: no such file or built-in, unreadable TOML, or an invalid key or value
            (the message names the key).

    Example:
        >>> load_scenario("seed000-example").measurement_count
        97
    """
    if isinstance(spec, Scenario):
        return spec
    text_spec = str(spec)
    if text_spec in BUILTIN_SCENARIOS:
        return scenario_from_dict(tomllib.loads(builtin_toml(text_spec)), source=f"builtin:{text_spec}")
    path = Path(text_spec)
    if not path.exists():
        raise ScenarioError(
            f"scenario {text_spec!r}: no such file and not a built-in scenario "
            f"(built-ins: {', '.join(BUILTIN_SCENARIOS)})"
        )
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario {text_spec!r}: not readable as TOML: {exc}") from None
    return scenario_from_dict(data, source=str(path))


def document_with_kernel(raw: dict, settings: dict) -> dict:
    """A scenario's TOML document with a calibration's ``[inference]`` keys written in and
    ``kernel = "explicit"`` (the key dropped: the fitted kernel is now given).

    Args:
        raw: the document (``Scenario.raw``; not modified).
        settings: :meth:`inference.noise.calibration.CalibrationResult.inference_settings`.

    Returns:
        A new document.
    """
    d = copy.deepcopy(raw)
    inf = {k: v for k, v in d.get("inference", {}).items() if k != "kernel"}
    inf.update(copy.deepcopy(settings))
    d["inference"] = inf
    return d
