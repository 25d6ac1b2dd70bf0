"""What a campaign's rows say: per-case checks, and the paper's findings (hil.paper.findings)
evaluated in every (plant, seed) group. Pure: rows in, verdicts out."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil import paper
from hil.campaign.spec import Campaign, Case


@dataclass(frozen=True)
class CheckResult:
    case_id: str
    name: str  # "completes" or the check's name
    passed: bool
    message: str  # why it failed ("" when passed)


def case_checks(campaign: Campaign, rows_by_id: dict[str, dict], not_run: str = "not run") -> list[CheckResult]:
    """One "completes" result per case, then one per check that applies to it; `not_run`: the
    message of a case with no row."""
    out = []
    for case in campaign.cases:
        row = rows_by_id.get(case.case_id)
        if row is None:
            out.append(CheckResult(case.case_id, "completes", False, not_run))
            continue
        err = row.get("error")
        out.append(CheckResult(case.case_id, "completes", not err, err or ""))
        for chk in campaign.checks_for(case):
            if err:
                out.append(CheckResult(case.case_id, chk.name, False, f"run failed: {err}"))
                continue
            v = row.get(chk.metric)
            ok = (
                v is not None
                and math.isfinite(v)
                and (chk.max is None or v <= chk.max)
                and (chk.min is None or v >= chk.min)
            )
            out.append(
                CheckResult(case.case_id, chk.name, ok, "" if ok else f"{chk.metric} = {v!r}, expected {chk.name}")
            )
    return out


def group_key(case_or_row) -> tuple[str, str]:
    plant, seed = (
        (case_or_row.plant, case_or_row.seed)
        if isinstance(case_or_row, Case)
        else (case_or_row["plant"], case_or_row["seed"])
    )
    return plant, ("scenario" if seed is None else str(seed))


@dataclass(frozen=True)
class GroupFinding:
    group: tuple[str, str]
    experiment: str
    claim: str
    checked: bool
    holds: bool
    ratio: float  # nan if the group could not be evaluated
    message: str


def group_findings(campaign: Campaign, rows: list[dict]) -> list[GroupFinding]:
    """The paper's findings in each (plant, seed) group; a group with a failed or missing run
    cannot be evaluated and fails every finding, saying which run."""
    if campaign.spec.findings != "paper":
        return []
    groups: dict[tuple[str, str], list[dict]] = {}
    for case in campaign.cases:
        groups.setdefault(group_key(case), [])
    for r in rows:
        if group_key(r) in groups:
            groups[group_key(r)].append(r)
    template = _template_findings()
    out = []
    for g, grows in groups.items():
        missing = [
            f"{e}/{c}"
            for e in paper.EXPERIMENTS
            for c in paper.CONTROLLERS
            if not any(r["scenario"] == e and r["controller"] == c and not r.get("error") for r in grows)
        ]
        if missing:
            for f in template:
                out.append(
                    GroupFinding(
                        g,
                        f["experiment"],
                        f["claim"],
                        _checked(campaign, f),
                        False,
                        math.nan,
                        f"no result for {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}",
                    )
                )
            continue
        for f in paper.findings(paper.experiments_from_rows(grows)):
            msg = "" if f["holds"] else f"ratio {f['ratio']:.4f}: {f['values']}"
            out.append(
                GroupFinding(
                    g, f["experiment"], f["claim"], _checked(campaign, f), bool(f["holds"]), float(f["ratio"]), msg
                )
            )
    return out


def _checked(campaign: Campaign, f: dict) -> bool:
    return campaign.spec.findings_checked and not f.get("reported_only")


def _template_findings() -> list[dict]:
    """The list of findings (experiment, claim, reported_only) without running anything."""
    fake = {
        "dofs": {
            d: {"position_error": 1.0, "velocity_error": 1.0, "position_error_measured": 1.0}
            for d in ("surge", "heave", "yaw")
        }
    }
    return paper.findings([{"id": e, "controllers": {c: fake for c in paper.CONTROLLERS}} for e in paper.EXPERIMENTS])


def summarize_findings(gf: list[GroupFinding]) -> list[dict]:
    """[{experiment, claim, checked, groups, holds_fraction, ratio_mean, ratio_p05, ratio_p95}]."""
    order: list[tuple[str, str]] = []
    for f in gf:
        if (f.experiment, f.claim) not in order:
            order.append((f.experiment, f.claim))
    out = []
    for exp, claim in order:
        fs = [f for f in gf if (f.experiment, f.claim) == (exp, claim)]
        r = np.array([f.ratio for f in fs if math.isfinite(f.ratio)])
        out.append(
            {
                "experiment": exp,
                "claim": claim,
                "checked": fs[0].checked,
                "groups": len(fs),
                "holds_fraction": sum(f.holds for f in fs) / len(fs),
                "ratio_mean": float(r.mean()) if r.size else None,
                "ratio_p05": float(np.percentile(r, 5)) if r.size else None,
                "ratio_p95": float(np.percentile(r, 95)) if r.size else None,
            }
        )
    return out
