"""Fuzz test of the promise "bad input exits with status 2 and one line; never a traceback".

Malformed copies of every kind of user file (case, sweep and scenario TOML; liner-profile, start-position,
liner-measurement and operating-history CSV; the surrogate table .npz) and bad command-line values are
generated from the shipped files with a fixed seed, and each is run through ``twin.cli.main`` in this
process. Nothing may start: the DEM, the sweep, the twin's models and the drive simulation are replaced by a
stand-in that records "would run", so an input the checks let through costs nothing and is counted.

Every input must end in exit 2 with exactly one line on stderr (warnings counted as lines), or — only for the
mutations that can leave a valid file (a zero, a -1, a missing key, a truncation after the last required key,
a bit flip in a zip time stamp) — in "would run"; never a traceback, another status, a second line, or a
file under --out that looks like a result. ``python tests/test_fuzz_inputs.py`` prints the counts per kind.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import random
import shutil
import sys
import tomllib
import traceback
import warnings
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SC = ROOT / "scenarios"
SEED = 20261218
RESULT_NAMES = {"summary.json", "report.html", "result.json", "campaign.csv", "samples.csv", "segments.csv"}


class WouldRun(Exception):
    """Raised by the stand-ins where the work would start."""


def _stop(*a, **k):
    raise WouldRun()


@contextlib.contextmanager
def no_work():
    import milltwin.dem.simulation  # noqa: F401  (the submodules patched below)
    import milltwin.dem.sweep  # noqa: F401
    import milltwin.drive_models.system  # noqa: F401
    import milltwin.twin.runner  # noqa: F401
    from milltwin import dem, drive_models, twin
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dem.simulation.Simulation, "__init__", _stop)
        mp.setattr(dem.sweep, "run_points", _stop)
        mp.setattr(dem.sweep, "run_campaign", _stop)
        mp.setattr(twin.runner, "compose", _stop)
        mp.setattr(drive_models.system, "simulate", _stop)
        yield


class Hang(Exception):
    """An input still being read after ``HANG_S`` seconds."""


HANG_S = 30.0          # reading and checking one input takes well under a second; 30 s is a hang


def _hang(*a):
    raise Hang()


def run_cli(argv):
    """(outcome, stderr lines, stdout): outcome is the exit status, "would run", "traceback" or "hang"."""
    import signal

    from milltwin.twin.cli import main

    old = signal.signal(signal.SIGALRM, _hang)
    signal.setitimer(signal.ITIMER_REAL, HANG_S)
    try:
        return _run_cli(main, argv)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _run_cli(main, argv):
    err, out = io.StringIO(), io.StringIO()
    # stdout is returned too: an accepted table must print what the undamaged table prints
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            outcome = main([str(a) for a in argv])
        except SystemExit as exc:
            outcome = exc.code
        except WouldRun:
            outcome = "would run"
        except Hang:
            outcome = "hang"
        except BaseException:              # noqa: BLE001 - any escape is the failure being looked for
            outcome = "traceback"
            err.write(traceback.format_exc())
    lines = err.getvalue().splitlines() + [f"warning: {w.message}" for w in caught]
    return outcome, lines, out.getvalue()


def result_files(path: Path) -> list:
    """Files under ``path`` (or ``path`` itself) that look like a result."""
    if path.is_file():
        return [path]
    if not path.exists():
        return []
    return [p for p in path.rglob("*") if p.is_file() and (p.name in RESULT_NAMES or p.suffix in (".npz", ".png"))]


# ------------------------------------------------------------------------------------------ TOML
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(d: dict) -> str:
    """One ``key = value`` line per top-level key (tables inline): enough to write any mutated dict."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in d.items())


def leaves(d, path=()):
    """(path, value) of every value in nested dicts and lists (tables themselves included)."""
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        yield path + (k,), v
        if isinstance(v, (dict, list)):
            yield from leaves(v, path + (k,))


def _set(d, path, value=None, delete=False):
    for k in path[:-1]:
        d = d[k]
    if delete:
        del d[path[-1]]
    else:
        d[path[-1]] = value


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


