"""A scenario in words (``ppf-tma scenario`` and the reports)."""

from __future__ import annotations

import numpy as np

from ppf_tma.core.models import bearing_of
from ppf_tma.core.scenario import Scenario, Turn


def describe_turns(turns: tuple[Turn, ...]) -> str:
    """Turns in words: ``-0.5 deg/s from 720 to 960 s``, ``... to 8 kn``, or ``none``.

    :param turns: the turns of a path.
    """
    parts = []
    for t in turns:
        text = f"{t.rate_deg_s:+g} deg/s from {t.start_s:g} to {t.end_s:g} s"
        if t.speed_kn is not None:
            text += f" to {t.speed_kn:g} kn"
        parts.append(text)
    return ", ".join(parts) or "none"


def describe_scenario(scenario: Scenario) -> str:
    """A human-readable description of a scenario.

    :param scenario: the scenario.
    """
    times = scenario.scan_times
    own = scenario.ownship.state(times)
    tgt = scenario.target.state(times)
    rel = tgt - own
    rng = np.hypot(rel[:, 0], rel[:, 2])
    bearing = np.degrees(bearing_of(rel)) % 360
    o, target = scenario.ownship, scenario.target
    lines = [
        f"scenario {scenario.name}: {scenario.description}",
        f"  scans: {scenario.scans} every {scenario.scan_interval_s:g} s "
        f"(t = 0 .. {times[-1]:g} s)",
        f"  bearing noise sigma: {scenario.bearing_sigma_deg:g} deg; divergence: final error > "
        f"{scenario.divergence_threshold_m:g} m; truth q: {scenario.truth_process_noise:g}",
        f"  ownship: start ({o.east_m:g}, {o.north_m:g}) m, {o.speed_kn:g} kn, "
        f"course {o.course_deg:g} deg; turns: {describe_turns(o.turns)}",
        f"  target: start ({target.east_m:g}, {target.north_m:g}) m, {target.speed_kn:g} kn, "
        f"course {target.course_deg:g} deg"
        + (f"; turns: {describe_turns(target.turns)}" if target.turns else ""),
        f"  filters: q = {scenario.process_noise:g} m^2/s^3, prior range "
        f"{scenario.prior.range_m:g} m (sigma {scenario.prior.range_sigma_m:g} m), velocity "
        f"sigma {scenario.prior.velocity_sigma_mps:g} m/s",
        f"  range: {rng[0]:.0f} m at start, {rng.min():.0f} m min, {rng[-1]:.0f} m at end; "
        f"bearing {bearing[0]:.1f} deg -> {bearing[-1]:.1f} deg",
    ]
    return "\n".join(lines)
