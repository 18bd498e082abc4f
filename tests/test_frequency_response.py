"""`python -m jaxosc.frequency_response` in-process, and the time-domain check of the CxA
stability labels."""

import json

import numpy as np
import pytest
from helpers import run_command

from jaxosc import case_params
from jaxosc.averaging._check import check_by_simulation, segment_samples
from jaxosc.averaging._response import frequency_response_branches
from jaxosc.frequency_response import main


def test_cli_json_contract(tmp_path, capsys):
    code, out, _ = run_command(
        main,
        [
            "--case",
            "A",
            "--no-friction",
            "--omega-min",
            "0.9",
            "--omega-max",
            "1.3",
            "--json",
            "--out",
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 0
    payload = json.loads(out)
    assert payload["case"] == "A" and payload["friction"] is False
    assert payload["branches"]
    for br in payload["branches"]:
        n = len(br["omega"])
        assert n > 3 and len(br["a1"]) == len(br["a2"]) == len(br["stable"]) == n
        assert min(br["omega"]) >= 0.9 - 1e-12 and max(br["omega"]) <= 1.3 + 1e-12
    types = {sp["type"] for sp in payload["special_points"]}
    assert types <= {"fold", "branch_point", "hopf"} and {"branch_point", "hopf"} <= types
    for sp in payload["special_points"]:
        assert set(sp) >= {"type", "omega", "a1", "a2"}
    # the tongue edge of the trivial state (a branch point at zero amplitude)
    edge = [sp for sp in payload["special_points"] if sp["type"] == "branch_point"]
    assert edge[0]["a1"] == 0.0 and 0.95 < edge[0]["omega"] < 0.97
    for name in payload["files"]:
        assert (tmp_path / name.split("/")[-1]).exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--case", "C"], "case"),
        (["--omega-min", "1.5", "--omega-max", "1.0"], "omega-min"),
        (["--omega-max", "nan"], "omega-max"),
        (["--zoom", "1.1"], "zoom"),
        (["--max-step", "-1"], "max-step"),
        (["--ic", "1,2,3"], "--ic"),
        (["--ic", "0.5,0,0.1,0"], "ic-omega"),
        (["--set", "zeta9=1"], "zeta9"),
        (["--friction-average", "cubic"], "friction-average"),
    ],
)
def test_cli_bad_input(argv, words, capsys, tmp_path):
    code, out, err = run_command(main, [*argv, "--out", str(tmp_path), "--no-plot"], capsys)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in err


