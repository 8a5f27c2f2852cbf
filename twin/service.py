"""``milltwin serve SCENARIO``: the live advisory service over OPC UA (docs/plant_data.md, "Live service").

An OPC UA client (asyncua) subscribes to the plant tags of a ``plant_tracking`` scenario's ``[service]``
table and runs the same tracker as the replay: every data change goes, with its source timestamp and its
status code, into the replay's own :class:`twin.historian.StreamCleaner` (a value of bad status is
``bad_quality`` bad data), and each finished interval into the replay's :class:`twin.tracking.TrackingSession`.
The same samples played through a server therefore give the replay's advice bit for bit.

It publishes on a server of its own (``publish_endpoint``): recommended speed (rpm and fraction of critical),
reason, band, binding constraint, the tracked holdup, hardness and power bias, tracker health, outages, the
last update time and the intervals processed. Only ``OperatorAcknowledged`` is writable there, and only by an
authenticated user (``publish_user``, password from the environment variable ``publish_password_env``);
anonymous writes are refused (BadUserAccessDenied). It never writes to the plant unless the scenario names
``write_setpoint_node`` and sets ``write_setpoint = true``.

Faults: a lost connection (the plant server restarts) is retried with exponential back-off up to
``reconnect_max_s``, each outage recorded; a tag that stops reporting for ``stale_after_s`` while the
others go on has its intervals closed as gaps (the policy's ``on_gap``); a tag missing from the server
is recorded and treated the same. SIGTERM (or SIGINT) ends the service cleanly: the tracker's state is
saved to the SQLite ``state_store`` after every interval in one transaction, and a restart resumes from it.

Security: ``security = "None" | "Sign" | "SignAndEncrypt"`` (Basic256Sha256) with the client's
``certificate`` (DER) and ``private_key`` (PEM), optionally the server's certificate; user authentication by
``username`` and the password in ``password_env``. The service's own server offers the same policies
(with its certificate when given).
"""
from __future__ import annotations

import asyncio
import json
import os
import signal
import sqlite3
import time as _time
from dataclasses import dataclass
from pathlib import Path

from milltwin.millbase.errors import InputError

SECURITY = ("None", "Sign", "SignAndEncrypt")
PUBLISHED = ("RecommendedSpeed_rpm", "RecommendedSpeed_fraction_critical", "BandLow_fraction_critical",
             "BandHigh_fraction_critical", "Reason", "Binding", "OreHoldup_kg", "Hardness", "PowerBias",
             "TrackerHealth", "Outages", "LastUpdate", "IntervalsProcessed", "OperatorAcknowledged")


@dataclass(frozen=True)
class ServiceSpec:
    """``[service]`` of a plant_tracking scenario."""
    endpoint: str
    nodes: dict                              # signal -> node id ("ns=2;s=Mill.Speed")
    state_store: Path
    security: str = "None"
    certificate: Path | None = None
    private_key: Path | None = None
    server_certificate: Path | None = None
    username: str | None = None
    password_env: str | None = None
    publish_endpoint: str | None = "opc.tcp://127.0.0.1:4841/milltwin/"
    publish_user: str | None = None
    publish_password_env: str | None = None
    reconnect_max_s: float = 30.0
    stale_after_s: float = 120.0
    publishing_interval_ms: float = 100.0
    queue_size: int = 10000
    write_setpoint_node: str | None = None
    write_setpoint: bool = False


