"""A historian export played through a local OPC UA server: the plant side for testing a site's
``[service]`` settings against its own data, for the service's tests and for its load benchmark.

:func:`plant_server` starts an asyncua server with one Double variable per tag (node ids
``ns=2;s=<prefix>.<signal>``); :func:`play` writes rows onto it, each value with the row's time as its
source timestamp (the time the service bins by) and, for a bad value, a bad status code.
"""
from __future__ import annotations

import math


async def plant_server(endpoint: str, signals, prefix: str = "Plant", *, certificate=None, private_key=None,
                       security: str = "None", validator=None, users=None, initial=None, extra=()):
    """(server, {signal: node}, node id of each signal) for ``signals`` under object ``prefix``.

    ``security``: "None", "Sign" or "SignAndEncrypt" (Basic256Sha256; then the certificate and key are
    needed); ``validator``: an asyncua certificate validator (e.g. trusting one client certificate);
    ``users``: {name: password} (then anonymous sessions are refused); ``initial``: (time, {signal: value}),
    the values the server holds when a client first subscribes (else 0 at the server's start); ``extra``:
    names of further writable Double variables (a speed setpoint)."""
    from asyncua import Server, ua

    um = None
    if users:
        from asyncua.crypto.permission_rules import User, UserRole

        class _U:
            def get_user(self, iserver, username=None, password=None, certificate=None):
                if username in users and users[username] == password:
                    return User(role=UserRole.User, name=username)
                return None

        um = _U()
    server = Server(user_manager=um) if um is not None else Server()
    await server.init()
    server.set_endpoint(endpoint)
    server.set_server_name("plant (milltwin replay)")
    if security != "None":
        await server.load_certificate(str(certificate))
        await server.load_private_key(str(private_key))
        server.set_security_policy([{"Sign": ua.SecurityPolicyType.Basic256Sha256_Sign,
                                     "SignAndEncrypt": ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt}[security]])
    else:
        server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
    if validator is not None:
        server.set_certificate_validator(validator)
    if users:
        server.set_identity_tokens([ua.UserNameIdentityToken])
    idx = await server.register_namespace("urn:milltwin:plant")
    obj = await server.nodes.objects.add_object(ua.NodeId(prefix, idx), prefix)
    nodes, ids = {}, {}
    for s in (*signals, *extra):
        nid = ua.NodeId(f"{prefix}.{s}", idx)
        nodes[s] = await obj.add_variable(nid, s, ua.Variant(0.0, ua.VariantType.Double))
        await nodes[s].set_writable()
        ids[s] = nid.to_string()
    if initial is not None:
        t, vals = initial
        for s, v in vals.items():
            await write_sample(nodes[s], t, v)
    await server.start()
    return server, nodes, ids


async def write_sample(node, t, value, good: bool = True):
    """One sample: ``value`` at source time ``t`` (an aware datetime); NaN or a bad sample with a bad status."""
    from asyncua import ua

    v = float(value) if value is not None else math.nan
    status = ua.StatusCode(ua.StatusCodes.Good if good else ua.StatusCodes.BadSensorFailure)
    await node.write_value(ua.DataValue(ua.Variant(v, ua.VariantType.Double), StatusCode=status, SourceTimestamp=t))


async def play(nodes, times, columns, bad=None, pace_s: float = 0.0):
    """Write each row (``times[i]``, ``columns[signal][i]``) onto the plant's nodes; ``bad[signal][i]`` True
    sends that sample with a bad status; ``pace_s`` sleeps between rows."""
    import asyncio

    for i, t in enumerate(times):
        for s in columns:
            node = nodes[s]
            good = not (bad is not None and s in bad and bad[s][i])
            await write_sample(node, t, columns[s][i], good)
        if pace_s:
            await asyncio.sleep(pace_s)
        elif i % 50 == 0:
            await asyncio.sleep(0)