REFUSE_NUMBERS = (1e300, -1e300, math.inf, -math.inf, math.nan)
EITHER_NUMBERS = (0, -1, 10 ** 12)


def toml_mutations(data: dict, text: str, rng: random.Random, n_each: int):
    """(label, bytes, must_refuse) mutations of one TOML document."""
    import copy

    paths = list(leaves(data))
    numeric = [(p, v) for p, v in paths if _num(v)]
    tables = [p for p, v in paths if isinstance(v, dict)]
    out = []
    for _ in range(n_each):
        p, _v = rng.choice(numeric)
        for x in REFUSE_NUMBERS:
            d = copy.deepcopy(data)
            _set(d, p, x)
            out.append((f"{'.'.join(map(str, p))} = {x}", to_toml(d).encode(), True))
        x = rng.choice(EITHER_NUMBERS)
        d = copy.deepcopy(data)
        _set(d, p, x)
        out.append((f"{'.'.join(map(str, p))} = {x}", to_toml(d).encode(), False))
        # wrong types: a string or a bool for a number, a number for a string / table / list
        d = copy.deepcopy(data)
        _set(d, p, rng.choice(["abc", True, [1, 2], {"a": 1}]))
        out.append((f"{'.'.join(map(str, p))} wrong type", to_toml(d).encode(), True))
        p2, v2 = rng.choice([(q, v) for q, v in paths if not _num(v) and v not in ("auto", "campaign", "from_store")])
        d = copy.deepcopy(data)
        _set(d, p2, 12345 if not isinstance(v2, (int, float)) else "abc")
        out.append((f"{'.'.join(map(str, p2))} wrong type", to_toml(d).encode(), True))
        # a missing key (may be optional), an unknown key (never allowed)
        p3, _ = rng.choice(paths)
        d = copy.deepcopy(data)
        _set(d, p3, delete=True)
        out.append((f"{'.'.join(map(str, p3))} missing", to_toml(d).encode(), False))
        t = rng.choice(tables + [()])
        d = copy.deepcopy(data)
        _set(d, t + ("not_a_key",), 1.0)
        out.append((f"{'.'.join(map(str, t))}.not_a_key added", to_toml(d).encode(), True))
        # truncation
        cut = rng.randrange(0, len(text))
        out.append((f"truncated at {cut}", text[:cut].encode(), False))
    # encodings: Latin-1, UTF-16, binary bytes, a NUL byte
    lat = ("# caf\u00e9 \u00b0C\n" + text).encode("latin-1", errors="replace")
    out.append(("Latin-1", lat, True))
    out.append(("UTF-16", text.encode("utf-16"), True))
    raw = bytearray(text.encode())
    for k in range(3):
        b = bytearray(raw)
        i = rng.randrange(len(b))
        b[i:i] = bytes(rng.randrange(0x80, 0x100) for _ in range(1 + k))
        out.append((f"binary bytes at {i}", bytes(b), True))
    b = bytearray(raw)
    b.insert(rng.randrange(len(b)), 0)
    out.append(("NUL byte", bytes(b), True))
    out.append(("empty file", b"", True))
    return out


def _lab_case_dict():
    d = tomllib.loads((SC / "cases/lab_ball_mill_305.toml").read_text())
    d["initial"]["positions_csv"] = str(SC / "cases/data/balls_init_d10_h20.csv")
    return d


def _lab_sweep_dict():
    d = tomllib.loads((SC / "tables/lab_ball_mill_305.sweep.toml").read_text())
    d["case"] = str(SC / "cases/lab_ball_mill_305.toml")
    d["liner"]["campaign"] = str(SC / "tables/lab_ball_mill_305_campaign")
    d["holdout"]["points"] = d["holdout"]["points"][:2]
    return d


def _scenario_dict(name):
    d = tomllib.loads((SC / f"{name}.toml").read_text())
    for k in ("case", "table"):
        if k in d["mill"]:
            d["mill"][k] = str(SC / d["mill"][k])
    if "measurements_csv" in d.get("liner", {}):
        d["liner"]["measurements_csv"] = str(SC / d["liner"]["measurements_csv"])
    return d


