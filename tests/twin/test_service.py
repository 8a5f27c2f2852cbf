"""The live advisory service (``milltwin serve``) against a real OPC UA server on 127.0.0.1 (asyncua): the
same data played through the server gives the replay's advice bit for bit; a plant server restart, values
of bad quality, a tag that disappears and SIGTERM each have a test, bounded in time; the service's own
server refuses anonymous writes and a wrong password, a plant server that trusts one certificate refuses
another, and the plant's setpoint is written only when the scenario enables it.

The data is a slice of the shipped SYNTHETIC week, with the rows the replay repairs (unreadable times,
out-of-order and duplicate rows) repaired beforehand: a live server publishes in time order.
"""
from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "mshts_5500x6500_plant_tracking.toml"
EXPORT = REPO / "scenarios" / "data" / "mshts_5500x6500_historian_week_SYNTHETIC.csv"
SIGNALS = ["speed", "power", "feed", "load", "water", "sound"]
BOUND_S = 240          # no test here may take longer (a hang guard; each takes seconds)

# asyncua's server leaves a monitored item's data-change coroutine unawaited when a node is deleted under a
# subscription (the disappearing-tag test): its warning, not this project's
pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning"),
              pytest.mark.filterwarnings("ignore:coroutine 'MonitoredItemService.datachange_callback' was never "
                                         "awaited:RuntimeWarning")]


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _slice(tmp_path, rows):
    from milltwin.twin.historian import parse_times

    df = pd.read_csv(EXPORT, comment="#", nrows=rows)
    t, _ = parse_times(df["time"])
    ok = ~t.isna()
    df = df[ok].copy()
    df["_t"] = t[ok]
    df = df.sort_values("_t", kind="stable").drop_duplicates("_t").reset_index(drop=True)
    csv = tmp_path / "slice.csv"
    df.drop(columns="_t").to_csv(csv, index=False)
    return df, csv


def _overrides(tmp_path, csv, plant_port, pub_port, **extra):
    ov = {"historian.file": str(csv), "service.endpoint": f"opc.tcp://127.0.0.1:{plant_port}/plant/",
          "service.state_store": str(tmp_path / "state.sqlite"),
          "service.publish_endpoint": f"opc.tcp://127.0.0.1:{pub_port}/milltwin/", "service.stale_after_s": 2.0,
          "service.reconnect_max_s": 1.0}
    for s in SIGNALS:
        ov[f"service.nodes.{s}"] = f"ns=2;s=Plant.{s}"
    ov.update(extra)
    return ov


def _columns(sc, df):
    return {s: pd.to_numeric(df[sc.historian.tags[s].column], errors="coerce").to_numpy(float) for s in SIGNALS}


def _times(df):
    return [x.to_pydatetime() for x in df["_t"]]


async def _until(cond, timeout_s, step=0.1):
    t = 0.0
    while not cond():
        await asyncio.sleep(step)
        t += step
        if t > timeout_s:
            raise TimeoutError("condition not reached")


class Running:
    """The plant server and the service in this process's event loop."""

    def __init__(self, sc, df, cols, *, plant_kw=None):
        self.sc, self.df, self.cols = sc, df, cols
        self.times = _times(df)
        self.plant_kw = plant_kw or {}
        self.mills = []

    async def start_plant(self, at=0):
        from milltwin.twin.opcua_replay import plant_server

        self.server, self.nodes, _ = await plant_server(self.sc.service.endpoint, SIGNALS, initial=(
            self.times[at], {s: self.cols[s][at] for s in SIGNALS}), **self.plant_kw)

    async def start_service(self):
        from milltwin.twin import service

        self.stop = asyncio.Event()
        self.task = asyncio.create_task(service.serve([self.sc], ready=self.mills.extend, stop=self.stop))
        await _until(lambda: self.mills, 60)
        await _until(lambda: self.mills[0].health == "ok", 30)

    async def play(self, a, b, bad=None, pace_s=0.0):
        from milltwin.twin.opcua_replay import play

        await play(self.nodes, self.times[a:b], {s: c[a:b] for s, c in self.cols.items()}, bad=bad, pace_s=pace_s)

    async def serve_rows(self, until, bad=None):
        """The service started, every row after the first played (the first is the plant's value at the
        start), until it has processed ``until`` intervals."""
        await self.start_service()
        await self.play(1, len(self.times), bad=bad)
        await _until(lambda: self.mills[0].intervals >= until, 60)
        return self.mills[0]

    async def close(self):
        self.stop.set()
        await asyncio.wait_for(self.task, 30)
        await self.server.stop()