def test_cli_compare_rk_and_friction(tmp_path, capsys):
    code, out, _ = run_command(
        main,
        [
            "--case",
            "A",
            "--omega-min",
            "1.0",
            "--omega-max",
            "1.2",
            "--compare-rk",
            "--compare-friction",
            "--zoom",
            "1.05,1.15",
            "--points",
            "3",
            "--transient",
            "4",
            "--periods",
            "3",
            "--steps-per-period",
            "40",
            "--check",
            "--check-samples",
            "1",
            "--check-transient",
            "20",
            "--json",
            "--out",
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 0
    payload = json.loads(out)
    for key in ("up", "down"):
        rk = payload["rk"][key]
        assert len(rk["omega"]) == len(rk["amplitude_u1"]) == len(rk["amplitude_u2"]) == 3
    assert payload["rk"]["down"]["omega"][0] == pytest.approx(1.2)
    # both sweeps start on the stable CxA state at their first frequency (stable at 1.0 and
    # 1.2 with friction): the first recorded amplitude is near it
    assert payload["rk_start"]["up"]["from"] == "cxa"
    assert payload["rk"]["up"]["amplitude_u1"][0] > 0.1
    assert payload["other"]["friction"] is False
    rows = payload["simulation_check"]
    assert rows and all(
        set(r) >= {"omega", "stable_cxa", "motion", "stays_on_branch", "agree"} for r in rows
    )
    assert (tmp_path / "frequency_response_A_rk.png").exists()
    leftovers = tmp_path / ".checkpoints"
    assert not leftovers.exists() or not any(leftovers.iterdir())


def test_cli_start_from_time_domain_state(tmp_path, capsys):
    # With friction a continuation can start from a simulated state (CxA amplitudes of the
    # state at tau = 0 after the transient, Eq. ca1).
    code, out, _ = run_command(
        main,
        [
            "--case",
            "A",
            "--omega-min",
            "1.1",
            "--omega-max",
            "1.25",
            "--ic",
            "0.55,0.22,1.1,-1.1",
            "--ic-omega",
            "1.15",
            "--transient",
            "150",
            "--json",
            "--no-plot",
            "--out",
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 0
    payload = json.loads(out)
    first = payload["branches"][0]
    k = int(np.argmin(np.abs(np.asarray(first["omega"]) - 1.15)))
    # the large periodic branch of case A at omega = 1.15 (paper Fig. 121)
    assert first["a1"][k] == pytest.approx(0.75, abs=0.05) and first["stable"][k]


@pytest.fixture(scope="module")
def case_a_check():
    params = case_params("A", friction=False)
    resp = frequency_response_branches(params, 0.95, 1.3, seed_omegas=())
    return params, resp, check_by_simulation(params, resp, transient=250, periods=30)


def test_samples_cover_every_segment(case_a_check):
    _, resp, chk = case_a_check
    br = resp.branches[0]
    idx = segment_samples(br)
    labels = [bool(br.stable[k]) for k in idx]
    runs = 1 + int(np.sum(br.stable[1:] != br.stable[:-1]))
    assert len(idx) >= runs - 1 and True in labels and False in labels
    assert len(chk.omega) == sum(len(segment_samples(b)) for b in resp.branches)


def test_weak_cxa_instability_is_not_seen_in_the_full_equations(case_a_check):
    # Case A without friction: between the two Hopf points of the averaged slow flow
    # (omega ~ 1.07-1.22) the averaged branch is unstable (Re lambda ~ +0.01 per tau), yet the
    # full equations started on it stay on a stable period-1 orbit (docs/cxa.md).
    _, resp, chk = case_a_check
    hopf = sorted(sp.lam for sp in resp.branches[0].special_points if sp.kind == "hopf")
    assert len(hopf) == 2
    inside = (chk.branch == 0) & (chk.omega > hopf[0]) & (chk.omega < hopf[1])
    inside &= chk.amplitude_cxa[:, 0] > 0.5
    assert inside.any()
    assert not np.any(chk.stable_cxa[inside]) and np.all(chk.growth[inside] > 0)
    assert np.all(chk.stays[inside]) and not np.any(chk.agree[inside])
    # elsewhere on the upper branch the labels agree: stable and the simulation stays
    outside = (chk.branch == 0) & chk.stable_cxa
    assert outside.any() and np.all(chk.agree[outside])
    # the unstable lower branch is left (towards rest): agreement
    lower = (chk.branch == 0) & ~chk.stable_cxa & (chk.amplitude_cxa[:, 0] < 0.5)
    assert np.all(chk.agree[lower])


def test_a_second_response_compiles_nothing(caplog):
    """The compiled steps of a response (multistart Newton, continuation chunk, projection,
    Jacobians, Moore's system) have fixed shapes and static arguments: another ω range with
    the same parameters reuses every one of them."""
    import jax

    params = case_params("A", friction=False)
    first = frequency_response_branches(params, 0.95, 1.3, seed_omegas=(1.1,))
    assert first.branches
    caplog.clear()
    with jax.log_compiles(True), caplog.at_level("WARNING"):
        again = frequency_response_branches(params, 0.97, 1.25, seed_omegas=(1.12,))
    compiled = [r.getMessage() for r in caplog.records if "XLA compilation" in r.getMessage()]
    assert again.branches
    assert compiled == []
