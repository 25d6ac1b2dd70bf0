"""Damaged-log campaign: every log reader on a real log cut and flipped many ways (issue 14).

    snorkel-hil crash logs LOG.mcap [--random N] [--flips N] [--seed S] [--timeout-s T] [--json]
    python -m hil.damaged_logs LOG.mcap ...   (the same campaign, same options)

From one intact log it makes damaged copies:

- **boundaries**: truncated at every record boundary of the file (each record's first byte);
- **random**: truncated at ``--random`` random offsets;
- **flips**: ``--flips`` copies with 1..8 random bytes flipped inside chunk records;

and runs every log reader on each, in this process, through the real command line
(``drivers.cli.main``): ``log info``, ``log check``, ``log recover``, ``log merge`` (with the intact
log), ``log export-can``, ``log metrics``, ``review --no-spawn`` and ``replay``.  Each must end
with exit 0 (a correct partial result) or 1 (a clear error, or replay's mismatch report), with no
traceback and no "internal error" on stderr, within ``--timeout-s`` (a hang).
The report counts the variants, the runs and the outcomes per reader; exit 0 only if none
failed.  ``tests/test_damaged_logs.py`` runs a short campaign; docs/reliability.md the long one.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import signal
import struct
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

MAGIC_LEN = 8
RECORD_HEAD = struct.Struct("<BQ")
CHUNK_OPCODE = 0x06


def record_boundaries(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of every record of an MCAP file, walking from the leading magic."""
    out, pos = [], MAGIC_LEN
    while pos + RECORD_HEAD.size <= len(data):
        op, n = RECORD_HEAD.unpack_from(data, pos)
        out.append((pos, op, n))
        nxt = pos + RECORD_HEAD.size + n
        if nxt > len(data) or op == 0x02:  # past the end, or the footer (then the trailing magic)
            break
        pos = nxt
    return out


def variants(data: bytes, n_random: int, n_flips: int, seed: int) -> Iterator[tuple[str, bytes]]:
    """(name, damaged bytes) of every variant of the campaign, deterministic for a seed."""
    rng = random.Random(seed)
    recs = record_boundaries(data)
    for off, op, _ in recs:
        yield f"cut@{off}(op{op:#04x})", data[:off]
    for _ in range(n_random):
        off = rng.randrange(1, len(data))
        yield f"cut@{off}(random)", data[:off]
    chunks = [(o + RECORD_HEAD.size, n) for o, op, n in recs if op == CHUNK_OPCODE and n > 0]
    for i in range(n_flips):
        buf = bytearray(data)
        where = []
        for _ in range(rng.randint(1, 8)):
            start, n = rng.choice(chunks) if chunks else (0, len(data))
            p = start + rng.randrange(n)
            buf[p] ^= 1 << rng.randrange(8)
            where.append(p)
        yield f"flip#{i}@{','.join(map(str, sorted(where)))}", bytes(buf)


READERS = ("info", "check", "recover", "merge", "export-can", "metrics", "review", "replay")


def reader_argv(reader: str, log: Path, intact: Path, out: Path) -> list[str]:
    return {
        "info": ["log", "info", str(log)],
        "check": ["log", "check", str(log)],
        "recover": ["log", "recover", str(log), "-o", str(out / "recovered.mcap")],
        "merge": ["log", "merge", str(log), str(intact), "-o", str(out / "merged.mcap")],
        "export-can": ["log", "export-can", str(log), str(out / "frames.asc")],
        "metrics": ["log", "metrics", str(log), "--json"],
        "review": ["review", str(log), "--no-spawn", "--rrd", str(out / "review.rrd")],
        "replay": ["replay", str(log)],
    }[reader]


class Hang(Exception):
    pass


@dataclass
class Outcome:
    reader: str
    variant: str
    rc: int | None
    verdict: str  # ok (exit 0) | error (exit 1, clear message) | FAIL: ...
    seconds: float


@dataclass
class Report:
    log: str
    size_bytes: int
    records: int
    variants: dict[str, int] = field(default_factory=dict)
    runs: int = 0
    per_reader: dict[str, dict[str, int]] = field(default_factory=dict)
    failures: list[dict] = field(default_factory=list)
    slowest_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failures

    def to_json(self) -> dict:
        return {
            "log": self.log,
            "size_bytes": self.size_bytes,
            "records": self.records,
            "variants": self.variants,
            "runs": self.runs,
            "per_reader": self.per_reader,
            "failures": self.failures[:50],
            "failure_count": len(self.failures),
            "slowest_s": round(self.slowest_s, 3),
            "ok": self.ok,
        }


