"""auvtune reproduce: the claim machinery on a fast subset, and the report's structure."""

from __future__ import annotations

import json

import numpy as np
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
    assert set(GROUPS) == {"stress", "analysis", "model", "equations", "velocity", "attitude",
                           "ga"}


def test_bad_group_and_verdict(vehicle):
    with pytest.raises(ConfigError, match="unknown claim group 'wind'"):
        reproduce(vehicle, ("wind",))
    with pytest.raises(ValueError, match="verdict"):
        Claim("X", "s", "t", "p", {"model": "v"}, "maybe", "e")


@pytest.fixture(scope="module")
def analysis_subset(vehicle):
    return reproduce(vehicle, ("analysis", "equations"))


# The claims whose check is a computation that reads back no number the model was built
# from: only these may be a "match". The others hold by construction (C13: the targets are
# the vehicle file's; C20: X_u is the secant of the claimed drag; C21: the reference gain is
# normalised to Table 2; C24: the linear model puts the current in surge only), rest on
# inputs the paper omits (C03-C06, C09, C14, C31) or compare the paper with itself
# (C07, C32, C35-C42).
INDEPENDENT = {"C01", "C02", "C08", "C10", "C11", "C12", "C15", "C16", "C17", "C18", "C19",
               "C22", "C23", "C25", "C26", "C27", "C28", "C29", "C30", "C33", "C34"}


def test_verdicts_say_what_the_evidence_is(subset, analysis_subset):
    """The categories of the claims a reviewer questioned: the drag, the current's rotation
    and the pole placement are no evidence; the disturbance stress, the listed inputs and
    outputs and the GA are not checkable; the margins' phase half is vacuous with an inner
    loop; the pitch wave moment is not negligible; the sum of stresses of different parts
    and the equations checked against each other are the paper's own inconsistencies."""
    claims = subset.claims + analysis_subset.claims
    by_id = {claim.id: claim for claim in claims}
    for number in ("C13", "C20", "C21", "C24"):
        assert by_id[number].verdict == "by construction", number
    for number in ("C03", "C04", "C05", "C06", "C09", "C14"):
        assert by_id[number].verdict == "not checkable", number
    for number in ("C07", "C32", "C35", "C36", "C37", "C38", "C39", "C40", "C41", "C42"):
        assert by_id[number].verdict == "paper inconsistent", number
    # C25: pitch is not negligible (the wave moment is a sizeable part of the actuator's)
    assert by_id["C25"].verdict == "mismatch" and set(by_id["C25"].auvtune) == {"roll", "pitch"}
    # C12: the named channel's margin is not -180 deg; the phase crosses -180 deg in the
    # other torque channel, tau_a -> tau_X, whose margins are negative
    assert by_id["C12"].verdict == "mismatch"
    assert "PM -" in by_id["C12"].auvtune["tau_a -> tau_X"]
    # C16: with an inner loop there is no gain crossover, so no phase margin to be positive:
    # the claim holds only where both margins exist (read literally, no inner loop)
    assert by_id["C16"].verdict == "depends on reading"
    assert "min PM n/a" in by_id["C16"].auvtune["placement"]
    assert "min PM n/a" not in by_id["C16"].auvtune["none"]
    assert all(c.id in INDEPENDENT for c in claims if c.verdict == "match")


def test_printed_equations_have_a_pole_at_the_origin(vehicle):
    """Eq. 38 as printed has no term in v and Eq. 42 none in theta (the restoring moment is
    dropped): each has an eigenvalue 0 whatever the coefficients, where auvtune's models
    (linear damping, restoring moment kept) have none."""
    from auvtune.analysis.equation_claims import printed_heave_pitch, printed_sway_yaw
    from auvtune.model import dorsal_fin, pectoral_fin

    for printed, model in ((printed_sway_yaw, dorsal_fin), (printed_heave_pitch, pectoral_fin)):
        poles = np.linalg.eigvals(printed(vehicle))
        assert np.abs(poles).min() < 1e-12
        assert np.abs(np.linalg.eigvals(model(vehicle).A)).min() > 1e-3


