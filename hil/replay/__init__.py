"""Replay (issue 12): the vehicle software re-run on a recorded log's inputs, every frame it sends
compared with the recorded one (docs/replay.md).  source.py reads logs, settings.py builds the
recorded (or what-if) software, engine.py drives the vehicle's own loop and compares, output.py
writes the --out MCAP, check.py replays a folder of golden logs."""
