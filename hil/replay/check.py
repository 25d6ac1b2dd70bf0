"""`snorkel-hil replay --check DIR`: replay every log in a folder of golden logs, one line each."""

from __future__ import annotations

from pathlib import Path

from hil.errors import LogError, SnorkelError
from hil.replay.source import CAN_LOG_SUFFIXES

SUFFIXES = (".mcap", *CAN_LOG_SUFFIXES)


def check_folder(folder: str | Path, scenario: str | None = None, out=print) -> int:
    """0 when every log replays exactly; 1 on any mismatch, unusable log or an empty folder."""
    from hil.replay.engine import replay_one

    d = Path(folder)
    if not d.is_dir():
        raise LogError(f"{d}: not a folder (replay --check wants a folder of logs)")
    logs = sorted(
        p for p in d.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES and not p.name.endswith(".can.mcap")
    )
    if not logs:
        raise LogError(f"{d}: no logs ({', '.join(SUFFIXES)}) in this folder")
    failed = 0
    for p in logs:
        try:
            r = replay_one(p, scenario)
        except SnorkelError as err:
            failed += 1
            out(f"ERROR     {p.name}: {err}")
            continue
        ok = r.verdict in ("exact", "matched")
        word = "OK" if ok else "MISMATCH" if r.mismatches else "NOT EXACT"
        failed += not ok
        line = f"{word:<9} {p.name}: {r.steps} steps, {r.frames_compared} frames, {r.mismatches} mismatches"
        if r.first_divergence is not None:
            fd = r.first_divergence
            line += f"; first at step {fd.step} {fd.message}{' ' + fd.signal if fd.signal else ''}"
        reason = next((n for n in r.notes if n.endswith("not exact")), None)  # a gap first, then a record unfit
        if not ok and (reason or (r.first_divergence is None and r.notes)):
            line += f"; {reason or r.notes[-1]}"
        out(line)
    out(f"{len(logs) - failed}/{len(logs)} logs replay with 0 mismatches")
    return 1 if failed else 0