def test_eq29_read_literally_adds_a3(vehicle):
    """At s = 0 Eq. 29 with Eq. 20's symbols is a3 + a0 / b0 (1.501 for the Venkatesan-
    Friedmann set, a0 = b0), Eq. 20 is a0 / b0, so the difference is at least a3."""
    from auvtune.analysis.equation_claims import eq29_literal_error

    c = vehicle.theodorsen
    steady, error = eq29_literal_error(vehicle, 1.0)
    assert steady == pytest.approx(c.a3 + c.a0 / c.b0, rel=1e-12)
    assert error >= c.a3 - 1e-12


def test_state_feedback_sign(vehicle, analysis_subset):
    """Eq. 51's U_c = K x substituted gives A + B K: with the placed gain (u = -K x, so
    A - B K has the targets' real parts) the other sign is unstable."""
    from auvtune.model import caudal_fin, inner_feedback

    fin, feedback = caudal_fin(vehicle), inner_feedback(vehicle, "placement")
    assert np.linalg.eigvals(fin.A - fin.B @ feedback.gain).real.max() < 0
    assert np.linalg.eigvals(fin.A + fin.B @ feedback.gain).real.max() > 0
    claim = next(c for c in analysis_subset.claims if c.id == "C39")
    plus = float(claim.auvtune["A + B K (Eq. 51 substituted)"].split("part ")[1].split()[0])
    assert plus > 0


def test_same_claims_give_the_same_bytes(subset, vehicle, tmp_path):
    """Two runs of the same claims write byte-identical report.json and report.md."""
    first = write_report(subset, tmp_path / "a")
    second = write_report(reproduce(vehicle, ("stress", "model")), tmp_path / "b")
    for name in ("report.json", "report.md"):
        assert (first / name).read_bytes() == (second / name).read_bytes(), name


def test_buckling_claim_uses_the_papers_own_proportions(subset):
    """Windenburg-Trilling (Windenburg and Trilling 1934) for D/t = 2 sigma / p = 243 from the
    paper's 47.62 MPa at 0.392 MPa, L/D = 4 and aluminium (E = 68.9 GPa, nu = 0.33):
    p_cr = 2.42 E (t/D)^2.5 / ((1 - nu^2)^0.75 (L/D - 0.45 (t/D)^0.5)), a depth of about
    5 m for any diameter, far above the claimed 40 m."""
    claim = next(c for c in subset.claims if c.id == "C08")
    e, nu, t_d, l_d = 68.9e9, 0.33, 1 / (2 * 47.62 / 0.392), 4.0
    p_cr = 2.42 * e * t_d**2.5 / ((1 - nu**2) ** 0.75 * (l_d - 0.45 * t_d**0.5))
    depth = p_cr / (1000 * 9.81)
    assert f"collapse at {depth:.2f} m for any diameter" in claim.auvtune["paper's D/t"]
    assert claim.verdict == "mismatch"


@pytest.fixture(scope="module")
def full(vehicle):
    return reproduce(vehicle)


def _analyze_margins(run_cli, inner: str, equation: str) -> tuple[float, dict]:
    """The sample time and margins `auvtune analyze --json` reports for a paper gain set."""
    code, out, _ = run_cli("analyze", "--json", "--inner", inner)
    assert code in (0, None)
    entry = next(e for e in json.loads(out)["paper_loops"] if e["equation"] == equation)
    return entry["dt"], entry["margins"]


@pytest.mark.slow
@pytest.mark.parametrize(("number", "equation", "reading"), [
    ("C29", "Eq. 62", "placement"), ("C29", "Eq. 62", "lqr"), ("C29", "Eq. 62", "none"),
    ("C30", "Eq. 63", "model"), ("C26", "Eq. 60", "placement"), ("C26", "Eq. 60", "none"),
    ("C27", "Eq. 61", "lqr")])