def parse_service(t, resolve, tags) -> ServiceSpec:
    ep = t.get("endpoint", "str", check=lambda s: s.startswith("opc.tcp://"), allowed="an opc.tcp:// URL")
    nt = t.sub("nodes")
    nodes = {}
    for sig in nt.data:
        if sig not in tags:
            raise InputError(nt.name(sig), nt.data[sig], f"names no tag of [historian.tags] ({sorted(tags)})")
        nodes[sig] = nt.get(sig, "str", check=lambda s: "=" in s, allowed="an OPC UA node id, e.g. ns=2;s=Mill.Speed")
    nt.finish()
    for sig in tags:
        if sig not in nodes and sig in ("speed", "feed", "power", "current", "load"):
            raise InputError(f"service.nodes.{sig}", None, "is required: the tag of [historian.tags] has no node")
    store = resolve(t.get("state_store", "str", allowed="path of the SQLite file the service keeps its state in"))
    sec = t.choice("security", SECURITY, "None")
    paths = {}
    for key in ("certificate", "private_key", "server_certificate"):
        v = t.get(key, "str", None)
        if v is not None:
            v = resolve(v)
            if not v.is_file():
                raise InputError(f"service.{key}", str(v), "file not found")
        paths[key] = v
    if sec != "None" and (paths["certificate"] is None or paths["private_key"] is None):
        raise InputError("service.security", sec, "needs service.certificate (DER) and service.private_key (PEM)")
    user = t.get("username", "str", None)
    pw_env = t.get("password_env", "str", None)
    if (user is None) != (pw_env is None):
        raise InputError("service.username" if user is None else "service.password_env", None,
                         "give both username and password_env (the password's environment variable), or neither")
    pub = t.get("publish_endpoint", "str", "opc.tcp://127.0.0.1:4841/milltwin/",
                check=lambda s: s == "" or s.startswith("opc.tcp://"), allowed="an opc.tcp:// URL, or \"\" for none")
    puser = t.get("publish_user", "str", None)
    ppw = t.get("publish_password_env", "str", None)
    if (puser is None) != (ppw is None):
        raise InputError("service.publish_user" if puser is None else "service.publish_password_env", None,
                         "give both publish_user and publish_password_env, or neither (then nobody may write)")
    rmax = t.get("reconnect_max_s", "float", 30.0, check=lambda v: 0.1 <= v <= 3600, allowed="must be in [0.1, 3600] s")
    stale = t.get("stale_after_s", "float", 120.0, check=lambda v: v > 0, allowed="must be > 0 s")
    pint = t.get("publishing_interval_ms", "float", 100.0, check=lambda v: 10 <= v <= 60000,
                 allowed="must be in [10, 60000] ms")
    qs = t.get("queue_size", "int", 10000, check=lambda v: 1 <= v <= 1_000_000, allowed="must be in [1, 1e6]")
    wnode = t.get("write_setpoint_node", "str", None)
    wen = t.get("write_setpoint", "bool", False)
    if wen and wnode is None:
        raise InputError("service.write_setpoint", True, "needs service.write_setpoint_node (the plant's speed setpoint)")
    t.finish()
    return ServiceSpec(ep, nodes, store, sec, paths["certificate"], paths["private_key"], paths["server_certificate"],
                       user, pw_env, pub or None, puser, ppw, rmax, stale, pint, qs, wnode, wen)


