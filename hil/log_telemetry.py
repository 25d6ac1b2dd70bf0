"""What a bus run's log holds of the vehicle's telemetry (`snorkel-hil log info`).

The vehicle's telemetry is best effort (a tether cut, a starved recorder: Zenoh drops a sample
rather than stall the vehicle), so a log may hold fewer samples than were sent. The vehicle counts
what it published per kind into ``run_end``'s ``telemetry_published`` (hil/run_log.py); this module
sets that beside the log's own message counts. Light on purpose: `log info` imports it, and it
needs no configs, no numpy and no link.
"""

from __future__ import annotations

import json
from typing import Any

from hil.errors import LogError


def telemetry_received(inf: Any) -> dict[str, tuple[int, int]] | None:
    """{kind: (messages in the log, samples the vehicle published)} for each telemetry kind of a bus
    run's log (``inf``: drivers.logread.info), from ``run_end``'s ``telemetry_published``; None
    for a log without it (in-process runs, older logs)."""
    raw = inf.metadata.get("run_end", {}).get("telemetry_published")
    if raw is None:
        return None
    try:
        published = {str(k): int(v) for k, v in json.loads(raw).items()}
    except (ValueError, TypeError, AttributeError) as err:
        raise LogError(
            f"{inf.path}: run_end telemetry_published is not a JSON object of counts: {raw!r} ({err})"
        ) from err
    in_log = {c.topic.rsplit("/", 1)[-1]: c.message_count for c in inf.channels}
    return {k: (in_log.get(k, 0), n) for k, n in sorted(published.items())}


def summary_line(telemetry: dict[str, tuple[int, int]]) -> str:
    """What of the vehicle's published telemetry the log holds, per kind."""
    short = {k: (a, b) for k, (a, b) in telemetry.items() if a < b}
    if not short:
        return f"every sample the vehicle published is in the log ({sum(b for _, b in telemetry.values())})"
    missing = ", ".join(f"{k} {b - a} of {b}" for k, (a, b) in short.items())
    return (
        f"MISSING {missing} (published by the vehicle, never reached the recorder: telemetry is best "
        "effort, so a tether cut or a recorder short of CPU loses samples rather than stall the vehicle)"
    )