def test_tuned_loop_claims_list_the_sampled_loop_at_each_sample_time(
        full, vehicle, run_cli, number, equation, reading):
    """Each claim about a tuned loop gives the continuous loop and the sampled loop's spectral
    radius at every sample time: at a run's dt the number `auvtune analyze` prints, at the
    others the same computation (auvtune.analysis.stability.paper_loop_margins)."""
    from auvtune.analysis.claim import fmt
    from auvtune.analysis.loop_claims import SAMPLE_TIMES
    from auvtune.analysis.stability import paper_loop_margins
    from auvtune.model import inner_feedback

    inner = "placement" if reading == "model" else reading  # the idealised loop's
    text = next(c for c in full.claims if c.id == number).auvtune[reading]
    assert "continuous loop stable" in text or "continuous loop unstable" in text
    dt, margins = _analyze_margins(run_cli, inner, equation)
    assert (f"dt {dt:g} s: max|z| {margins['spectral_radius']:.6g} "
            f"({'stable' if margins['closed_loop_stable'] else 'unstable'}, GM "
            f"{fmt(margins['gain_margin_db'], 3, 'dB')}, PM "
            f"{fmt(margins['phase_margin_deg'], 3, 'deg')})") in text
    for step in SAMPLE_TIMES:
        margins = next(m for m in paper_loop_margins(vehicle, inner_feedback(vehicle, inner),
                                                     dt=step) if m.equation == equation)
        radius = margins.margins.spectral_radius
        assert f"dt {step:g} s: max|z| {radius:.6g} ({'stable' if radius < 1 else 'unstable'}," \
            in text


@pytest.mark.slow
def test_roll_claim_depends_on_the_sample_time(full):
    """The paper gives no sample time and Eq. 62's answer depends on it: with the pole
    placement the sampled loop is stable at the shortest sample time and unstable at a
    run's 0.05 s."""
    claim = next(c for c in full.claims if c.id == "C29")
    text = claim.auvtune["placement"]
    assert claim.verdict == "depends on reading"
    assert "(unstable," in text.split("dt 0.05 s")[1] and "(stable," in text.split("dt 0.01")[0]


@pytest.mark.slow
def test_full_report_categories(full):
    """Every match is an independent check; the GA claim is not checkable (its settings and
    model are not given); the report runs the paper's idealised loop and counts each
    category."""
    assert all(c.id in INDEPENDENT for c in full.claims if c.verdict == "match")
    by_id = {c.id: c for c in full.claims}
    assert by_id["C31"].verdict == "not checkable"
    data = full.to_dict()
    assert data["loop"] == "idealised"
    assert data["verdicts"] == {v: sum(c.verdict == v for c in full.claims) for v in VERDICTS}


@pytest.mark.slow
def test_reproduce_gives_the_same_bytes_twice(run_cli, tmp_path):
    for name in ("a", "b"):
        code, _, err = run_cli("reproduce", "--out", str(tmp_path / name))
        assert code in (0, None), err
    for name in ("report.json", "report.md"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.slow
def test_shipped_report_equals_a_fresh_run():
    """docs/reproduce is `auvtune reproduce`'s output (numerically: docs/generate.py --check
    compares numbers to their last printed digit)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[1]
    done = subprocess.run([sys.executable, str(root / "docs" / "generate.py"), "--check",
                           "--only", "reproduce"], capture_output=True, text=True, cwd=root,
                          timeout=1200)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]


def test_hull_friction_drag_by_hand():
    """ITTC-57 at Re = 2.57 * 1.2 / 1.19e-6 = 2.592e6: C_F = 0.075 / (6.4136 - 2)^2 = 3.850e-3;
    Hoerner's form factor at D/L = 0.25: 1 + 1.5 * 0.125 + 7 * 0.015625 = 1.2969; wetted area
    0.75 pi 0.3 1.2 = 0.8482 m^2; dynamic pressure 0.5 * 1000 * 2.57^2 = 3302.45 Pa."""
    from auvtune.analysis.model_claims import hull_friction_drag

    expected = 3302.45 * 0.8482 * 3.850e-3 * 1.2969
    assert hull_friction_drag(1.2, 0.3, 2.57, 1000.0) == pytest.approx(expected, rel=1e-3)


def test_drag_optimum_claim(subset):
    """Fig. 4's L/D = 4: a friction estimate puts the optimum near 6-7 at a fixed volume and
    near 3 at a fixed diameter (the classical results for streamlined bodies of revolution,
    Hoerner 1965 Ch. 6), so neither reading gives 4."""
    claim = next(c for c in subset.claims if c.id == "C33")
    volume = float(claim.auvtune["fixed volume"].split("optimum L/D ")[1].split(";")[0])
    diameter = float(claim.auvtune["fixed diameter"].split("optimum L/D ")[1].split(";")[0])
    assert 5.5 <= volume <= 7.0 and 2.5 <= diameter <= 3.5
    assert claim.verdict == "mismatch"
