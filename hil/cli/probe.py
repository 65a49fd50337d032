"""``msic-hil probe [TABLE]``: commission a drive without moving it (:mod:`msic_hil.run.probe`).

The command parses its options into the service's inputs, calls it and prints the report
(or one JSON object); :func:`probe_cmd` is registered in the ``msic-hil`` group.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Any

import click

from msic.errors import BusError, InputError, MsicError

__all__ = ["EXIT_REFUSED", "probe_cmd", "report_text", "scale_options"]

EXIT_REFUSED = 1
"""The drive answered, but the table cannot run on it (a failed check, as ``validate``)."""
EXIT_USAGE = 2


def scale_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--counts-per-m`` and ``--feed``, as ``probe`` and ``stream`` take them.

    Parameters
    ----------
    f : callable
        The command.

    Returns
    -------
    callable
        The command with both options.
    """
    f = click.option("--feed", type=float, default=None,
                     help="Metres of travel per motor revolution: with the drive's factor "
                          "group (0x608F, 0x6091, 0x6092, 0x6093) its counts per metre, "
                          "checked.")(f)
    return click.option("--counts-per-m", type=float, default=None,
                        help="The drive's position units per metre of travel, checked "
                             "against the table's (and the factor group with --feed).")(f)


@click.command("probe")
@click.argument("table", type=click.Path(dir_okay=False), required=False)
@click.option("--interface", default=None,
              help="python-can interface (socketcan, pcan, ...). Default: python-can's "
                   "configuration, else the virtual drive in this process.")
@click.option("--channel", default=None, help="Channel, e.g. vcan0.")
@click.option("--bitrate", type=int, default=None, help="Bus bitrate, bit/s.")
@click.option("--node", type=int, default=1, show_default=True, help="Drive node ID.")
@click.option("--eds", type=click.Path(dir_okay=False), default=None,
              help="The drive's EDS (CiA 306) [hil/msic_drive.eds, the virtual drive's].")
@scale_options
@click.option("--mode", type=click.Choice(["csp", "ip"]), default=None,
              help="Judge the table in this mode [csp where offered, else ip].")
@click.option("--response-timeout", type=float, default=5.0, show_default=True,
              help="Seconds to wait for the boot-up and for each SDO answer.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def probe_cmd(table: str | None, interface: str | None, channel: str | None,
              bitrate: int | None, node: int, eds: str | None, counts_per_m: float | None,
              feed: float | None, mode: str | None, response_timeout: float,
              as_json: bool) -> None:
    """Boot the drive and read what it says, with no motion: identity (0x1018), device
    type, supported modes (0x6502), PDO capacity, units (the position factor group,
    polarity), limits (0x607D, 0x607F, 0x6080, 0x60C5, 0x60C6, 0x6065, 0x6085), stop
    options (0x605A, 0x605E, 0x6007), heartbeat, EMCY and SYNC settings; the msic drive's
    own limits where 0x1018 names it.  With TABLE (a drive_table.h): the mode it would run
    in, its counts per metre and the margin to each limit.  Exit 0; 1 if the table cannot
    run on this drive (the reason on stderr); 2 for bad options or a drive that does not
    answer as CiA 301 / 402 require.
    """
    import can

    from msic_hil.master.commission.facts import facts_json
    from msic_hil.master.commission.table import load_table
    from msic_hil.master.commission.verdict import check_table_against_drive, judge_table
    from msic_hil.protocol.busopen import choose_bus
    from msic_hil.protocol.library_log import library_log
    from msic_hil.protocol.od import load_od
    from msic_hil.run.probe import probe_bus

    choice = None
    try:
        if not 1 <= node <= 127:
            raise BusError("node", node, "a CANopen node ID 1..127")
        if not 0 < response_timeout <= 3600:
            raise InputError("response-timeout", response_timeout, "seconds in (0, 3600]")
        tab = load_table(table) if table else None
        od = load_od(node, eds)
        choice = choose_bus(interface, channel, bitrate)
        with library_log():
            facts, how = probe_bus(choice, od, node, response_timeout,
                                   tab.rate if tab else 1000.0,
                                   tab.counts_per_m if tab else 1e6)
        verdict = None if tab is None else judge_table(facts, tab, counts_per_m, feed, mode)
    except MsicError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_USAGE)
    except (can.CanError, OSError) as exc:      # the bus did not open, or a send failed
        where = "bus " + choice.description if choice is not None else "table=" + str(table)
        click.echo(f"error: {where}: {exc}", err=True)
        sys.exit(EXIT_USAGE)
    out: dict[str, Any] = facts_json(facts)
    out["answered_by"] = how
    if verdict is not None:
        out["verdict"] = verdict.to_json()
    click.echo(json.dumps(out) if as_json else report_text(out))
    if verdict is not None and not verdict.ok:
        try:
            check_table_against_drive(verdict, node)
        except MsicError as exc:
            click.echo(f"error: {exc} (nothing moved)", err=True)
        sys.exit(EXIT_REFUSED)


