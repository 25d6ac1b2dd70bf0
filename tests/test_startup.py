"""drivers/startup.py: a process loads with the cyclic collector paused, then freezes what it loaded."""

from __future__ import annotations

import gc

import pytest

from drivers import cli
from drivers.startup import loading


@pytest.fixture(autouse=True)
def _collector_back_on():
    was = gc.isenabled()
    yield
    gc.enable() if was else gc.disable()


def test_loading_pauses_the_collector_inside_and_runs_it_again_after() -> None:
    gc.enable()
    with loading():
        assert not gc.isenabled()
    assert gc.isenabled()


def test_loading_freezes_the_objects_alive_at_its_end_out_of_the_collectors_view() -> None:
    gc.enable()
    before = gc.get_freeze_count()
    with loading():
        kept = [[i] for i in range(1000)]  # a thousand tracked containers, as imports make
    assert gc.get_freeze_count() >= before + len(kept)


def test_loading_that_raises_still_runs_the_collector_again() -> None:
    gc.enable()
    with pytest.raises(ImportError):
        with loading():
            raise ImportError("no module named nowhere")
    assert gc.isenabled()


def test_an_inner_loading_leaves_the_collector_paused_for_the_outer_one() -> None:
    gc.enable()
    with loading():
        with loading():
            pass
        assert not gc.isenabled()
    assert gc.isenabled()


def test_loading_in_a_process_that_paused_its_collector_leaves_it_paused_and_freezes_nothing() -> None:
    gc.disable()
    before = gc.get_freeze_count()
    with loading():
        _ = [[i] for i in range(100)]
    assert not gc.isenabled()
    assert gc.get_freeze_count() == before


def test_the_cli_imports_its_command_with_the_collector_paused(monkeypatch) -> None:
    gc.enable()
    seen = []
    real = cli._load

    def load(ep):
        seen.append(gc.isenabled())
        return real(ep)

    monkeypatch.setattr(cli, "_load", load)
    assert cli.main(["candump", "--help"]) == cli.EXIT_OK
    assert seen == [False]
    assert gc.isenabled()
