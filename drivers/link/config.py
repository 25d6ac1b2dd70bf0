"""Zenoh configuration for the three link roles: vehicle, station and viewer.

Topology (docs/link.md): every session is a Zenoh *peer*.  The vehicle listens on
one explicit loopback (or given) endpoint; the station and any viewer only
*connect*, normally to the tether emulator's listen endpoint, which forwards to
the vehicle.  Nothing else can join them: multicast scouting and gossip are off,
every endpoint is explicit, and the vehicle id is part of every key.

Presence within 1 s is obtained from Zenoh's own transport lease, shortened
from the default 10 s to ``lease_ms`` (500 ms) with a keep-alive every
``lease_ms / keep_alive`` (125 ms); a link that goes silent (tether cut) is closed
after the lease and every liveliness token behind it is undeclared then.  No
application heartbeat is needed for presence.

Security (optional, ``LinkSecurity``): TLS on the endpoints, user/password
authentication, and on the vehicle an access-control list whose default is deny:
only the station's user may query ``snorkel/<id>/cmd`` and ``snorkel/<id>/config``;
a viewer may subscribe to telemetry and nothing else.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import zenoh

from drivers.errors import ConfigError, LinkError
from drivers.link import addresses, keys

Role = Literal["vehicle", "station", "viewer"]
ROLES: tuple[Role, ...] = ("vehicle", "station", "viewer")

#: Transport lease (ms): a silent link is closed, and its liveliness tokens dropped, after this.
DEFAULT_LEASE_MS = 500
#: Keep-alives sent per lease period.
DEFAULT_KEEP_ALIVE = 4
#: Largest Zenoh message accepted (bytes).  The biggest bench message is the
#: VehicleSnapshot (config TOML + latest telemetry), a few kB; 256 KiB leaves room.
DEFAULT_MAX_MESSAGE_BYTES = 256 * 1024
#: Samples of a recovered kind (keys.KeyKind.recovered) each publisher keeps for subscribers that
#: missed them. During a cut the station's commands cannot reach the vehicle, so the events to
#: recover are the vehicle's own (failsafe, node states, mode changes): a few a second at most, and
#: 1024 cover minutes of cut. (The cache fills within a minute of 20 Hz commands: a bounded memory
#: cost, ~0.3 MiB, that the soak's RSS judge sees only during its warm-up.)
RECOVERY_CACHE_SAMPLES = 1024
#: Period (s) of the sequence-number heartbeat by which a subscriber notices samples it missed.
RECOVERY_HEARTBEAT_S = 0.5
#: Reconnection retry period for connecting roles (ms): a restored tether is rejoined this fast.
RETRY_INIT_MS = 100
RETRY_MAX_MS = 500
#: How long a connecting role waits for the other end's handshake before it tries again (ms).
#: Zenoh's 10 s default made a station that started before the vehicle, over a UDP tether, wait
#: 10 s to join (its first handshake went to a port nobody listened on yet, and UDP says nothing);
#: 3 s still fits a handshake's two round trips over a tether with a second of latency.
OPEN_TIMEOUT_MS = 3000

_ENDPOINT_PROTOCOLS = ("tcp", "udp", "tls", "quic")


@dataclass(frozen=True)
class LinkSecurity:
    """TLS files and the usrpwd identity of one session.

    ``ca_cert`` verifies the vehicle's certificate (connecting roles); ``cert`` and
    ``key`` are the vehicle's listening certificate and key; ``dictionary_file``
    holds ``user:password`` lines that the vehicle accepts.  ``user`` names the
    subject in the vehicle's ACL.
    """

    user: str
    password: str
    ca_cert: Path | None = None
    cert: Path | None = None
    key: Path | None = None
    dictionary_file: Path | None = None
    station_user: str = "station"
    viewer_users: tuple[str, ...] = ("viewer",)
    world_users: tuple[str, ...] = ("world",)
    acl: bool = True


@dataclass(frozen=True)
class LinkConfig:
    """What one process needs to open its Zenoh session (frozen, built once at the edge)."""

    role: Role
    vehicle_id: str
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    lease_ms: int = DEFAULT_LEASE_MS
    keep_alive: int = DEFAULT_KEEP_ALIVE
    max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES
    security: LinkSecurity | None = None
    extra: dict[str, Any] = field(default_factory=dict)  # dotted key -> JSON value, applied last
    #: listen on a wildcard or non-loopback address, and let ``extra`` turn scouting or gossip
    #: on (``--allow-lan``; README "Network exposure").  Off: everything stays on this machine.
    allow_lan: bool = False

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ConfigError(f"link role: expected one of {ROLES}, but got {self.role!r}")
        keys.check_vehicle_id(self.vehicle_id)
        for ep in self.listen:
            check_endpoint(ep, listen=True, allow_lan=self.allow_lan)
        for ep in self.connect:
            check_endpoint(ep)
        if not self.listen and not self.connect:
            raise ConfigError("link: expected at least one listen or connect endpoint, but got none")
        if not 100 <= self.lease_ms <= 60_000:
            raise ConfigError(f"link lease_ms: expected 100..60000, but got {self.lease_ms}")
        if not 2 <= self.keep_alive <= 20:
            raise ConfigError(f"link keep_alive: expected 2..20, but got {self.keep_alive}")
        if not 4096 <= self.max_message_bytes <= 64 * 1024 * 1024:
            raise ConfigError(f"link max_message_bytes: expected 4096..67108864, but got {self.max_message_bytes}")
        if self.security is not None:

            def tls(eps: tuple[str, ...]) -> bool:
                return any(ep.startswith(("tls/", "quic/")) for ep in eps)

            if tls(self.listen) and (self.security.cert is None or self.security.key is None):
                raise ConfigError("link security: a TLS listener needs cert and key")
            if tls(self.connect) and self.security.ca_cert is None:
                raise ConfigError("link security: a TLS connection needs ca_cert")


def check_endpoint(endpoint: str, *, listen: bool = False, allow_lan: bool = False) -> None:
    """Accept ``proto/host:port`` with an explicit host (never a wildcard address to connect to);
    a *listen* endpoint must be loopback unless ``allow_lan`` (drivers/link/addresses.py)."""
    proto, sep, addr = endpoint.partition("/")
    host, colon, port = addr.rpartition(":")
    if not sep or proto not in _ENDPOINT_PROTOCOLS or not colon or not port.split("#")[0].isdigit():
        raise ConfigError(
            f"link endpoint: expected '<{'|'.join(_ENDPOINT_PROTOCOLS)}>/<host>:<port>', but got {endpoint!r}"
        )
    if listen:
        addresses.check_listen_host(host, f"link listen endpoint {endpoint!r}", allow_lan)
    elif addresses.is_wildcard(host):
        raise ConfigError(f"link endpoint: expected an explicit address, but got wildcard {endpoint!r}")


def build_config(lc: LinkConfig) -> zenoh.Config:
    """The zenoh.Config for ``lc`` (see the module docstring for the choices)."""
    conf = zenoh.Config()
    ins = _inserter(conf)
    ins("mode", "peer")
    ins("listen/endpoints", list(lc.listen))
    ins("connect/endpoints", list(lc.connect))
    if lc.connect:
        ins("connect/timeout_ms", -1)  # keep retrying: the tether may be cut at start
        ins("connect/exit_on_failure", False)
        ins(
            "connect/retry",
            {"period_init_ms": RETRY_INIT_MS, "period_max_ms": RETRY_MAX_MS, "period_increase_factor": 2},
        )
        ins("transport/unicast/open_timeout", OPEN_TIMEOUT_MS)
    ins("scouting/multicast/enabled", False)
    ins("scouting/gossip/enabled", False)
    ins("transport/shared_memory/enabled", False)  # sessions may live on different machines
    ins("transport/link/tx/lease", lc.lease_ms)
    ins("transport/link/tx/keep_alive", lc.keep_alive)
    ins("transport/link/rx/max_message_size", lc.max_message_bytes)
    ins("adminspace/enabled", False)
    sec = lc.security
    if sec is not None:
        tls: dict[str, Any] = {}
        if sec.ca_cert is not None:
            tls["root_ca_certificate"] = str(sec.ca_cert)
        if sec.cert is not None and sec.key is not None:
            tls["listen_certificate"] = str(sec.cert)
            tls["listen_private_key"] = str(sec.key)
        for k, v in tls.items():
            ins(f"transport/link/tls/{k}", v)
        usrpwd: dict[str, Any] = {"user": sec.user, "password": sec.password}
        if sec.dictionary_file is not None:
            usrpwd["dictionary_file"] = str(sec.dictionary_file)
        ins("transport/auth/usrpwd", usrpwd)
        if lc.role == "vehicle" and sec.acl:
            ins("access_control", vehicle_acl(lc.vehicle_id, sec.station_user, sec.viewer_users, sec.world_users))
    for k, v in lc.extra.items():
        ins(k.replace(".", "/"), v)
    if not lc.allow_lan:
        check_stays_local(conf, lc)
    return conf


def check_stays_local(conf: zenoh.Config, lc: LinkConfig) -> None:
    """Read back the *final* config (after ``extra``, whatever key path it used) and refuse it if
    multicast scouting or gossip is on, or any listen endpoint is a wildcard or not loopback."""

    def get(key: str) -> Any:
        try:
            return json.loads(conf.get_json(key))
        except zenoh.ZError as err:
            raise ConfigError(f"zenoh config key {key!r}: cannot read it back: {err}") from err

    for key in ("scouting/multicast/enabled", "scouting/gossip/enabled"):
        if get(key) is not False:
            raise ConfigError(
                f"link config ({lc.role}): {key.replace('/', '.')} must stay false without --allow-lan "
                f"(it would announce the session beyond this machine), but LinkConfig.extra made it {get(key)!r}"
            )
    for key in ("listen/endpoints", "connect/endpoints"):
        eps = get(key)
        if isinstance(eps, dict):  # zenoh also takes {router: [...], peer: [...]} per mode
            eps = [e for v in eps.values() for e in (v or [])]
        for ep in eps or []:
            check_endpoint(str(ep), listen=key.startswith("listen"), allow_lan=False)


def vehicle_acl(
    vehicle_id: str, station_user: str, viewer_users: tuple[str, ...], world_users: tuple[str, ...] = ("world",)
) -> dict[str, Any]:
    """The vehicle's access-control list: default deny, station full, viewer read-only telemetry,
    world (the bench's fault relay) only ``snorkel/<id>/world/fault``.

    Rules are from the vehicle's point of view: *ingress* is what a remote sends
    to it, *egress* what it sends to the remote.  A viewer still receives the
    vehicle's queryable declarations (egress), so its command query is routed
    and then dropped on ingress: the viewer's request times out and the
    vehicle's handler never sees it.
    """
    root = keys.root(vehicle_id)
    # a recovered kind's cache, heartbeat and publisher token live under <key>/@adv/...: a verbatim
    # chunk ("@adv") that "**" does not match, so they are named here (drivers/link/telemetry.py)
    recovery = {k.name: f"{keys.key(vehicle_id, k.name)}/@adv/**" for k in keys.KINDS if k.recovered}
    viewer_recovery = [recovery[k.name] for k in keys.KINDS if k.recovered and k.viewer_readable]
    telemetry = [keys.key(vehicle_id, k.name) for k in keys.KINDS if k.viewer_readable] + viewer_recovery
    everything = [f"{root}/**", *recovery.values()]
    fault = [keys.key(vehicle_id, "world/fault")]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {
                "id": "station-in",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": [
                    "put",
                    "delete",
                    "query",
                    "declare_subscriber",
                    "declare_queryable",
                    "liveliness_token",
                    "declare_liveliness_subscriber",
                    "liveliness_query",
                ],
                "key_exprs": everything,
            },
            {
                "id": "station-out",
                "permission": "allow",
                "flows": ["egress"],
                "messages": [
                    "put",
                    "delete",
                    "reply",
                    "declare_subscriber",
                    "declare_queryable",
                    "liveliness_token",
                    "declare_liveliness_subscriber",
                    "liveliness_query",
                ],
                "key_exprs": everything,
            },
            {
                "id": "viewer-in",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
                "key_exprs": everything,
            },
            {
                # a viewer may fetch the events it missed from the vehicle's cache (read-only data)
                "id": "viewer-in-history",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": ["query"],
                "key_exprs": viewer_recovery,
            },
            {
                "id": "viewer-out-telemetry",
                "permission": "allow",
                "flows": ["egress"],
                "messages": ["put", "delete"],
                "key_exprs": telemetry,
            },
            {
                "id": "viewer-out-decl",
                "permission": "allow",
                "flows": ["egress"],
                "messages": ["declare_subscriber", "declare_queryable", "liveliness_token", "reply"],
                "key_exprs": everything,
            },
            {
                # the world answers the vehicle's fault query: it declares the queryable and replies
                "id": "world-in",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": ["declare_queryable", "reply"],
                "key_exprs": fault,
            },
            {
                "id": "world-out",
                "permission": "allow",
                "flows": ["egress"],
                "messages": ["query"],
                "key_exprs": fault,
            },
        ],
        "subjects": [
            {"id": "station", "usernames": [station_user]},
            {"id": "viewers", "usernames": list(viewer_users)},
            {"id": "world", "usernames": list(world_users)},
        ],
        "policies": [
            {"rules": ["station-in", "station-out"], "subjects": ["station"]},
            {
                "rules": ["viewer-in", "viewer-in-history", "viewer-out-telemetry", "viewer-out-decl"],
                "subjects": ["viewers"],
            },
            {"rules": ["world-in", "world-out"], "subjects": ["world"]},
        ],
    }


def open_session(lc: LinkConfig) -> zenoh.Session:
    """Open the Zenoh session for ``lc``; Zenoh's errors come back as LinkError."""
    conf = build_config(lc)
    try:
        return zenoh.open(conf)
    except zenoh.ZError as err:
        where = ", ".join((*lc.listen, *lc.connect))
        raise LinkError(f"cannot open the {lc.role} Zenoh session on {where}: {err}") from err


def _inserter(conf: zenoh.Config):  # noqa: ANN202 - tiny local helper
    def ins(key: str, value: Any) -> None:
        try:
            conf.insert_json5(key, json.dumps(value))
        except zenoh.ZError as err:
            raise ConfigError(f"zenoh config key {key!r}: cannot set {value!r}: {err}") from err

    return ins
