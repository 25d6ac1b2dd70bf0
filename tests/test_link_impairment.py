"""The tether's pure impairment model (drivers/link/impairment.py): no sockets, no loop."""

from __future__ import annotations

import pytest

from drivers.errors import ConfigError
from drivers.link.impairment import Impairment, ImpairmentModel, check_schedule, parse_schedule


def test_delay_stays_within_latency_plus_minus_jitter_and_never_negative():
    m = ImpairmentModel(Impairment(latency_ms=20.0, jitter_ms=5.0), seed=3)
    delays = [m.delay_s() for _ in range(2000)]
    assert 0.015 - 1e-12 <= min(delays) < 0.016 and 0.024 < max(delays) <= 0.025 + 1e-12
    assert sum(delays) / len(delays) == pytest.approx(0.020, abs=0.0005)
    wide = ImpairmentModel(Impairment(latency_ms=1.0, jitter_ms=10.0), seed=3)
    assert min(wide.delay_s() for _ in range(500)) == 0.0


def test_same_seed_gives_the_same_decisions():
    imp = Impairment(latency_ms=5.0, jitter_ms=4.0, loss=0.3)
    a, b = ImpairmentModel(imp, seed=7), ImpairmentModel(imp, seed=7)
    assert [(a.delay_s(), a.lost()) for _ in range(100)] == [(b.delay_s(), b.lost()) for _ in range(100)]


def test_tcp_chunks_keep_order_and_stall_by_stall_ms_when_lost():
    m = ImpairmentModel(Impairment(latency_ms=10.0, jitter_ms=9.0, loss=0.2, stall_ms=100.0), seed=1)
    last, stalls = 0.0, 0
    for k in range(1000):
        now = k * 0.001
        release, stalled = m.chunk_release_s(now, last, 100)
        assert release >= last and release >= now + 0.001 - 1e-12  # latency - jitter >= 1 ms
        if stalled:
            stalls += 1
            assert release >= now + 0.1
        last = release
    assert 150 < stalls < 250  # loss 0.2 of 1000 chunks


def test_bandwidth_cap_serialises_a_direction():
    m = ImpairmentModel(Impairment(bandwidth_kbit_s=8.0))  # 1000 bytes/s
    assert m.tx_time_s(500) == pytest.approx(0.5)
    first = m.datagram_release_s(0.0, 0.0, 500)
    second = m.datagram_release_s(0.0, first, 500)
    assert (first, second) == pytest.approx((0.5, 1.0))
    assert ImpairmentModel(Impairment()).tx_time_s(10**6) == 0.0


def test_udp_loss_rate_matches_the_setting_and_resets_are_off_by_default():
    m = ImpairmentModel(Impairment(loss=0.1), seed=2)
    assert sum(m.lost() for _ in range(5000)) == pytest.approx(500, abs=80)
    assert ImpairmentModel(Impairment(loss=0.0)).lost() is False
    assert ImpairmentModel(Impairment()).next_reset_in_s() is None
    r = ImpairmentModel(Impairment(reset_rate_hz=10.0), seed=4)
    waits = [r.next_reset_in_s() for _ in range(2000)]
    assert sum(waits) / len(waits) == pytest.approx(0.1, rel=0.1)  # Poisson: mean 1/rate


def test_bad_settings_and_schedules_are_config_errors_that_name_them():
    with pytest.raises(ConfigError, match="loss: expected 0..1, but got 1.5"):
        Impairment(loss=1.5)
    with pytest.raises(ConfigError, match="key in"):
        Impairment().with_assignments(["latency=5"])
    with pytest.raises(ConfigError, match="latency_ms: expected a number"):
        Impairment().with_assignments(["latency_ms=fast"])
    assert Impairment(bandwidth_kbit_s=5.0).with_assignments(["bandwidth_kbit_s=none"]).bandwidth_kbit_s is None
    with pytest.raises(ConfigError, match="'explode'"):
        check_schedule([(1.0, "explode")])
    with pytest.raises(ConfigError, match="--schedule: expected T_S"):
        parse_schedule("5:cut,x:restore")
    assert check_schedule(parse_schedule("8:restore, 5:cut reset")) == [(5.0, "cut reset"), (8.0, "restore")]