def _stored(sc):
    """The service's store: (advice given, events)."""
    from milltwin.twin.service import StateStore

    st = StateStore(sc.service.state_store)
    try:
        return st.advice(sc.name), st.events(sc.name)
    finally:
        st.close()


def _scenario(ov):
    from milltwin.twin.scenario import Scenario

    return Scenario.from_toml(SCENARIO, overrides=ov)


def _replay_advice(sc):
    from milltwin.twin.runner import check_inputs
    from milltwin.twin.tables import load_table
    from milltwin.twin.tracking import replay

    case = check_inputs(sc)
    fr, adv, data, tr = replay(sc, case, load_table(sc.mill.table_path, case))
    return fr, adv.to_dict("records")


KEYS = ("advised_speed_fraction_critical", "advised_speed_rpm", "band_low_fraction_critical",
        "band_high_fraction_critical", "reason", "binding", "tracked_ore_holdup_kg", "tracked_hardness",
        "tracked_power_bias_net_W", "tracked_liner_state")


def _same(a1, a2):
    """The advisories given at the same times, compared key by key (exact)."""
    by_t = {a["time"]: a for a in a2}
    n = 0
    for a in a1:
        b = by_t.get(a["time"])
        if b is None:
            continue
        n += 1
        for k in KEYS:
            assert a[k] == b[k], (a["time"], k, a[k], b[k])
    return n


def test_the_same_data_played_live_gives_the_replays_advice_bit_for_bit(tmp_path):
    df, csv = _slice(tmp_path, 600)
    sc = _scenario(_overrides(tmp_path, csv, _port(), _port()))
    fr, a1 = _replay_advice(sc)

    async def main():
        r = Running(sc, df, _columns(sc, df))
        await r.start_plant()
        # every interval but the last few (the Hampel window's later half is still to come)
        await r.serve_rows(len(fr) - sc.historian.policy.spike_window)
        await r.close()

    asyncio.run(asyncio.wait_for(main(), BOUND_S))
    a2, _ = _stored(sc)
    # every advice given in both is the same; the service lacks at most the replay's last two, whose intervals
    # the Hampel window's delay has not yet let out (600 rows: 40 advisories)
    assert _same(a1, a2) >= len(a1) - 2 >= 36


def test_a_plant_server_restart_is_an_outage_and_the_service_reconnects(tmp_path):
    df, csv = _slice(tmp_path, 300)
    sc = _scenario(_overrides(tmp_path, csv, _port(), _port()))

    async def main():
        r = Running(sc, df, _columns(sc, df))
        await r.start_plant()
        await r.start_service()
        await r.play(1, 120)
        await _until(lambda: r.mills[0].intervals >= 100, 60)
        await r.server.stop()                                   # the plant server goes down ...
        await _until(lambda: r.mills[0].health == "reconnecting", 30)
        await asyncio.sleep(1.5)
        await r.start_plant(at=120)                              # ... and comes back with its current values
        await _until(lambda: r.mills[0].health == "ok", 30)
        await r.play(121, 300)
        await _until(lambda: r.mills[0].intervals >= 250, 60)
        m = r.mills[0]
        await r.close()
        return m

    m = asyncio.run(asyncio.wait_for(main(), BOUND_S))
    kinds = [e[1] for e in _stored(sc)[1]]
    assert m.outages == 1 and "outage" in kinds and "reconnected" in kinds
    assert m.intervals >= 250