def _v(entry: dict[str, Any]) -> str:
    if entry["value"] is not None:
        return str(entry["value"])
    return "-" if entry["abort"] in (None, "0x06020000") else f"abort {entry['abort']}"


def report_text(out: dict[str, Any]) -> str:
    """The readable report of ``probe``'s JSON object.

    Parameters
    ----------
    out : dict
        What ``--json`` prints.

    Returns
    -------
    str
    """
    ident, u, lim = out["identity"], out["units"], out["limits"]
    lines = [f"drive {out['node']} ({out['answered_by']}): vendor {ident['vendor']}, "
             f"product {ident['product']}, revision {ident['revision']}, serial "
             f"{ident['serial']}; device type {out['device_type']}"
             + ("; the msic virtual drive" if out["msic_drive"]["identified"] else ""),
             f"  modes 0x6502 {out['modes']['value']}: {', '.join(out['modes']['names'])}"]
    for side in ("rpdo", "tpdo"):
        p = out["pdo"][side]
        lines.append(f"  {side.upper()}s: {p['drive']['channels']} on the drive (EDS "
                     f"{p['eds']['channels']}), up to {p['drive']['entries']} entries each "
                     f"(EDS {p['eds']['entries']}); COB-IDs {' '.join(p['drive']['cob_ids'])}")
    group = (("position_encoder_resolution", "0x608F"), ("gear_ratio", "0x6091"),
             ("feed_constant", "0x6092"), ("position_factor", "0x6093"))
    factors = ", ".join(f"{obj} {k.replace('_', ' ')} " + "/".join(map(str, u[k].values()))
                        for k, obj in group if u[k]) or "no factor group"
    lines.append(f"  units: {factors}; polarity {u['polarity']}; counts per motor rev "
                 f"{u['counts_per_motor_rev']} ({u['counts_per_motor_rev_from']})")
    lines.append("  limits: " + "; ".join(f"{e['object']} {k.replace('_', ' ')} {_v(e)}"
                                         for k, e in lim.items()))
    hb, sync = out["heartbeat"], out["sync"]
    lines.append(f"  heartbeat 0x1017 {hb['producer_ms']} ms, consumers 0x1016 "
                 f"{hb['consumers']}; EMCY 0x1014 {out['emcy']['cob_id']}; SYNC 0x1005 "
                 f"{sync['cob_id']}, 0x1006 "
                 + (f"{sync['cycle_period_us']} us" if sync["has_1006"] else "absent"))
    if out["msic_drive"]["limits"]:
        lines.append("  msic drive limits (0x2010-0x2014): " + ", ".join(
            f"{k} {v}" for k, v in out["msic_drive"]["limits"].items()))
    v = out.get("verdict")
    if v is not None:
        lines.append(f"table: {'runs' if v['ok'] else 'cannot run'} in mode "
                     f"{v['mode'] or 'none (0x6502 offers neither csp nor ip)'}, "
                     f"{v['counts_per_m']:.9g} counts/m ({v['counts_per_m_from']})")
        for r in v["rows"]:
            mark = {True: "ok  ", False: "OVER", None: "    "}[r["ok"]]
            margin = "" if r["margin"] is None else f", margin {r['margin']:.6g}"
            table = "" if r["table"] is None else f", table {_num(r['table'])}"
            lines.append(f"  {mark} {r['object']} {r['name']}: drive {_num(r['drive'])}"
                         f"{table} {r['unit']}{margin}" + (f" ({r['note']})" if r["note"]
                                                            else ""))
    return "\n".join(lines)


def _num(x: Any) -> str:
    if isinstance(x, list):
        return "..".join(_num(v) for v in x)
    return f"{x:.6g}" if isinstance(x, float) else str(x)
