"""Snapshot tests of the station's main screen from deterministic fake data (no live link)."""
from __future__ import annotations

import pytest

from station.app import StationApp
from station.fake_vehicle import demo_model

SIZE = (160, 48)


@pytest.mark.parametrize("state", ["disarmed", "armed", "link-lost"])
def test_main_screen(snap_compare, state: str) -> None:
    app = StationApp("demo", model=demo_model(state))

    async def settle(pilot) -> None:
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=SIZE, run_before=settle)