def test_values_of_bad_quality_are_bad_data(tmp_path):
    df, csv = _slice(tmp_path, 200)
    sc = _scenario(_overrides(tmp_path, csv, _port(), _port()))
    bad = {"power": np.zeros(len(df), bool)}
    bad["power"][50:60] = True                                   # 10 power samples with BadSensorFailure

    async def main():
        r = Running(sc, df, _columns(sc, df))
        await r.start_plant()
        m = await r.serve_rows(150, bad={"power": bad["power"][1:]})
        await r.close()
        return m

    m = asyncio.run(asyncio.wait_for(main(), BOUND_S))
    assert m.cleaner.counts["power"]["bad_quality"] == 10
    assert m.session.tracker.handling["power"]["skipped"] >= 10          # on_bad_quality = "skip"


def test_a_tag_that_disappears_closes_its_intervals_as_gaps(tmp_path):
    df, csv = _slice(tmp_path, 260)
    sc = _scenario(_overrides(tmp_path, csv, _port(), _port()))

    async def main():
        r = Running(sc, df, _columns(sc, df))
        await r.start_plant()
        await r.start_service()
        await r.play(1, 100)
        await _until(lambda: r.mills[0].intervals >= 80, 60)
        await r.server.delete_nodes([r.nodes["sound"]])          # the sound tag is removed from the server
        cols = {s: c for s, c in r.cols.items() if s != "sound"}
        from milltwin.twin.opcua_replay import play

        await play({s: r.nodes[s] for s in cols}, r.times[100:260], {s: c[100:260] for s, c in cols.items()},
                   pace_s=0.03)
        await _until(lambda: r.mills[0].intervals >= 220, 60)
        m = r.mills[0]
        await r.close()
        return m

    m = asyncio.run(asyncio.wait_for(main(), BOUND_S))
    ev = _stored(sc)[1]
    assert any(k == "tag_stale" and d == "sound" for _, k, d in ev), ev
    assert m.cleaner.counts["sound"]["gap"] >= 100 and m.intervals >= 220


def test_sigterm_saves_the_state_and_a_restart_resumes_it(tmp_path):
    """The service as a process: SIGTERM mid-way exits 0 with its state saved; restarted, it goes on from
    there, and its advice over the whole slice is the replay's (the state is saved and restored exactly)."""
    df, csv = _slice(tmp_path, 420)
    ov = _overrides(tmp_path, csv, _port(), _port())
    sc = _scenario(ov)
    fr, a1 = _replay_advice(sc)
    sets = sum((["--set", f"{k}={json.dumps(v) if isinstance(v, float) else v}"] for k, v in ov.items()), [])
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    db = sc.service.state_store

    def intervals():
        if not db.exists():
            return 0
        try:
            with sqlite3.connect(str(db)) as c:
                r = c.execute("SELECT state FROM service_state WHERE name = ?", (sc.name,)).fetchone()
        except sqlite3.Error:
            return 0
        return 0 if r is None else json.loads(r[0])["intervals"]

    async def main():
        r = Running(sc, df, _columns(sc, df))
        await r.start_plant()

        async def start():
            p = await asyncio.create_subprocess_exec(sys.executable, "-m", "milltwin.twin.cli", "serve", str(SCENARIO), *sets,
                                                     cwd=str(REPO), env=env, stdout=asyncio.subprocess.PIPE,
                                                     stderr=asyncio.subprocess.PIPE)
            return p

        async def connected():
            """The service's own server says its tracker is connected (health ok)."""
            from asyncua import Client

            url = sc.service.publish_endpoint
            for _ in range(600):
                try:
                    async with Client(url, timeout=2) as c:
                        h = await c.get_node(f"ns=2;s=Advisory.{sc.name}.TrackerHealth").read_value()
                        if h == "ok":
                            return
                except Exception:      # noqa: BLE001 - not up yet
                    pass
                await asyncio.sleep(0.2)
            raise TimeoutError("the service did not connect")

        p = await start()
        await connected()
        await r.play(1, 200, pace_s=0.01)
        try:
            await _until(lambda: intervals() >= 150, 120, step=0.3)
        except TimeoutError:
            p.kill()
            out, err = await p.communicate()
            raise AssertionError(err.decode()[-3000:]) from None
        p.send_signal(signal.SIGTERM)
        out, err = await asyncio.wait_for(p.communicate(), 60)
        assert p.returncode == 0, err.decode()[-2000:]
        n_stop = intervals()
        p = await start()
        await connected()
        await r.play(200, len(df), pace_s=0.01)
        await _until(lambda: intervals() >= len(fr) - sc.historian.policy.spike_window, 120, step=0.3)
        p.send_signal(signal.SIGTERM)
        out, err = await asyncio.wait_for(p.communicate(), 60)
        assert p.returncode == 0, err.decode()[-2000:]
        await r.server.stop()
        return n_stop

    n_stop = asyncio.run(asyncio.wait_for(main(), BOUND_S))
    a2, ev = _stored(sc)
    kinds = [e[1] for e in ev]
    assert n_stop >= 150 and kinds.count("stopped_cleanly") == 2 and "resumed" in kinds
    # as the uninterrupted comparison: at most the replay's last two advisories not yet out (420 rows: 28)
    assert _same(a1, a2) >= len(a1) - 2 >= 24


