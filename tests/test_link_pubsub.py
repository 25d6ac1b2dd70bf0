"""Telemetry through the tether: no loss when clean, latency as configured, UDP loss."""

import dataclasses
import tempfile
import time
from pathlib import Path

import pytest
from link_rig import LinkRig, wait_for

from drivers import proto
from drivers.link.impairment import Impairment
from drivers.link.presence import PresenceWatcher, declare_presence
from drivers.link.security import ensure_bench_secrets
from drivers.link.telemetry import TelemetryPublisher, TelemetrySubscriber

pytestmark = pytest.mark.timeout(60)


def _publish(rig, n, rate_hz, got):
    sub = TelemetrySubscriber(rig.open("station"), rig.vehicle_id, "control", got.append)
    pub = TelemetryPublisher(rig.vehicle, rig.vehicle_id)
    # wait until the route exists (the station's subscriber reached the vehicle)
    assert wait_for(lambda: (pub.put("control", proto.Control(step=0)), bool(got))[1], 5.0, 0.05)
    got.clear()
    t0 = time.monotonic()
    for i in range(1, n + 1):
        pub.put(
            "control",
            proto.Control(step=i, stamp_ns=time.monotonic_ns(), dofs=[proto.DofControl(dof="surge", controller="pi")]),
        )
        time.sleep(max(0.0, t0 + i / rate_hz - time.monotonic()))
    return sub, pub


def test_control_at_50_hz_arrives_complete_and_in_order():
    got = []
    with LinkRig() as rig:
        _publish(rig, 150, 50.0, got)
        assert wait_for(lambda: len([m for m in got if m.step]) >= 150, 2.0)
    assert [m.step for m in got if m.step] == list(range(1, 151))


def test_added_latency_is_within_tolerance():
    lat = []
    with LinkRig(impairment=Impairment(latency_ms=100.0)) as rig:
        sub = TelemetrySubscriber(
            rig.open("station"),
            rig.vehicle_id,
            "control",
            lambda m: lat.append((time.monotonic_ns() - m.stamp_ns) / 1e6),
        )
        pub = TelemetryPublisher(rig.vehicle, rig.vehicle_id)
        assert wait_for(
            lambda: (pub.put("control", proto.Control(stamp_ns=time.monotonic_ns())), bool(lat))[1], 5.0, 0.05
        )
        time.sleep(0.3)
        lat.clear()
        for _ in range(50):
            pub.put("control", proto.Control(stamp_ns=time.monotonic_ns()))
            time.sleep(0.02)
        assert wait_for(lambda: len(lat) >= 50, 3.0)
        sub.close()
    lat.sort()
    assert 95.0 <= lat[len(lat) // 2] <= 130.0, lat
    assert lat[-1] <= 160.0, lat


def test_udp_with_loss_keeps_most_samples_and_presence():
    got = []
    # Zenoh's UDP link is best effort, declarations included: the loss is switched on once the
    # sessions have met (docs/link.md, "UDP").
    with LinkRig(proto="udp", impairment=Impairment(latency_ms=100.0)) as rig:
        token = declare_presence(rig.vehicle, rig.vehicle_id, "vehicle")  # keep it: dropped = undeclared
        station = rig.open("station")
        watcher = PresenceWatcher(station, rig.vehicle_id, "vehicle")
        assert watcher.wait(True, 5.0)
        sub = TelemetrySubscriber(station, rig.vehicle_id, "control", got.append)
        pub = TelemetryPublisher(rig.vehicle, rig.vehicle_id)
        assert wait_for(lambda: (pub.put("control", proto.Control(step=0)), bool(got))[1], 5.0, 0.05)
        rig.tether.set_impairment(Impairment(latency_ms=100.0, loss=0.05))
        got.clear()
        for i in range(1, 201):
            pub.put("control", proto.Control(step=i))
            time.sleep(0.02)
        time.sleep(0.3)
        assert watcher.present, "5 % datagram loss must not drop the link"
        assert rig.tether.stats.datagrams_dropped > 0
        watcher.close()
        token.undeclare()
        sub.close()
    steps = [m.step for m in got if m.step]
    assert steps == sorted(steps)
    assert 0.80 * 200 <= len(steps) <= 200


def _events_across_a_cut(rig, *sessions, cut_s=2.5, rate_hz=20.0):
    """Publish numbered events: 5 before the sessions subscribe, 10, then ``cut_s`` of them with
    the tether cut (past the 0.5 s lease: the link closes), then 10 after; return (published,
    what each session got)."""
    pub = TelemetryPublisher(rig.vehicle, rig.vehicle_id)
    published = 0

    def burst(n):
        nonlocal published
        for _ in range(n):
            published += 1
            pub.put("events", proto.Event(text=str(published)))
            time.sleep(1.0 / rate_hz)

    got: list[list[int]] = [[] for _ in sessions]
    burst(5)
    for session, into in zip(sessions, got, strict=True):
        TelemetrySubscriber(session, rig.vehicle_id, "events", lambda m, into=into: into.append(int(m.text)))
    assert wait_for(lambda: all(len(g) >= 5 for g in got), 5.0), f"late-joiner history: got {got}"
    burst(10)
    rig.tether.cut()
    burst(int(cut_s * rate_hz))
    rig.tether.restore()
    burst(10)
    wait_for(lambda: all(len(g) >= published for g in got), 5.0)
    time.sleep(0.5)  # a duplicate would come now
    return published, got


def test_events_published_during_a_cut_past_the_lease_arrive_once_each_in_order_after_it():
    with LinkRig() as rig:
        published, (got,) = _events_across_a_cut(rig, rig.open("station"))
    assert got == list(range(1, published + 1))


def test_events_are_recovered_through_tls_and_the_vehicle_acl_by_station_and_viewer():
    with tempfile.TemporaryDirectory() as d:
        secrets = ensure_bench_secrets(Path(d) / "secrets")
        station, viewer = (
            dataclasses.replace(secrets.for_role(role), dictionary_file=None) for role in ("station", "viewer")
        )
        with LinkRig(proto="tls", vehicle_security=secrets.for_role("vehicle")) as rig:
            published, got = _events_across_a_cut(
                rig, rig.open("station", security=station), rig.open("viewer", security=viewer)
            )
    assert got == [list(range(1, published + 1))] * 2
