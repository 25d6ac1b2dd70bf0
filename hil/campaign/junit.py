"""junit.xml for CI test reporters (the Ant/Surefire JUnit format; tests validate it against
tests/data/junit.xsd): one testsuite of runs (a testcase "completes" per run, one
per check that applies to it) and one of findings (a testcase per finding and group). A run that
raised is an <error> with its message; a failed check or finding a <failure>; a finding reported,
not checked, that does not hold is <skipped> with the reason, so it is visible but not red."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from hil.campaign.spec import Campaign
from hil.campaign.verdict import CheckResult, GroupFinding


def _suite(parent: ET.Element, name: str) -> ET.Element:
    return ET.SubElement(parent, "testsuite", name=name, tests="0", failures="0", errors="0", skipped="0", time="0")


def _count(suite: ET.Element, key: str, time_s: float = 0.0) -> None:
    suite.set(key, str(int(suite.get(key, "0")) + 1))
    suite.set("time", f"{float(suite.get('time', '0')) + time_s:.3f}")


def write_junit(
    campaign: Campaign, checks: list[CheckResult], findings: list[GroupFinding], rows: dict[str, dict], path: Path
) -> Path:
    root = ET.Element("testsuites", name=f"campaign {campaign.name}")
    runs = _suite(root, f"{campaign.name}.runs")
    scen = {c.case_id: c.scenario for c in campaign.cases}
    for c in checks:
        row = rows.get(c.case_id, {})
        wall = float(row.get("wall_s") or 0.0) if c.name == "completes" else 0.0
        tc = ET.SubElement(
            runs,
            "testcase",
            classname=f"{campaign.name}.{scen.get(c.case_id, '')}",
            name=f"{c.case_id} {c.name}",
            time=f"{wall:.3f}",
        )
        _count(runs, "tests", wall)
        if c.passed:
            continue
        err = row.get("error")
        if c.name == "completes" and err:
            kind = err.split(":", 1)[0]
            e = ET.SubElement(tc, "error", type=kind, message=err)
            e.text = f"{err}\nworker: {row.get('worker')}"
            _count(runs, "errors")
        else:
            f = ET.SubElement(tc, "failure", type="CheckFailed", message=c.message)
            f.text = c.message
            _count(runs, "failures")
    if findings:
        fs = _suite(root, f"{campaign.name}.findings")
        for g in findings:
            plant, seed = g.group
            tc = ET.SubElement(
                fs,
                "testcase",
                classname=f"{campaign.name}.findings.{g.experiment}",
                name=f"{g.claim} [plant={plant} seed={seed}]",
                time="0.000",
            )
            _count(fs, "tests")
            if g.holds:
                continue
            if g.checked:
                f = ET.SubElement(tc, "failure", type="FindingDoesNotHold", message=g.message)
                f.text = g.message
                _count(fs, "failures")
            else:
                ET.SubElement(tc, "skipped", message=f"reported, not checked; does not hold here: {g.message}")
                _count(fs, "skipped")
    for key in ("tests", "failures", "errors"):
        root.set(key, str(sum(int(s.get(key, "0")) for s in root)))
    root.set("time", f"{sum(float(s.get('time', '0')) for s in root):.3f}")
    ET.indent(root)
    path.write_bytes(ET.tostring(root, encoding="utf-8", xml_declaration=True))
    return path