def _cert(tmp, name):
    from cryptography.x509.oid import ExtendedKeyUsageOID

    from asyncua.crypto.cert_gen import setup_self_signed_certificate

    key, cert = tmp / f"{name}_key.pem", tmp / f"{name}_cert.der"
    asyncio.run(setup_self_signed_certificate(key, cert, f"urn:milltwin:{name}", "127.0.0.1",
                                              [ExtendedKeyUsageOID.CLIENT_AUTH, ExtendedKeyUsageOID.SERVER_AUTH],
                                              {"countryName": "CL", "organizationName": "milltwin tests",
                                               "commonName": name}))
    return cert, key


def test_the_advisory_server_refuses_anonymous_writes_and_a_wrong_password(tmp_path, monkeypatch):
    from asyncua import Client, ua

    monkeypatch.setenv("MILLTWIN_TEST_ADVISORY_PW", "s3cret-pass")
    df, csv = _slice(tmp_path, 60)
    pub = _port()
    sc = _scenario(_overrides(tmp_path, csv, _port(), pub, **{"service.publish_user": "operator",
                                                             "service.publish_password_env": "MILLTWIN_TEST_ADVISORY_PW"}))
    url = f"opc.tcp://127.0.0.1:{pub}/milltwin/"
    nid = f"ns=2;s=Advisory.{sc.name}.OperatorAcknowledged"

    async def main():
        r = Running(sc, df, _columns(sc, df))
        await r.start_plant()
        await r.start_service()
        async with Client(url) as anon:                           # anonymous: may read ...
            node = anon.get_node(nid)
            assert await node.read_value() is False
            with pytest.raises(ua.UaStatusCodeError, match="BadUserAccessDenied"):   # ... not write
                await node.write_value(True)
        c = Client(url)
        c.set_user("operator")
        c.set_password("wrong")
        with pytest.raises(Exception):
            await c.connect()
        c = Client(url)
        c.set_user("operator")
        c.set_password("s3cret-pass")
        async with c:
            await c.get_node(nid).write_value(True)
            assert await c.get_node(nid).read_value() is True
        await r.close()

    asyncio.run(asyncio.wait_for(main(), BOUND_S))