# ------------------------------------------------------------------------------------------- saved state
class StateStore:
    """The service's SQLite file: its state after every interval, the advice it gave, and its events."""

    def __init__(self, path: Path):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(str(path), isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(
            "CREATE TABLE IF NOT EXISTS service_state (name TEXT PRIMARY KEY, saved_utc TEXT, state TEXT);"
            "CREATE TABLE IF NOT EXISTS service_advice (name TEXT, time TEXT, record TEXT, PRIMARY KEY (name, time));"
            "CREATE TABLE IF NOT EXISTS service_events (name TEXT, time_utc TEXT, kind TEXT, detail TEXT);")

    def load(self, name):
        r = self.db.execute("SELECT state FROM service_state WHERE name = ?", (name,)).fetchone()
        return None if r is None else json.loads(r[0])

    def save(self, name, state, advice=()):
        """The state and the advice closed since the last save, in one transaction."""
        now = _utc_now()
        with self.db:
            self.db.execute("BEGIN")
            self.db.execute("INSERT OR REPLACE INTO service_state VALUES (?, ?, ?)", (name, now, json.dumps(state)))
            for a in advice:
                self.db.execute("INSERT OR REPLACE INTO service_advice VALUES (?, ?, ?)", (name, a["time"], json.dumps(a)))

    def event(self, name, kind, detail=""):
        with self.db:
            self.db.execute("INSERT INTO service_events VALUES (?, ?, ?, ?)", (name, _utc_now(), kind, str(detail)))

    def advice(self, name):
        return [json.loads(r[0]) for r in self.db.execute("SELECT record FROM service_advice WHERE name = ? ORDER BY time",
                                                           (name,))]

    def events(self, name):
        return self.db.execute("SELECT time_utc, kind, detail FROM service_events WHERE name = ? ORDER BY rowid",
                               (name,)).fetchall()

    def close(self):
        self.db.close()


def _utc_now():
    from datetime import datetime, timezone

    return datetime.now(timezone.utc).isoformat()


def cleaner_state(c) -> dict:
    """A :class:`twin.historian.StreamCleaner` as plain data."""
    sig = {}
    for s, st in c.sig.items():
        sig[s] = {"window": [list(w) for w in st.window], "run_value": st.run_value, "run_start": st.run_start,
                  "last_t": st.last_t, "decided_k": st.decided_k,
                  "acc": {str(k): v for k, v in st.acc.items()}, "day": list(st.day) if st.day else None}
    return {"t0": c.t0, "next_k": c.next_k, "counts": c.counts, "rows": c.rows, "stale": sorted(c.stale),
            "offset_ns": c.offset_ns, "sig": sig}


def load_cleaner(c, d) -> None:
    c.t0, c.next_k, c.counts, c.rows = d["t0"], d["next_k"], d["counts"], d["rows"]
    c.stale, c.offset_ns = set(d["stale"]), d["offset_ns"]
    for s, v in d["sig"].items():
        st = c.sig[s]
        st.window.clear()
        st.window.extend(tuple(w) for w in v["window"])
        st.run_value, st.run_start, st.last_t, st.decided_k = v["run_value"], v["run_start"], v["last_t"], v["decided_k"]
        st.acc = {int(k): a for k, a in v["acc"].items()}
        st.day = tuple(v["day"]) if v["day"] else None


# ------------------------------------------------------------------------------------------- one mill
class MillService:
    """One mill's tracker fed from OPC UA samples (the replay's cleaner and session)."""

    def __init__(self, sc, case, t, store: StateStore):
        from .historian import StreamCleaner
        from .tracking import TrackingSession

        self.sc, self.spec, self.store = sc, sc.service, store
        self.name = sc.name
        self.session = TrackingSession(sc, case, t)
        self.cleaner = StreamCleaner(sc.historian, sc.tracker.interval_s, self.session.tracker.wc)
        self.cleaner.stale |= set(sc.historian.tags) - set(self.spec.nodes)    # tags with no node: never waited for
        self.health = "starting"
        self.outages = 0
        self.intervals = 0
        self.last_update = None
        self.unsaved_advice = []
        saved = store.load(self.name)
        if saved is not None:
            load_cleaner(self.cleaner, saved["cleaner"])
            self.session.load_state(saved["session"])
            self.outages, self.intervals = saved.get("outages", 0), saved.get("intervals", 0)
            store.event(self.name, "resumed", f"from interval {self.intervals}")
        self.last_sample = {}                # signal -> wall time of its last sample [s]
        self.last_published = {}             # advisory node -> the value last written there

    def push(self, signal_name, t_ns, value, good):
        self.cleaner.push(signal_name, t_ns, value, good)
        self.last_sample[signal_name] = _time.monotonic()

    def check_stale(self):
        """Tags silent for stale_after_s while another reports: their intervals close as gaps."""
        if not self.last_sample:
            return
        newest = max(self.last_sample.values())
        for s in self.spec.nodes:
            last = self.last_sample.get(s)
            if last is None or newest - last > self.spec.stale_after_s:
                if s not in self.cleaner.stale:
                    self.cleaner.stale.add(s)
                    self.store.event(self.name, "tag_stale", s)

    def process(self) -> bool:
        """Run the tracker over the finished intervals (the state saved when any was); whether any was."""
        new = False
        for end, values, reasons in self.cleaner.intervals():
            row, closed = self.session.interval(end, values, reasons)
            if row is None:
                if self.session.tracker.stopped is not None and self.health != "stopped":
                    self.health = "stopped"
                    self.store.event(self.name, "stopped", json.dumps(self.session.tracker.stopped))
                continue
            self.intervals += 1
            self.last_update = end
            new = True
            if closed is not None:
                self.unsaved_advice.append(closed)
        if new:
            self.save()
        return new

    def save(self):
        state = {"cleaner": cleaner_state(self.cleaner), "session": self.session.state_dict(),
                 "outages": self.outages, "intervals": self.intervals}
        adv = self.unsaved_advice
        if self.session.latest_advice is not None:      # the advice given now, before its interval is complete
            adv = adv + [dict(self.session.latest_advice, open=True)]
        self.store.save(self.name, state, adv)
        self.unsaved_advice = []

    def published(self) -> dict:
        a = self.session.latest_advice or {}
        e = self.session.tracker.ekf
        z = e.z
        f = lambda k: float(a[k]) if k in a and a[k] is not None else float("nan")
        return {"RecommendedSpeed_rpm": f("advised_speed_rpm"),
                "RecommendedSpeed_fraction_critical": f("advised_speed_fraction_critical"),
                "BandLow_fraction_critical": f("band_low_fraction_critical"),
                "BandHigh_fraction_critical": f("band_high_fraction_critical"),
                "Reason": str(a.get("reason", "")), "Binding": str(a.get("binding", "")),
                "OreHoldup_kg": float(z[0]), "Hardness": float(z[1]),
                "PowerBias": float(z[2]) if len(z) > 2 else 0.0,
                "TrackerHealth": self.health, "Outages": int(self.outages), "IntervalsProcessed": int(self.intervals)}


# ------------------------------------------------------------------------------------------- the advisory server
class _AdvisoryRules:
    """Anonymous sessions may read, browse and subscribe; only an authenticated user may write; only an
    administrator may change the address space."""

    def __init__(self):
        from asyncua import ua
        from asyncua.crypto.permission_rules import ADMIN_TYPES

        self.write = ua.NodeId(ua.ObjectIds.WriteRequest_Encoding_DefaultBinary)
        self.admin = set(map(ua.NodeId, ADMIN_TYPES))

    def check_validity(self, user, action_type_id, body):
        from asyncua.crypto.permission_rules import UserRole

        if action_type_id in self.admin:
            return user.role == UserRole.Admin
        if action_type_id == self.write:
            return user.role in (UserRole.User, UserRole.Admin)
        return True


class _Users:
    """The advisory server's one user (name and password from the scenario and the environment)."""

    def __init__(self, user, password):
        self.user, self.password = user, password

    def get_user(self, iserver, username=None, password=None, certificate=None):
        import hmac

        from asyncua.crypto.permission_rules import User, UserRole

        if username is None:
            return User(role=UserRole.Anonymous)
        if self.user is not None and username == self.user and password is not None \
                and hmac.compare_digest(str(password), str(self.password)):
            return User(role=UserRole.User, name=username)
        return None                              # a wrong name or password is refused


def _password(env_name, field_name):
    if env_name is None:
        return None
    v = os.environ.get(env_name)
    if v is None:
        raise InputError(field_name, env_name, "names an environment variable that is not set")
    return v


async def start_advisory_server(spec: ServiceSpec, mills):
    """The service's own OPC UA server with one object per mill (variables :data:`PUBLISHED`)."""
    from asyncua import Server, ua

    server = Server(user_manager=_Users(spec.publish_user, _password(spec.publish_password_env,
                                                                     "service.publish_password_env")))
    await server.init()
    server.set_endpoint(spec.publish_endpoint)
    server.set_server_name("milltwin advisory")
    policies = [ua.SecurityPolicyType.NoSecurity]
    if spec.certificate is not None and spec.private_key is not None:
        await server.load_certificate(str(spec.certificate))
        await server.load_private_key(str(spec.private_key))
        policies = {"None": [ua.SecurityPolicyType.NoSecurity],
                    "Sign": [ua.SecurityPolicyType.Basic256Sha256_Sign],
                    "SignAndEncrypt": [ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt]}[spec.security]
    server.set_security_policy(policies, permission_ruleset=_AdvisoryRules())
    tokens = [ua.AnonymousIdentityToken] + ([ua.UserNameIdentityToken] if spec.publish_user else [])
    server.set_identity_tokens(tokens)
    idx = await server.register_namespace("urn:milltwin:advisory")
    nodes = {}
    for m in mills:
        obj = await server.nodes.objects.add_object(ua.NodeId(f"Advisory.{m.name}", idx), f"Advisory.{m.name}")
        vs = {}
        for key in PUBLISHED:
            init = {"Reason": "", "Binding": "", "TrackerHealth": "starting", "OperatorAcknowledged": False,
                    "Outages": ua.Variant(0, ua.VariantType.Int32),
                    "IntervalsProcessed": ua.Variant(0, ua.VariantType.Int64),
                    "LastUpdate": ua.Variant(None, ua.VariantType.DateTime)}.get(key, float("nan"))
            vs[key] = await obj.add_variable(ua.NodeId(f"Advisory.{m.name}.{key}", idx), key, init)
        await vs["OperatorAcknowledged"].set_writable()
        nodes[m.name] = vs
    await server.start()
    return server, nodes


async def publish(nodes, m: MillService):
    """Write the mill's published values that changed since the last write (none without an own server)."""
    from asyncua import ua

    if not nodes:
        return
    vals = m.published()
    if m.last_update is not None:
        vals["LastUpdate"] = m.last_update.to_pydatetime()
    types = {"Outages": ua.VariantType.Int32, "IntervalsProcessed": ua.VariantType.Int64,
             "LastUpdate": ua.VariantType.DateTime}
    last = m.last_published
    for key, v in vals.items():
        if key in last and (last[key] == v or (v != v and last[key] != last[key])):     # unchanged (NaN too)
            continue
        await nodes[key].write_value(ua.Variant(v, types[key]) if key in types else v)
        last[key] = v


# ------------------------------------------------------------------------------------------- the client loop
class _Handler:
    def __init__(self, queue, signals):
        self.queue, self.signals = queue, signals

    def datachange_notification(self, node, val, data):
        dv = data.monitored_item.Value
        t = dv.SourceTimestamp or dv.ServerTimestamp
        good = dv.StatusCode is None or dv.StatusCode.is_good()
        self.queue.put_nowait((self.signals[node.nodeid.to_string()], t, val, good))

    def status_change_notification(self, status):
        self.queue.put_nowait(("__status__", None, status, False))


def _t_ns(t) -> int:
    from datetime import timezone

    if t.tzinfo is None:
        t = t.replace(tzinfo=timezone.utc)
    return int(round(t.timestamp() * 1e6)) * 1000


def certificate_uri(path) -> str | None:
    """The application URI in a certificate's subject alternative names, or None."""
    from cryptography import x509

    data = Path(path).read_bytes()
    try:
        cert = x509.load_der_x509_certificate(data)
    except ValueError:
        cert = x509.load_pem_x509_certificate(data)
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return None
    uris = san.get_values_for_type(x509.UniformResourceIdentifier)
    return uris[0] if uris else None


async def _connect(spec: ServiceSpec):
    from asyncua import Client

    c = Client(spec.endpoint, timeout=4)
    if spec.certificate is not None:           # the session's application URI is the certificate's (Part 4, 5.6.2)
        uri = certificate_uri(spec.certificate)
        if uri:
            c.application_uri = uri
    if spec.security != "None":
        from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
        from asyncua import ua

        mode = ua.MessageSecurityMode.Sign if spec.security == "Sign" else ua.MessageSecurityMode.SignAndEncrypt
        await c.set_security(SecurityPolicyBasic256Sha256, str(spec.certificate), str(spec.private_key),
                             server_certificate=str(spec.server_certificate) if spec.server_certificate else None, mode=mode)
    if spec.username is not None:
        c.set_user(spec.username)
        c.set_password(_password(spec.password_env, "service.password_env"))
    await c.connect()
    return c


async def run_mill(m: MillService, nodes, stop: asyncio.Event):
    """Follow one mill until ``stop``: connect, subscribe, track, publish; reconnect with back-off."""
    from asyncua import ua

    spec = m.spec
    backoff = 0.5
    outage_since = None
    while not stop.is_set():
        client = None
        try:
            client = await _connect(spec)
            queue: asyncio.Queue = asyncio.Queue()
            by_id = {}
            ok_nodes = []
            for sig, nid in spec.nodes.items():
                node = client.get_node(nid)
                try:
                    await node.read_browse_name()
                except ua.UaStatusCodeError as exc:
                    m.store.event(m.name, "tag_missing", f"{sig} {nid}: {exc}")
                    m.cleaner.stale.add(sig)
                    continue
                by_id[node.nodeid.to_string()] = sig
                ok_nodes.append(node)
            sub = await client.create_subscription(spec.publishing_interval_ms, _Handler(queue, by_id))
            # every sample, repeated values too (a stuck transmitter repeats one value with new timestamps): the
            # trigger StatusValueTimestamp (OPC UA Part 4, 7.22.2), through asyncua's own request builder
            await sub._subscribe(ok_nodes, mfilter=ua.DataChangeFilter(Trigger=ua.DataChangeTrigger.StatusValueTimestamp),
                                 queuesize=spec.queue_size, sampling_interval=0.0)
            if outage_since is not None:
                m.store.event(m.name, "reconnected", f"after {_time.monotonic() - outage_since:.1f} s")
                outage_since = None
            if m.health in ("starting", "reconnecting"):
                m.health = "ok"
            await publish(nodes, m)
            backoff = 0.5
            setpoint = client.get_node(spec.write_setpoint_node) if spec.write_setpoint and spec.write_setpoint_node else None
            last_adv = None
            while not stop.is_set():
                try:
                    item = await asyncio.wait_for(queue.get(), timeout=1.0)
                except asyncio.TimeoutError:
                    await client.check_connection()
                    m.check_stale()
                    if m.process():
                        await publish(nodes, m)
                    continue
                batch = [item]
                while not queue.empty():
                    batch.append(queue.get_nowait())
                for sig, t, val, good in batch:
                    if sig == "__status__":
                        raise ConnectionError(f"subscription status {val}")
                    if t is None:
                        continue
                    m.push(sig, _t_ns(t), val, good)
                m.check_stale()
                if m.process():
                    await publish(nodes, m)
                    adv = m.session.latest_advice
                    if setpoint is not None and adv is not None and adv is not last_adv:
                        await setpoint.write_value(float(adv["advised_speed_rpm"]))
                        m.store.event(m.name, "setpoint_written", f"{adv['advised_speed_rpm']:.4g} rpm")
                    last_adv = adv
        except (OSError, ConnectionError, asyncio.TimeoutError, ua.UaError, RuntimeError) as exc:
            if stop.is_set():
                break
            if outage_since is None:
                outage_since = _time.monotonic()
                m.outages += 1
                m.store.event(m.name, "outage", f"{type(exc).__name__}: {exc}")
            m.health = "reconnecting"
            try:
                await publish(nodes, m)
            except Exception:           # noqa: BLE001 - the own server going down must not end the loop
                pass
            try:
                await asyncio.wait_for(stop.wait(), timeout=backoff)
            except asyncio.TimeoutError:
                pass
            backoff = min(2.0 * backoff, spec.reconnect_max_s)
        finally:
            if client is not None:
                try:
                    await client.disconnect()
                except Exception:       # noqa: BLE001 - a dead connection cannot be closed cleanly
                    pass
    m.save()


async def serve(scenarios, ready=None, stop: asyncio.Event | None = None):
    """Run the service for one or more plant_tracking scenarios (one process, one advisory server, the
    first scenario's ``[service]`` settings for that server) until SIGTERM/SIGINT or ``stop``."""
    from .runner import check_inputs
    from .tables import load_table

    mills, stores = [], {}
    for sc in scenarios:
        case = check_inputs(sc)
        t = load_table(sc.mill.table_path, case)
        path = sc.service.state_store
        if path not in stores:
            stores[path] = StateStore(path)
        mills.append(MillService(sc, case, t, stores[path]))
    stop = stop or asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            loop.add_signal_handler(sig, stop.set)
        except (NotImplementedError, RuntimeError):
            pass
    server, nodes = (None, {m.name: {} for m in mills})
    if mills[0].spec.publish_endpoint:
        server, nodes = await start_advisory_server(mills[0].spec, mills)
    if ready is not None:
        ready(mills)
    try:
        await asyncio.gather(*(run_mill(m, nodes[m.name], stop) for m in mills))
    finally:
        for m in mills:
            m.save()
            m.store.event(m.name, "stopped_cleanly", f"{m.intervals} intervals")
        if server is not None:
            await server.stop()
        for s in stores.values():
            s.close()


def main(paths, overrides=None) -> int:
    from .scenario import Scenario

    scs = []
    for p in paths:
        sc = Scenario.from_toml(p, overrides=overrides)
        if sc.kind != "plant_tracking" or sc.service is None:
            raise InputError("service", str(p), "milltwin serve needs a plant_tracking scenario with a [service] table")
        scs.append(sc)
    print(f"serving {', '.join(s.name for s in scs)}: plant {scs[0].service.endpoint}, advisory "
          f"{scs[0].service.publish_endpoint or '(none)'}; SIGTERM or Ctrl-C stops", flush=True)
    asyncio.run(serve(scs))
    print("stopped; state saved", flush=True)
    return 0
