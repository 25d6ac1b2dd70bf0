"""Findings over (plant, seed) groups: ratios, fractions and spread from the rows; a group with a
failed run fails its findings; reported-only findings never fail a campaign; junit is valid."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hil import paper
from hil.campaign.junit import write_junit
from hil.campaign.spec import CampaignFile, expand
from hil.campaign.verdict import case_checks, group_findings, summarize_findings

XSD = Path(__file__).parent / "data" / "junit.xsd"


def _campaign(checked=True, seeds=(1, 2)):
    spec = CampaignFile(
        name="v",
        scenarios=paper.EXPERIMENTS,
        controllers=paper.CONTROLLERS,
        seeds=seeds,
        plants=("tank",),
        findings="paper",
        findings_checked=checked,
    )
    return expand(spec)


def _rows(campaign, afsm_scale):
    """afsm's errors = afsm_scale[seed] x 1.0, pi 1.0, sm 2.0, afsm-aw 0.5: known ratios."""
    err = {"pi": 1.0, "sm": 2.0, "afsm-aw": 0.5}
    rows = []
    for c in campaign.cases:
        v = afsm_scale[c.seed] if c.controller == "afsm" else err[c.controller]
        r = {
            "case_id": c.case_id,
            "scenario": c.scenario,
            "controller": c.controller,
            "plant": c.plant,
            "seed": c.seed,
            "transport": c.transport,
            "error": None,
        }
        for dof in ("surge", "heave", "yaw"):
            r[f"{dof}.position_error"] = v
            r[f"{dof}.velocity_error"] = v
            r[f"{dof}.position_error_measured"] = v
        rows.append(r)
    return rows


def test_ratios_fractions_and_spread_over_groups():
    c = _campaign()
    gf = group_findings(c, _rows(c, {1: 0.8, 2: 1.2}))
    s = {(f["experiment"], f["claim"]): f for f in summarize_findings(gf)}
    pos = s[("paper-5.3-square", "afsm heave.position_error strictly smaller than pi and sm")]
    assert pos["groups"] == 2 and pos["holds_fraction"] == 0.5
    assert pos["ratio_mean"] == pytest.approx(1.0) and pos["ratio_p05"] == pytest.approx(0.82)
    assert pos["ratio_p95"] == pytest.approx(1.18)
    aw = s[("paper-5.2-square", "afsm-aw yaw.position_error below pi's")]
    assert aw["holds_fraction"] == 1.0 and aw["ratio_mean"] == pytest.approx(0.5)
    assert len(s) == 9 and sum(not f["checked"] for f in s.values()) == 2  # the two 5.2 "pi wins" lines


def test_group_with_a_failed_run_fails_every_finding_and_names_the_run():
    c = _campaign(seeds=(1,))
    rows = _rows(c, {1: 0.8})
    rows[0]["error"] = "CaseTimeout: too slow"
    gf = group_findings(c, rows)
    assert all(not f.holds and math.isnan(f.ratio) for f in gf)
    assert "paper-5.1-square/pi" in gf[0].message


def test_reported_findings_are_skipped_not_failed_in_a_valid_junit(tmp_path):
    import xmlschema

    c = _campaign(checked=False, seeds=(1,))
    rows = _rows(c, {1: 1.5})  # afsm worst: the checked-type findings do not hold
    gf = group_findings(c, rows)
    by = {r["case_id"]: r for r in rows}
    path = write_junit(c, case_checks(c, by), gf, by, tmp_path / "junit.xml")
    xmlschema.XMLSchema(str(XSD)).validate(str(path))
    root = ET.parse(path).getroot()
    assert not root.findall(".//failure") and len(root.findall(".//testcase")) == 20 + 9
    assert len(root.findall(".//skipped")) == sum(not f.holds for f in gf) > 0


def test_report_has_finding_and_deviation_plots_for_a_sampled_campaign(tmp_path):
    from hil.campaign.report import write_report

    spec = CampaignFile.model_validate(
        {
            "name": "r",
            "scenarios": list(paper.EXPERIMENTS),
            "controllers": list(paper.CONTROLLERS),
            "findings": "paper",
            "sample": {"n": 3, "seed": 1, "range": {"drag_scale": [1.0, 2.0], "net_buoyancy_N": [-5.0, 5.0]}},
        }
    )
    c = expand(spec)
    plants = sorted({x.plant for x in c.cases})
    rows = _rows(c, {None: 0.8})
    for r, case in zip(rows, c.cases):
        r.update({f"dev.{k}": v for k, v in case.deviations})
        r["plant"] = case.plant
    gf = group_findings(c, rows)
    assert {f.group[0] for f in gf} == set(plants)
    summary = {
        "cases": len(c.cases),
        "done": len(rows),
        "resumed": 0,
        "failed": 0,
        "wall_s": 1.0,
        "workers": 1,
        "scheduler": "x",
        "checks": {"passed": 0, "failed": 0},
    }
    md = write_report(c, rows, gf, summarize_findings(gf), summary, tmp_path).read_text()
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == [
        "findings.png",
        "metric-effort.png",
        "metric-position_error.png",
        "metric-saturated_fraction.png",
        "metric-velocity_error.png",
    ]
    assert all((tmp_path / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert all(f"]({p})" in md for p in pngs)
    assert md.count("| r-s1-") == 3  # one line per (profile, seed) group in the ratio table


def test_junit_schema_rejects_malformed_reports():
    """The schema has teeth: a testcase without a name, an unknown outcome, a negative count."""
    import xmlschema

    schema = xmlschema.XMLSchema(str(XSD))
    good = '<testsuites><testsuite name="s" tests="1"><testcase name="a" classname="c"/></testsuite></testsuites>'
    assert schema.is_valid(good)
    for bad in (
        '<testsuites><testsuite name="s" tests="1"><testcase classname="c"/></testsuite></testsuites>',
        '<testsuites><testsuite name="s" tests="1"><testcase name="a" classname="c"><oops/></testcase>'
        "</testsuite></testsuites>",
        '<testsuites><testsuite name="s" tests="-1"/></testsuites>',
        '<testsuites><testsuite name="s" tests="1"><testcase name="a" classname="c"><error/><failure/>'
        "</testcase></testsuite></testsuites>",
    ):
        assert not schema.is_valid(bad), bad
