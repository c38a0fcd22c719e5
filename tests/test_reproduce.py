"""auvtune reproduce: the claim machinery on a fast subset, and the report's structure."""

from __future__ import annotations

import json

import pytest

from auvtune.analysis.reproduce import GROUPS, VERDICTS, Claim, reproduce, write_report
from auvtune.errors import ConfigError


@pytest.fixture(scope="module")
def subset(vehicle):
    return reproduce(vehicle, ("stress", "model"))


def test_every_claim_has_a_verdict_and_an_explanation(subset):
    assert len(subset.claims) >= 10
    ids = [claim.id for claim in subset.claims]
    assert len(ids) == len(set(ids))
    for claim in subset.claims:
        assert claim.verdict in VERDICTS
        assert claim.explanation.strip() and claim.paper.strip() and claim.auvtune


def test_claims_follow_the_model(subset):
    """Spot checks against independent numbers: Eq. 57 (1000 * 9.81 * 40 = 0.392 MPa) and
    deep-water dispersion w = sqrt(2 pi g / 77 m) = 0.8947 rad/s for Table 3's wave."""
    by_id = {claim.id: claim for claim in subset.claims}
    assert by_id["C01"].verdict == "match" and "0.3924 MPa" in by_id["C01"].auvtune["model"]
    assert by_id["C22"].verdict == "mismatch" and "0.8947" in by_id["C22"].auvtune["model"]
    assert by_id["C08"].verdict == "mismatch"  # buckling governs at 40 m
    assert set(by_id["C21"].auvtune) == {"placement", "lqr", "none"}


def test_report_files(subset, tmp_path):
    folder = write_report(subset, tmp_path / "rep")
    data = json.loads((folder / "report.json").read_text())
    assert data["claim_count"] == len(subset.claims)
    assert sum(data["verdicts"].values()) == len(subset.claims)
    text = (folder / "report.md").read_text()
    assert all(f"| {claim.id} |" in text for claim in subset.claims)
    assert all(f"**{claim.id}** ({claim.verdict})" in text for claim in subset.claims)


def test_cli_refuses_an_existing_folder_before_running(run_cli, tmp_path):
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "notes.txt").write_text("mine", encoding="utf-8")
    code, _, err = run_cli("reproduce", "--out", str(tmp_path / "rep"))
    assert code == 1 and "already exists" in err
    assert [p.name for p in (tmp_path / "rep").iterdir()] == ["notes.txt"]
    assert set(GROUPS) == {"stress", "analysis", "model", "velocity", "attitude", "ga"}


def test_bad_group_and_verdict(vehicle):
    with pytest.raises(ConfigError, match="unknown claim group 'wind'"):
        reproduce(vehicle, ("wind",))
    with pytest.raises(ValueError, match="verdict"):
        Claim("X", "s", "t", "p", {"model": "v"}, "maybe", "e")