@pytest.mark.parametrize("mode", ["Sign", "SignAndEncrypt"])
def test_a_secure_channel_connects_with_the_trusted_certificate_and_refuses_another(tmp_path, mode):
    from asyncua import Client
    from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
    from asyncua.crypto.truststore import TrustStore
    from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions
    from asyncua import ua

    certs = tmp_path / "certs"
    trusted = tmp_path / "trusted"
    certs.mkdir()
    trusted.mkdir()
    srv_cert, srv_key = _cert(certs, "plant")
    svc_cert, svc_key = _cert(certs, "service")
    bad_cert, bad_key = _cert(certs, "stranger")
    (trusted / "service_cert.der").write_bytes(svc_cert.read_bytes())
    df, csv = _slice(tmp_path, 120)
    sc = _scenario(_overrides(tmp_path, csv, _port(), _port(), **{
        "service.security": mode, "service.certificate": str(svc_cert),
        "service.private_key": str(svc_key), "service.server_certificate": str(srv_cert)}))

    async def main():
        store = TrustStore([trusted], [])
        await store.load()
        val = CertificateValidator(CertificateValidatorOptions.TRUSTED_VALIDATION | CertificateValidatorOptions.PEER_CLIENT,
                                   store)
        r = Running(sc, df, _columns(sc, df), plant_kw=dict(certificate=srv_cert, private_key=srv_key,
                                                             security=mode, validator=val))
        await r.start_plant()
        c = Client(sc.service.endpoint, timeout=4)                # a client whose certificate the plant does not trust
        await c.set_security(SecurityPolicyBasic256Sha256, str(bad_cert), str(bad_key), server_certificate=str(srv_cert),
                             mode=getattr(ua.MessageSecurityMode, mode))
        with pytest.raises(Exception):
            await c.connect()
        await r.serve_rows(80)                                    # the service's certificate is trusted
        await r.close()

    asyncio.run(asyncio.wait_for(main(), BOUND_S))


def test_the_service_logs_in_to_a_plant_server_that_refuses_anonymous_sessions(tmp_path, monkeypatch):
    from asyncua import Client

    monkeypatch.setenv("MILLTWIN_TEST_PLANT_PW", "plant-pass")
    df, csv = _slice(tmp_path, 100)
    sc = _scenario(_overrides(tmp_path, csv, _port(), _port(), **{"service.username": "milltwin",
                                                                 "service.password_env": "MILLTWIN_TEST_PLANT_PW"}))

    async def main():
        r = Running(sc, df, _columns(sc, df), plant_kw={"users": {"milltwin": "plant-pass"}})
        await r.start_plant()
        with pytest.raises(Exception):                             # anonymous: refused
            async with Client(sc.service.endpoint, timeout=4):
                pass
        await r.serve_rows(70)
        await r.close()

    asyncio.run(asyncio.wait_for(main(), BOUND_S))


@pytest.mark.parametrize("enabled", [False, True])
def test_the_plant_setpoint_is_written_only_when_enabled(tmp_path, enabled):
    df, csv = _slice(tmp_path, 120)
    ov = _overrides(tmp_path, csv, _port(), _port(), **{"service.write_setpoint_node": "ns=2;s=Plant.SpeedSetpoint",
                                                       "service.write_setpoint": enabled})
    sc = _scenario(ov)

    async def main():
        r = Running(sc, df, _columns(sc, df), plant_kw={"extra": ("SpeedSetpoint",)})
        await r.start_plant()
        await r.serve_rows(90)
        await asyncio.sleep(0.5)
        v = await r.nodes["SpeedSetpoint"].read_value()
        adv = r.mills[0].session.latest_advice
        await r.close()
        return v, adv

    v, adv = asyncio.run(asyncio.wait_for(main(), BOUND_S))
    assert adv is not None
    assert v == (pytest.approx(adv["advised_speed_rpm"], rel=1e-12) if enabled else 0.0)


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "milltwin.twin.cli", *map(str, args)], cwd=REPO, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})}, timeout=120)


def test_serve_refuses_a_scenario_it_cannot_serve_with_one_line(tmp_path):
    r = _cli("serve", REPO / "scenarios" / "mshts_5500x6500_advisory.toml")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "plant_tracking" in r.stderr, r.stderr
    r = _cli("serve", SCENARIO, "--set", "service.publish_user=operator", "--set",
             "service.publish_password_env=MILLTWIN_TEST_NOT_SET", "--set", f"service.state_store={tmp_path / 's.sqlite'}",
             "--set", f"service.publish_endpoint=opc.tcp://127.0.0.1:{_port()}/milltwin/")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "MILLTWIN_TEST_NOT_SET" in r.stderr, r.stderr
    r = _cli("serve", SCENARIO, "--set", "service.security=Sign")
    assert r.returncode == 2 and "service.security" in r.stderr and "certificate" in r.stderr, r.stderr
