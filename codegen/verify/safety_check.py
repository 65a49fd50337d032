"""The safety harness's output judged (``templates/planner_safety.c.j2``; issue 28 item 1).

The harness (:func:`msic_codegen.verify.harness.render_safety_harness`) plays zeroed,
random and corrupted moves and axes under a loop budget, races plans and commits against
the tick, and prints one tally line per case (``sz``, ``sr``, ``sf``, ``sa``, ``sx``,
``rd``, ``ra``, then ``end``); :func:`check_safety` reads them.

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from msic_codegen.spec.table import DriveTable

__all__ = ["SafetyCheck", "check_safety"]

_SAFETY_TALLIES = {"sz": "a zeroed move", "sr": "moves of random bytes",
                   "sf": "a playing move with one bit flipped",
                   "sa": "a zeroed axis", "sx": "axes of random bytes",
                   "st": "a stop on zeroed, random and corrupted moves"}


@dataclass
class SafetyCheck:
    """The safety harness's lines (``templates/planner_safety.c.j2``), judged."""

    ok: bool = False
    reasons: list[str] = field(default_factory=list)
    figures: dict[str, dict[str, int]] = field(default_factory=dict)
    """Per line tag, its numbers by name."""


def check_safety(lines: list[str], tab: DriveTable, has_axis: bool = True) -> SafetyCheck:
    """Judge what the safety harness printed: no call over its loop budget, nothing written or
    played from a zeroed, random or corrupted state, raced plans played whole or not at all,
    raced commits played as the old move whole then the new one whole, within the limits.

    Parameters
    ----------
    lines : list of str
        The harness's output lines.
    tab : DriveTable
        The table (its limits: a raced stream's |dpos| <= ceil(v_max) + 1 and
        |d2pos| <= floor(a_max) + 2 counts per tick, the rounding of each setpoint to a count).
    has_axis : bool
        Whether the axis lines (``sa``, ``sx``, ``ra``) must be there.

    Returns
    -------
    SafetyCheck
    """
    chk = SafetyCheck()
    rows = {ln.split()[0]: [int(x) for x in ln.split()[1:]] for ln in lines if ln.split()}
    if "end" not in rows:
        chk.reasons.append("the safety harness did not finish (no 'end' line)")
    for tag, what in _SAFETY_TALLIES.items():
        if tag not in rows:
            if has_axis or tag in ("sz", "sr", "sf", "st"):
                chk.reasons.append(f"no '{tag}' line ({what})")
            continue
        calls, hung, written, played, spin = rows[tag]
        chk.figures[tag] = {"calls": calls, "hung": hung, "written": written, "played": played,
                            "most_loop_iterations": spin}
        if hung or written or played or not calls:
            chk.reasons.append(f"{what}: {hung} of {calls} calls over the loop budget, "
                               f"{written} wrote a setpoint, {played} played one")
    if "rd" not in rows:
        chk.reasons.append("no 'rd' line (a plan into the move being played)")
    else:
        seeds, hung, bad, whole, none, spin = rows["rd"]
        chk.figures["rd"] = {"seeds": seeds, "hung": hung, "bad": bad, "new_whole": whole,
                             "new_none": none, "most_loop_iterations": spin}
        if hung or bad or whole + none != seeds or not seeds:
            chk.reasons.append(f"a plan into the played move, raced byte by byte: {hung} calls "
                               f"hung, {bad} of {seeds} seeds played a setpoint of neither move "
                               "or the new one in part")
    if "ra" not in rows:
        if has_axis:
            chk.reasons.append("no 'ra' line (plan_spare and commit raced against the tick)")
    else:
        seeds, hung, bad, whole, dpos, ddpos, spin = rows["ra"]
        chk.figures["ra"] = {"seeds": seeds, "hung": hung, "bad": bad, "whole": whole,
                             "max_dpos": dpos, "max_d2pos": ddpos, "most_loop_iterations": spin}
        # the limits in counts, 1e-9 below the float's value: 0.4 m/s is not 400 counts/tick
        v_lim = float(tab.v_max) * float(tab.counts_per_m) / tab.rate - 1e-9
        a_lim = float(tab.a_max) * float(tab.counts_per_m) / tab.rate**2 + 1e-9
        if hung or bad or whole != seeds or not seeds:
            chk.reasons.append(f"plan_spare and commit raced against the tick: {hung} calls hung, "
                               f"{bad} of {seeds} seeds did not play the old move whole and "
                               "then the new one whole")
        if dpos > math.ceil(v_lim) + 1 or ddpos > math.floor(a_lim) + 2:
            chk.reasons.append(f"a raced stream jumps {dpos} counts/tick, {ddpos} counts/tick^2 "
                               f"(limits {math.ceil(v_lim) + 1}, {math.floor(a_lim) + 2})")
    chk.ok = not chk.reasons
    return chk