def run_reader(reader: str, log: Path, intact: Path, out: Path, timeout_s: float) -> Outcome:
    """One reader on one file through ``drivers.cli.main``; stdout/stderr captured; SIGALRM for hangs."""
    from drivers.cli import main

    err, sink = io.StringIO(), io.StringIO()

    def alarm(*_a: object) -> None:
        raise Hang

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    t0 = time.perf_counter()
    rc: int | None = None
    verdict = ""
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(sink):
            rc = main(reader_argv(reader, log, intact, out))
    except Hang:
        verdict = f"FAIL: no answer within {timeout_s:g} s (hang)"
    except BaseException as exc:  # noqa: BLE001 - the campaign reports whatever escaped the command's edge
        verdict = f"FAIL: {type(exc).__name__} escaped the command: {exc}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    text = err.getvalue()
    if not verdict:
        if "Traceback" in text or "internal error" in text:
            verdict = "FAIL: " + (text.strip().splitlines() or ["?"])[-1][:300]
        elif rc == 0:
            verdict = "ok"
        elif rc == 1 and (text.strip() or sink.getvalue().strip()):
            verdict = "error"  # a clear message (or `log check`'s damage report, its documented exit 1)
        else:
            verdict = f"FAIL: exit {rc} with stderr {text.strip()[:200]!r}"
    if verdict == "ok" and reader == "recover":  # a correct partial result: the recovered file checks clean
        again = run_reader("check", out / "recovered.mcap", intact, out, timeout_s)
        if again.rc != 0:
            verdict = f"FAIL: the recovered file does not pass `log check` ({again.verdict}, exit {again.rc})"
    return Outcome(reader, "", rc, verdict, time.perf_counter() - t0)


def campaign(
    log: Path,
    n_random: int = 50,
    n_flips: int = 50,
    seed: int = 1,
    timeout_s: float = 30.0,
    readers: tuple[str, ...] = READERS,
    every_boundary: int = 1,
) -> Report:
    """Run the campaign on ``log`` (see the module docstring); ``every_boundary``: keep each k-th
    boundary cut only (1: all of them)."""
    data = Path(log).read_bytes()
    rep = Report(str(log), len(data), len(record_boundaries(data)))
    counts: dict[str, Counter[str]] = {r: Counter() for r in readers}
    kinds: Counter[str] = Counter()
    with tempfile.TemporaryDirectory(prefix="damaged-logs-") as tmp:
        tmpd = Path(tmp)
        intact = tmpd / "intact.mcap"
        intact.write_bytes(data)
        bi = 0
        for name, blob in variants(data, n_random, n_flips, seed):
            kind = name.split("@")[0].split("#")[0]
            if kind == "cut" and "(random)" not in name:
                bi += 1
                if (bi - 1) % every_boundary:
                    continue
            kinds[
                "boundary" if kind == "cut" and "(random)" not in name else ("random" if kind == "cut" else "flip")
            ] += 1
            f = tmpd / "damaged.mcap"
            f.write_bytes(blob)
            for reader in readers:
                out = tmpd / "out"
                out.mkdir(exist_ok=True)
                o = run_reader(reader, f, intact, out, timeout_s)
                rep.runs += 1
                rep.slowest_s = max(rep.slowest_s, o.seconds)
                counts[reader][o.verdict if not o.verdict.startswith("FAIL") else "FAIL"] += 1
                if o.verdict.startswith("FAIL"):
                    rep.failures.append({"reader": reader, "variant": name, "verdict": o.verdict})
                for p in out.iterdir():
                    p.unlink()
    rep.variants = dict(kinds)
    rep.per_reader = {r: dict(c) for r, c in counts.items()}
    return rep


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hil.damaged_logs", description=__doc__.splitlines()[0])
    p.add_argument("log", type=Path, help="an intact MCAP run log (e.g. from `snorkel-hil bench --headless`)")
    p.add_argument("--random", type=int, default=200, help="random truncation offsets (default 200)")
    p.add_argument("--flips", type=int, default=200, help="copies with random byte flips in chunks (default 200)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--timeout-s", type=float, default=60.0, help="a reader slower than this on one file: a hang")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    for name, v in (("--random", a.random), ("--flips", a.flips), ("--seed", a.seed)):
        if v < 0:
            p.error(f"{name}: expected an integer >= 0, but got {v}")
    if not (a.timeout_s > 0 and a.timeout_s < 1e6):
        p.error(f"--timeout-s: expected a number in (0, 1e6), but got {a.timeout_s}")
    if not a.log.is_file():
        print(f"{a.log}: no such file", file=sys.stderr)
        return 1
    os.environ.setdefault("SNORKEL_NETNS", "1")  # readers open no bus: never re-exec
    rep = campaign(a.log, a.random, a.flips, a.seed, a.timeout_s)
    print_report(rep, a.json)
    return 0 if rep.ok else 1


def print_report(rep: Report, as_json: bool) -> None:
    """The campaign's report on stdout (also `snorkel-hil crash logs`, hil/commands/crash.py)."""
    if as_json:
        print(json.dumps(rep.to_json(), indent=2))
        return
    print(
        f"{rep.log}: {rep.size_bytes} bytes, {rep.records} records; variants {rep.variants}; "
        f"{rep.runs} reader runs, slowest {rep.slowest_s:.2f} s"
    )
    for r, c in rep.per_reader.items():
        print(f"  {r:<11} {c}")
    for f in rep.failures[:20]:
        print(f"  FAIL {f['reader']} on {f['variant']}: {f['verdict']}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
