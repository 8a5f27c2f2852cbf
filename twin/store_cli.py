"""``milltwin store`` commands: look into a history store, correct or withdraw a measurement, record an
inspected liner state.

    milltwin store show DB [--mill M]
    milltwin store correct DB --mill M --quantity Q --at H --value V [--reason TEXT]
    milltwin store withdraw DB --mill M --quantity Q (--at H [--at H ...] | --all) [--reason TEXT]
    milltwin store set-state DB --mill M --liner-state W [--operating-h H] [--note TEXT]

A corrected or withdrawn measurement stays in the store, marked withdrawn with its reason and time; the
runs that follow see only the active values. A measurements file that conflicts with the store is
refused by ``milltwin run`` with the command that changes the stored value.
"""
from __future__ import annotations

import argparse

from pathlib import Path


def _open(args):
    from milltwin.millbase.errors import InputError

    from .history import HistoryStore

    if not Path(args.database).is_file():
        raise InputError("DB", args.database, "no such history store file")
    return HistoryStore(args.database)


def _show(args) -> int:
    with _open(args) as st:
        mills = [r[0] for r in st.db.execute("SELECT mill FROM mills ORDER BY mill")] if args.mill is None else [args.mill]
        for m in mills:
            print(f"mill {m}: version {st.version(m)}")
            cur = st.current_state(m)
            print("  current liner state: " + ("none" if cur is None else
                  f"{cur['liner_state']:.6g} ({cur['basis']}" + (f", run {cur['run_id']}" if cur["run_id"] else "") + ")"))
            rows = st.db.execute("SELECT quantity, operating_h, value, unit, withdrawn_utc, withdrawn_reason FROM measurements "
                                 "WHERE mill=? ORDER BY quantity, operating_h, id", (m,)).fetchall()
            print(f"  measurements: {sum(r[4] is None for r in rows)} active, {sum(r[4] is not None for r in rows)} withdrawn")
            for q, h, v, u, wd, why in rows:
                print(f"    {q} at {h:g} h: {v:.6g} {u}" + (f"  [withdrawn {wd}: {why}]" if wd else ""))
            for r in st.runs(m):
                print(f"  run {r[0]}: {r[2]} ({r[3]}, {r[8]}) {r[4]}")
    return 0


def _correct(args) -> int:
    with _open(args) as st:
        new_id = st.correct_measurement(args.mill, args.quantity, args.at, args.value, args.reason)
    print(f"{args.quantity} at {args.at:g} h of mill {args.mill} is now {args.value:g} (row {new_id}; the old value is kept, withdrawn)")
    return 0


def _withdraw(args) -> int:
    from milltwin.millbase.errors import InputError

    if bool(args.at) == bool(args.all):
        raise InputError("--at", args.at, "give one or more --at H, or --all")
    with _open(args) as st:
        hours = args.at or [r[1] for r in st.measurements(args.mill, args.quantity)]
        if not hours:
            raise InputError("--all", True, f"mill {args.mill} has no active {args.quantity} measurements")
        for h in hours:
            st.withdraw_measurement(args.mill, args.quantity, h, args.reason)
    print(f"withdrew {len(hours)} {args.quantity} measurement(s) of mill {args.mill}")
    return 0


def _set_state(args) -> int:
    with _open(args) as st:
        v = st.record_liner_state(args.mill, args.liner_state, args.operating_h, basis="inspection", note=args.note)
    print(f"mill {args.mill}: liner state {args.liner_state:g} recorded (inspection), version {v}")
    return 0


def add_cli(subparsers) -> None:
    p = subparsers.add_parser("store", help="history store: show, correct or withdraw measurements, record an inspection")
    sub = p.add_subparsers(dest="store_command", required=True, parser_class=type(p))
    s = sub.add_parser("show", help="mills, current liner states, measurements (with withdrawn ones) and runs",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="example:\n  milltwin store show history.sqlite")
    s.add_argument("database")
    s.add_argument("--mill")
    s.set_defaults(func=_show)
    for name, func, doc in (("correct", _correct, "replace a stored measurement's value (the old one is kept, withdrawn)"),
                            ("withdraw", _withdraw, "withdraw stored measurements (kept, marked withdrawn)")):
        c = sub.add_parser(name, help=doc)
        c.add_argument("database")
        c.add_argument("--mill", required=True, help="mill (the case name)")
        c.add_argument("--quantity", required=True, help="e.g. liner_mass_kg, lifter_height_m")
        if name == "correct":
            c.add_argument("--at", type=float, required=True, metavar="H", help="operating hour of the measurement")
            c.add_argument("--value", type=float, required=True, help="the right value, in the stored unit")
        else:
            c.add_argument("--at", type=float, action="append", metavar="H", help="operating hour (repeatable)")
            c.add_argument("--all", action="store_true", help="every active measurement of this quantity")
        c.add_argument("--reason", default="", help="why (kept with the withdrawn row)")
        c.set_defaults(func=func)
    t = sub.add_parser("set-state", help="record an inspected liner state: the mill's current state from now on")
    t.add_argument("database")
    t.add_argument("--mill", required=True)
    t.add_argument("--liner-state", type=float, required=True, help="w, fraction of the wearable liner volume lost [0, 1)")
    t.add_argument("--operating-h", type=float, default=None, help="operating hours at the inspection")
    t.add_argument("--note", default="")
    t.set_defaults(func=_set_state)