def toml_inputs(rng):
    """(kind, label, bytes, must_refuse, argv builder)."""
    kinds = {
        "case": (_lab_case_dict(), lambda f, o: ["dem", "run", f, "--out", o, "--quiet"], 6),
        "sweep": (_lab_sweep_dict(), lambda f, o: ["surrogate", "build", f, "--out", o / "t.npz", "--quiet"], 3),
        "scenario (advisory)": (_scenario_dict("lab_ball_mill_305_advisory"), lambda f, o: ["run", f, "--out", o], 5),
        "scenario (closed loop)": (_scenario_dict("lab_ball_mill_305_closed_loop"), lambda f, o: ["run", f, "--out", o], 4),
        "scenario (maintenance)": (_scenario_dict("mshts_5500x6500_maintenance"), lambda f, o: ["run", f, "--out", o], 3),
        "scenario (drive transient)": (_scenario_dict("sag_10370x5190_startup"), lambda f, o: ["run", f, "--out", o], 3),
    }
    for kind, (data, argv, n) in kinds.items():
        for label, blob, must in toml_mutations(data, to_toml(data), rng, n):
            yield kind, label, blob, must, argv, ".toml"


# ------------------------------------------------------------------------------------------ CSV
def csv_mutations(text: str, rng: random.Random, n: int, refuse_cells=("abc", "", "nan", "inf", "1e300"),
                  either_cells=("-1", "0"), skip_columns=()):
    """Mutations of the cells of the columns the reader uses (``skip_columns``: names it ignores)."""
    lines = text.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln and not ln.startswith("#"))
    rows = list(range(head + 1, len(lines)))
    cols = lines[head].split(",")
    used = [i for i, c in enumerate(cols) if c not in skip_columns]
    out = []
    for _ in range(n):
        r, c = rng.choice(rows), rng.choice(used)
        for cell, must in [(x, True) for x in refuse_cells] + [(rng.choice(either_cells), False)]:
            new = list(lines)
            cells = new[r].split(",")
            cells[c] = cell
            new[r] = ",".join(cells)
            out.append((f"line {r + 1} column {c + 1} = {cell!r}", ("\n".join(new) + "\n").encode(), must))
        cut = rng.randrange(len(text) // 2, len(text))
        out.append((f"truncated at {cut}", text[:cut].encode(), False))
    new = list(lines)
    new[head] = ",".join("wrong" if i == used[0] else c for i, c in enumerate(cols))
    out.append((f"column {cols[used[0]]} renamed", ("\n".join(new) + "\n").encode(), True))
    out.append(("header only", ("\n".join(lines[: head + 1]) + "\n").encode(), True))
    out.append(("Latin-1 byte", ("# \u00e9\n" + text).encode("latin-1"), True))
    out.append(("binary", bytes(rng.randrange(256) for _ in range(200)), True))
    out.append(("empty file", b"", True))
    return out


def csv_inputs(rng, tmp: Path):
    # liner profile CSV: the lab case with the campaign's new profile instead of its lifters
    prof = (SC / "tables/lab_ball_mill_305_campaign/profiles/profile_00.csv").read_text()
    case = _lab_case_dict()
    del case["liner"]["lifters"]
    case["liner"]["profile_csv"] = str(tmp / "input.csv")
    (tmp / "profile_case.toml").write_text(to_toml(case))
    run_case = lambda f, o: ["dem", "run", tmp / "profile_case.toml", "--out", o, "--quiet"]
    for label, blob, must in csv_mutations(prof, rng, 4):
        yield "profile CSV", label, blob, must, run_case, ".csv"
    # start positions: 4408 rows of the lab case
    pos = (SC / "cases/data/balls_init_d10_h20.csv").read_text()
    case = _lab_case_dict()
    case["initial"]["positions_csv"] = str(tmp / "input.csv")
    (tmp / "positions_case.toml").write_text(to_toml(case))
    run_pos = lambda f, o: ["dem", "run", tmp / "positions_case.toml", "--out", o, "--quiet"]
    for label, blob, must in csv_mutations(pos, rng, 4, skip_columns=("id",)):
        yield "positions CSV", label, blob, must, run_pos, ".csv"
    # liner measurements of the maintenance plan
    meas = (SC / "data/mshts_5500x6500_liner_mass_SYNTHETIC.csv").read_text()
    sc = _scenario_dict("mshts_5500x6500_maintenance")
    sc["liner"]["measurements_csv"] = str(tmp / "input.csv")
    (tmp / "meas_scenario.toml").write_text(to_toml(sc))
    run_meas = lambda f, o: ["run", tmp / "meas_scenario.toml", "--out", o]
    for label, blob, must in csv_mutations(meas, rng, 4, refuse_cells=("abc", "", "nan", "inf", "1e300", "1e12")):
        yield "measurements CSV", label, blob, must, run_meas, ".csv"
    # operating history from a CSV
    hist = "time_h,speed_fraction_critical,filling_fraction,availability\n" + "".join(
        f"{24 * i},{0.70 + 0.01 * (i % 5)},0.6,{1.0 if i % 7 else 0.5}\n" for i in range(60))
    sc = _scenario_dict("mshts_5500x6500_maintenance")
    sc["operating_history"] = {"source": "csv", "csv": str(tmp / "input.csv"), "repeat": True}
    (tmp / "hist_scenario.toml").write_text(to_toml(sc))
    run_hist = lambda f, o: ["run", tmp / "hist_scenario.toml", "--out", o]
    for label, blob, must in csv_mutations(hist, rng, 3, either_cells=("0",)):
        yield "operating-history CSV", label, blob, must, run_hist, ".csv"


def other_file_inputs(rng, tmp: Path):
    """The sweep's wear-campaign table, a history store and a drive FMU."""
    camp = tmp / "campaign"
    shutil.copytree(SC / "tables/lab_ball_mill_305_campaign", camp)
    text = (camp / "campaign.csv").read_text()
    sweep = _lab_sweep_dict()
    sweep["liner"]["campaign"] = str(camp)
    (tmp / "campaign_sweep.toml").write_text(to_toml(sweep))
    cols = text.splitlines()[0].split(",")
    run_sweep = lambda f, o: (shutil.copy(f, camp / "campaign.csv"),
                              ["surrogate", "build", tmp / "campaign_sweep.toml", "--out", o / "t.npz", "--quiet"])[1]
    for label, blob, must in csv_mutations(text, rng, 3, either_cells=("0",),
                                           skip_columns=[c for c in cols if c not in ("step", "worn_fraction")]):
        # a worn fraction moved off its profile's state, or a step that names another profile, may still be valid
        yield "campaign CSV", label, blob, must, run_sweep, ".csv"
    sc = _scenario_dict("lab_ball_mill_305_advisory")
    sc["store"] = {"database": str(tmp / "input.sqlite")}
    (tmp / "store_scenario.toml").write_text(to_toml(sc))
    import sqlite3

    other = tmp / "other.sqlite"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE runs (x)")
    db.commit()
    db.close()
    for label, blob in (("text file", b"not a database\n"), ("binary", bytes(rng.randrange(256) for _ in range(512))),
                        ("SQLite header only", b"SQLite format 3\x00" + bytes(84)),
                        ("another program's tables", other.read_bytes())):
        yield "store file", label, blob, True, (lambda f, o: ["run", tmp / "store_scenario.toml", "--out", o]), ".sqlite"
    sc = _scenario_dict("mshts_5500x6500_closed_loop_fmu")
    sc["drive"]["fmu"] = str(tmp / "input.fmu")
    (tmp / "fmu_scenario.toml").write_text(to_toml(sc))
    for label, blob in (("empty", b""), ("text", b"an fmu\n"), ("zip without modelDescription.xml", _zip_without_header()),
                        ("binary", bytes(rng.randrange(256) for _ in range(512)))):
        yield "FMU file", label, blob, True, (lambda f, o: ["run", tmp / "fmu_scenario.toml", "--out", o]), ".fmu"


# ------------------------------------------------------------------------------------------ NPZ
def npz_inputs(rng, tmp: Path):
    blob = (SC / "tables/lab_ball_mill_305.npz").read_bytes()
    muts = []
    for _ in range(12):
        cut = rng.randrange(1, len(blob))
        muts.append((f"truncated at {cut}", blob[:cut], True))
    for _ in range(24):
        b = bytearray(blob)
        i = rng.randrange(len(b))
        b[i] ^= 1 << rng.randrange(8)
        muts.append((f"bit flip at byte {i}", bytes(b), False))       # a flip in a zip time stamp is harmless
    muts += [("empty file", b"", True), ("a text file", b"not a table\n", True),
             ("a zip without the header", _zip_without_header(), True)]
    sc = _scenario_dict("lab_ball_mill_305_advisory")
    sc["mill"]["table"] = str(tmp / "input.npz")
    (tmp / "table_scenario.toml").write_text(to_toml(sc))
    for label, data, must in muts:
        yield "table (surrogate eval)", label, data, must, \
            (lambda f, o: ["surrogate", "eval", f, "--speed", "0.6", "--filling", "0.3"]), ".npz"
        yield "table (scenario)", label, data, must, \
            (lambda f, o: ["run", tmp / "table_scenario.toml", "--out", o]), ".npz"


def _zip_without_header():
    import numpy as np

    b = io.BytesIO()
    np.savez(b, x=np.arange(3.0))
    return b.getvalue()


# ------------------------------------------------------------------------------------------ CLI args
def cli_inputs():
    case = SC / "cases/lab_ball_mill_305.toml"
    table = SC / "tables/lab_ball_mill_305.npz"
    sweep = SC / "tables/lab_ball_mill_305.sweep.toml"
    bad = ["nan", "inf", "-inf", "-1", "0", "1e300", "abc", ""]
    for v in bad:
        for flag in ("--speed", "--filling", "--liner"):
            a = {"--speed": "0.6", "--filling": "0.3", "--liner": "0.0", flag: v}
            yield "CLI surrogate eval", f"{flag} {v!r}", None, v != "0" or flag != "--liner", \
                (lambda f, o, a=a: ["surrogate", "eval", table, *sum(([k, x] for k, x in a.items()), [])]), None
        for flag in ("--filling", "--from-rpm", "--to-rpm", "--duration"):
            yield "CLI drive simulate", f"{flag} {v!r}", None, True, \
                (lambda f, o, flag=flag, v=v: ["drive", "simulate", flag, v]), None
        for flag in ("--threads", "--snapshots", "--tolerance"):
            yield "CLI dem run", f"{flag} {v!r}", None, True, \
                (lambda f, o, flag=flag, v=v: ["dem", "run", case, "--out", o, "--quiet", flag, v]), None
        for flag in ("--to-fraction", "--snapshots"):
            yield "CLI dem wear-campaign", f"{flag} {v!r}", None, True, \
                (lambda f, o, flag=flag, v=v: ["dem", "wear-campaign", SC / "cases/lab_ball_mill_305.toml",
                                               "--to-fraction", "0.2", "--out", o, "--quiet", flag, v]), None
        for flag in ("--workers", "--max-points", "--tolerance"):
            extra = ["--refine", "net_power_W"] if flag == "--tolerance" else []
            yield "CLI surrogate build", f"{flag} {v!r}", None, True, \
                (lambda f, o, flag=flag, v=v, extra=extra: ["surrogate", "build", sweep, "--out", o / "t.npz",
                                                            "--quiet", *extra, flag, v]), None
    for addr in ("not an address", "tcp://", "http://x:1", "::::"):
        yield "CLI surrogate build", f"--scheduler {addr!r}", None, True, \
            (lambda f, o, addr=addr: ["surrogate", "build", sweep, "--out", o / "t.npz", "--quiet", "--scheduler", addr]), None
    for s in ("horizon", "=1", "a..b=1", "liner.state=nan", "liner.state=1e300", "liner.wear_scale_factor=1e300",
              "ore.specific_energy_kWh_t=-1", "operation.candidates=1e9", "mill.case=42", "kind=1"):
        yield "CLI run --set", repr(s), None, True, \
            (lambda f, o, s=s: ["run", SC / "lab_ball_mill_305_advisory.toml", "--out", o, "--set", s]), None
    yield "CLI surrogate build", "--refine not_an_output", None, True, \
        (lambda f, o: ["surrogate", "build", sweep, "--out", o / "t.npz", "--quiet", "--refine", "nope",
                       "--tolerance", "0.05"]), None


# ------------------------------------------------------------------------------------------ runner
def all_inputs(tmp: Path):
    rng = random.Random(SEED)
    yield from toml_inputs(rng)
    yield from csv_inputs(rng, tmp)
    yield from npz_inputs(rng, tmp)
    yield from other_file_inputs(rng, tmp)
    yield from cli_inputs()


def fuzz(tmp: Path):
    """Run every input; returns (records, failures)."""
    records, failures = [], []
    tmp.mkdir(parents=True, exist_ok=True)
    with no_work():
        reference = {}                  # stdout of each command on the undamaged inputs (outcome 0 only)
        for k, (kind, label, blob, must, argv, suffix) in enumerate(all_inputs(tmp)):
            f = None
            if blob is not None:
                f = tmp / ("input" + suffix)
                f.write_bytes(blob)
            out = tmp / f"out{k}"
            outcome, lines, stdout = run_cli(argv(f, out))
            left = result_files(out)
            accepted = outcome == "would run"
            if outcome == 0 and kind.startswith("table"):
                # a flip the zip and the checksum do not see (a time stamp): the same answer as the intact table
                if kind not in reference:
                    shutil.copy(SC / "tables/lab_ball_mill_305.npz", tmp / "intact.npz")
                    reference[kind] = run_cli(argv(tmp / "intact.npz", out))[2]
                accepted = stdout == reference[kind]
            elif outcome == 0 and kind.startswith("CLI"):
                accepted = True           # a valid value of a command that runs no model (surrogate eval)
            ok = (outcome == 2 and len(lines) == 1 and "Traceback" not in lines[0]) or \
                 (accepted and not must and not lines)
            ok = ok and not left
            records.append((kind, label, outcome, ok))
            if not ok:
                failures.append(f"{kind}: {label}: outcome {outcome!r}, stderr {lines[-3:]!r}, left {left}")
            shutil.rmtree(out, ignore_errors=True)
    return records, failures


def test_fuzz_every_bad_input_exits_2_with_one_line(tmp_path):
    """Each generated input is refused with exit 2 and one line, or (only where the mutation can leave a valid
    file) reaches the run without having written anything; never a traceback or a result file."""
    records, failures = fuzz(tmp_path)
    assert len(records) > 500             # the generators must really produce inputs of every kind
    assert {r[0] for r in records} >= {"case", "sweep", "scenario (advisory)", "profile CSV", "positions CSV",
                                       "measurements CSV", "table (surrogate eval)", "CLI drive simulate"}
    assert not failures, f"{len(failures)} of {len(records)} inputs broke the promise:\n" + "\n".join(failures[:30])


def summary(records) -> str:
    by = {}
    for kind, _label, outcome, ok in records:
        c = by.setdefault(kind, Counter())
        c["inputs"] += 1
        c["exit 2" if outcome == 2 else str(outcome)] += 1
        c["broke the promise"] += 0 if ok else 1
    cols = ["inputs", "exit 2", "would run", "0", "traceback", "hang", "broke the promise"]
    rows = [f"| {kind} | " + " | ".join(str(c[k]) for k in cols) + " |" for kind, c in by.items()]
    tot = Counter()
    for c in by.values():
        tot.update(c)
    rows.append("| **all** | " + " | ".join(str(tot[k]) for k in cols) + " |")
    return "| kind | " + " | ".join(cols) + " |\n|" + "---|" * (len(cols) + 1) + "\n" + "\n".join(rows)


if __name__ == "__main__":               # counts for docs/reliability.md
    import tempfile
    import time

    sys.path.insert(0, str(ROOT))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        recs, fails = fuzz(Path(d))
    print(summary(recs))
    print(f"\n{len(recs)} inputs in {time.perf_counter() - t0:.1f} s; {len(fails)} failures")
    for f in fails:
        print(f)
    print("\naccepted (a valid file):")
    for kind, label, outcome, ok in recs:
        if outcome != 2:
            print(f"  {kind}: {label}: {outcome}")
