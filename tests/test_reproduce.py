"""``jamrheo reproduce``: presets (package data, briefs, cost), refusals, claims and verdicts on data with known
exponents, static packings and their cache, the paper's figures, and a tiny real reproduction that resumes."""

import csv
import itertools
import json
import math
import socket
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest

from jamrheo.analysis.analyze import PAPER_TABLE_I
from jamrheo.campaign import load_campaign
from jamrheo.reproduce import (
    ReproduceError,
    campaign_toml,
    estimate_cost,
    load_preset,
    plan_reproduction,
    preset_names,
    reproduce,
)
from jamrheo.reproduce import claims as claims_module
from jamrheo.reproduce.claims import AGREES, DISAGREES, UNDETERMINED, ClaimInputs, compare, evaluate_claims, nonzero
from jamrheo.reproduce.figures import paper_figures
from jamrheo.reproduce.presets import PAPER_PHI_J
from jamrheo.reproduce.static_pressure import StaticPacking, fit_static_exponent, measure_static_pressure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
OBSERVABLES = ("shear_stress", "pressure_zz", "temperature")
#: a reproduction that runs in seconds: N = 50, two densities per branch, two rates, short strains
TINY_PRESET = {
    "name": "tiny", "models": ["linear", "hertz"], "phi": [0.60, 0.62, 0.67, 0.70], "rates": [2e-2, 5e-2],
    "n": 50, "strain": 0.3, "transient": 0.1, "checkpoint_seconds": 30,
    "reproduce": {"purpose": "a test", "static_seeds": [1, 2], "static_phi": [0.68, 0.70],
                  "analysis": {"bootstrap": 3}},
}


def jamrheo(*arguments, cwd=None):
    return subprocess.run([sys.executable, "-m", "jamrheo", *arguments], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


# --- presets ---------------------------------------------------------------------------------------------------------

def test_presets_ship_inside_the_package():
    folder = resources.files("jamrheo.reproduce") / "presets"
    assert {entry.name for entry in folder.iterdir() if entry.name.endswith(".toml")} >= {
        "demo.toml", "quick.toml", "paper.toml"}
    assert preset_names() == ["demo", "ot2d", "overdamped-3d", "overdamped-3d-hertz", "paper", "quick"]
    for name in preset_names():
        preset = load_preset(name)
        assert preset.source == f"package: {name}.toml"
        assert preset.options.purpose and len(preset.options.static_seeds) >= 2


def _branches(phis, phi_j=PAPER_PHI_J, window=math.inf):
    below = [phi for phi in phis if 0 < phi_j - phi <= window]
    above = [phi for phi in phis if 0 < phi - phi_j <= window]
    return below, above


def test_presets_meet_their_briefs():
    demo, quick, paper = (load_preset(name) for name in ("demo", "quick", "paper"))
    for preset in (demo, quick, paper):
        assert list(preset.campaign.models) == ["linear", "hertz"]
        assert preset.campaign.target_error is not None and preset.campaign.max_strain is not None
    # demo: the collapse can run (>= 2 densities with >= 2 rates on each branch, none within 0.005 of phi_J),
    # in about ten minutes on 2 cores by the cost model
    below, above = _branches(demo.campaign.phi)
    assert len(below) >= 2 and len(above) >= 2 and len(demo.campaign.rate_values()) >= 2
    assert min(abs(phi - PAPER_PHI_J) for phi in demo.campaign.phi) >= 0.005
    assert estimate_cost(demo.campaign).wall_hours(2)[1] <= 10 / 60
    # quick: phi ~0.58-0.70, >= 4 densities per branch within |Phi| <= 0.03, gamma 1e-2 .. <= 1e-4, 6-10 core-hours
    below, above = _branches(quick.campaign.phi, window=0.03)
    assert len(below) >= 4 and len(above) >= 4
    assert min(quick.campaign.phi) <= 0.58 and max(quick.campaign.phi) >= 0.70
    rates = quick.campaign.rate_values()
    assert max(rates) == pytest.approx(1e-2) and min(rates) <= 1e-4
    low, high = estimate_cost(quick.campaign).core_hours
    assert 6.0 <= low and high <= 10.0
    # paper: phi 0.5-0.7, gamma down to 1e-5, several seeds, N = 1000
    assert min(paper.campaign.phi) <= 0.5 and max(paper.campaign.phi) >= 0.7
    assert min(paper.campaign.rate_values()) <= 1e-5 and len(paper.campaign.seeds) >= 2 and paper.campaign.n == 1000


def test_print_campaign_is_a_campaign_file_that_sweep_accepts(tmp_path):
    result = jamrheo("reproduce", "--preset", "quick", "--print-campaign", "--models", "hertz")
    assert result.returncode == 0, result.stderr
    path = tmp_path / "my.toml"
    path.write_text(result.stdout)
    campaign = load_campaign(path)
    expected = load_preset("quick").campaign.model_copy(update={"models": ["hertz"]})
    assert campaign.config == expected
    assert "# quick:" in result.stdout  # the preset's comments travel with it
    assert campaign_toml(load_preset("demo")).startswith("# jamrheo reproduce preset 'demo'")


def test_cost_per_particle_step_grows_with_n_as_measured():
    """A particle-step of N = 8000 is charged SIZE_COST_FACTOR[8000] times one of N = 1000 (README "Speed")."""
    from jamrheo.config import RunConfig
    from jamrheo.reproduce.presets import POINT_OVERHEAD_SECONDS, SIZE_COST_FACTOR, point_seconds, size_cost_factor

    assert size_cost_factor(500) == size_cost_factor(1000) == 1.0
    assert size_cost_factor(8000) == SIZE_COST_FACTOR[8000] and size_cost_factor(10**6) == SIZE_COST_FACTOR[64000]
    sizes = [1000, 2000, 4000, 8000, 16000, 64000]
    assert all(size_cost_factor(a) < size_cost_factor(b) for a, b in itertools.pairwise(sizes))
    small, large = (RunConfig(n=n, phi=0.64, rate=1e-2, strain=0.1, transient=0.0) for n in (1000, 8000))
    per_particle_step = [(point_seconds(config)[0] - POINT_OVERHEAD_SECONDS) / config.n for config in (small, large)]
    assert per_particle_step[1] / per_particle_step[0] == pytest.approx(SIZE_COST_FACTOR[8000])


def test_list_shows_every_preset_with_grid_cost_and_purpose():
    result = jamrheo("reproduce", "--list")
    assert result.returncode == 0, result.stderr
    for name in preset_names():
        preset = load_preset(name)
        assert f"{name}: {preset.options.purpose}" in result.stdout
    assert result.stdout.count("core-hours on this machine") == len(preset_names())
    for word in ("models", "phi", "rates", "seeds", "N = 500", "strain", "max strain"):
        assert word in result.stdout
    overlap_presets = [name for name in preset_names() if load_preset(name).campaign.dt_rule == "overlap"]
    assert "paper" in overlap_presets
    assert result.stdout.count("time step  dt_rule overlap") == len(overlap_presets)


@pytest.mark.parametrize(
    "arguments,named",
    [
        (["--preset", "nope"],
         "--preset: unknown preset 'nope'; allowed: demo, ot2d, overdamped-3d, overdamped-3d-hertz, paper, quick"),
        (["--preset", "demo", "--models", "linear,lj"], "--models: unknown model 'lj'; allowed: linear, hertz"),
        (["--preset", "demo", "--workers", "0"], "--workers: must be >= 1"),
        (["--preset", "demo", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers: give either"),
        ([], "--preset: required"),
    ],
)
def test_bad_input_is_refused_with_one_line_and_nothing_written(tmp_path, arguments, named):
    out = tmp_path / "out"
    result = jamrheo("reproduce", *arguments, "--out", str(out), cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith("jamrheo: error: ") and len(result.stderr.strip().splitlines()) == 1
    assert named in result.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_2d_inertial_preset_file_is_refused_before_anything_is_written(tmp_path):
    """Hatano's claims (and static packings) are for 3D spheres; 2D claims exist only for overdamped disks."""
    preset = tmp_path / "inputs" / "disks.toml"
    preset.parent.mkdir()
    preset.write_text('name = "disks"\nmodels = ["linear"]\ndim = 2\nphi = [0.80, 0.88]\nrates = [1e-2]\nn = 100\n')
    out = tmp_path / "out"
    result = jamrheo("reproduce", "--preset", str(preset), "--out", str(out), cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith("jamrheo: error: ") and len(result.stderr.strip().splitlines()) == 1
    assert 'dim = 2 needs dynamics = "overdamped"' in result.stderr
    assert not out.exists() and sorted(path.name for path in tmp_path.iterdir()) == ["inputs"]


def test_an_unreachable_scheduler_is_refused_before_anything_is_written(tmp_path):
    # a port bound and not listening, held for the whole test: connections to it are refused, and no parallel
    # test can start a scheduler there meanwhile
    with socket.socket() as bound:
        bound.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{bound.getsockname()[1]}"
        with pytest.raises(ReproduceError, match=f"^--scheduler: cannot reach {address} within 2 s"):
            plan_reproduction("demo", tmp_path / "out", scheduler=address, scheduler_timeout=2.0)
    assert list(tmp_path.iterdir()) == []


def test_an_out_holding_another_campaign_or_other_files_is_refused_untouched(tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "campaign.toml").write_text('models = ["linear"]\nphi = [0.6, 0.7]\nrates = [1e-3]\n')
    stranger = tmp_path / "stranger"
    stranger.mkdir()
    (stranger / "notes.txt").write_text("mine")
    before = {path: path.read_text() for path in tmp_path.rglob("*") if path.is_file()}
    for out, named in ((other, "holds another campaign (it differs in"), (stranger, "is not empty")):
        result = jamrheo("reproduce", "--preset", "demo", "--out", str(out))
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
        assert result.stderr.startswith("jamrheo: error: --out: ") and named in result.stderr
    assert {path: path.read_text() for path in tmp_path.rglob("*") if path.is_file()} == before


# --- claims ----------------------------------------------------------------------------------------------------------

def test_verdict_rule():
    # within 2 sigma (stat, sys and paper combined): agrees; beyond: disagrees
    assert compare("x", 1.3, 0.05, 0.05, 1.2, 0.1, 0.3).verdict == AGREES
    assert compare("x", 1.6, 0.05, 0.05, 1.2, 0.1, 0.3).verdict == DISAGREES
    # not computed, no error, an error too large to tell, a degenerate (zero) error: undetermined
    for value, stat, systematic in ((math.nan, 0.1, 0.1), (1.2, math.nan, 0.0), (1.2, 0.2, 0.3), (1.9, 1e-9, 0.0)):
        assert compare("x", value, stat, systematic, 1.2, 0.1, 0.3).verdict == UNDETERMINED
    # a missing systematic error counts as 0 and says so
    check = compare("x", 1.25, 0.05, math.nan, 1.2, 0.1, 0.3)
    assert check.verdict == AGREES and "sys not estimated" in check.reason and "n/a" in check.ours
    # a difference the paper finds nonzero: significant with its sign agrees, the opposite sign disagrees,
    # consistent with 0 but far from the paper's difference disagrees, too wide to tell is undetermined
    assert nonzero("d", 0.6, 0.1, 0.0, 0.6, 0.14, 0.3).verdict == AGREES
    assert nonzero("d", -0.6, 0.1, 0.0, 0.6, 0.14, 0.3).verdict == DISAGREES
    assert nonzero("d", 0.02, 0.05, 0.0, 0.6, 0.14, 0.3).verdict == DISAGREES
    assert nonzero("d", 0.3, 0.25, 0.0, 0.6, 0.14, 0.3).verdict == UNDETERMINED


def _scaling(x, above, observable, y):
    """Master curves with the paper's qualitative content: Bagnold x^2 below phi_J, a yield value above (S, P_zz)
    or T ∝ gamma above (T), x^y at large x on both branches."""
    if not above:
        return x**2 * (1.0 + x) ** (y - 2.0)
    if observable == "temperature":
        return x * (1.0 + x) ** (y - 1.0)
    return (1.0 + x) ** y


PHIS = (0.50, 0.60, 0.62, 0.635, 0.641, 0.651, 0.66, 0.67, 0.69)
RATES = np.logspace(-5, -2, 7)


def write_paper_like_table(path, relative_error=0.02, seed=0, shift=0.0):
    """A results table of both models whose exponents are Table I's (``shift`` added to every a)."""
    rng = np.random.default_rng(seed)
    rows = {}
    for (model, observable), (a, _, b, _) in PAPER_TABLE_I.items():
        a += shift
        for phi in PHIS:
            distance = abs(PAPER_PHI_J - phi)
            for rate in RATES:
                exact = distance**a * _scaling(rate / distance**b, phi > PAPER_PHI_J, observable, a / b)
                row = rows.setdefault((model, phi, rate), {"model": model, "phi": phi, "rate": rate})
                row[observable] = exact * (1.0 + relative_error * rng.standard_normal())
                row[f"{observable}_err"] = exact * relative_error
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(next(iter(rows.values()))))
        writer.writeheader()
        writer.writerows(rows.values())
    return path


def paper_like_payload(shift=0.0, error=0.03, systematic=0.02, relation_offset=0.0):
    """An analysis payload with Table I's exponents (plus ``shift``) and the given errors; the Olsson-Teitel fit's
    beta is b - a of the collapse of S, and their difference (``beta_difference``) is ``relation_offset``."""
    rows = []
    for (model, observable), (a, a_err, b, b_err) in PAPER_TABLE_I.items():
        a += shift
        rows.append({"observable": observable, "model": model, "a": a, "a_err": error, "a_sys": systematic,
                     "b": b, "b_err": error, "b_sys": systematic, "phi_j": PAPER_PHI_J, "phi_j_err": math.nan,
                     "phi_j_fit": 0.6465, "phi_j_fit_err": 0.0004, "phi_j_fit_sys": 0.0003,
                     "y_gamma": a / b, "y_gamma_err": error / 2, "y_gamma_sys": systematic / 2,
                     "beta": b - a, "beta_err": error, "beta_sys": systematic, "quality": 1.0, "chi2_red": 1.1,
                     "dof": 40, "n_points": 63, "paper_a": a, "paper_a_err": a_err, "paper_b": b, "paper_b_err": b_err})
    olsson_teitel = {}
    for row in rows:
        if row["observable"] == "shear_stress":  # the Olsson-Teitel form holds exactly: beta_OT = b - a, Delta = a
            olsson_teitel[row["model"]] = {
                "beta": row["beta"], "beta_err": error, "beta_sys": systematic, "beta_ot_err": error,
                "beta_hatano_err": error, "beta_difference": relation_offset, "beta_difference_sys": systematic,
                "beta_difference_err": math.hypot(error, error), "delta_ot_err": error, "a_hatano_err": error,
                "delta_difference": 0.0, "delta_difference_err": math.hypot(error, error),
                "delta_difference_sys": systematic}
    return {"exponents": rows, "options": {"phi_j": PAPER_PHI_J}, "errors": [], "bagnold": {},
            "olsson_teitel": olsson_teitel}


def unsure_payloads(relation_offset):
    """Paper-like payloads whose relation check cannot be judged: no sys of the difference (no shared refit), or
    a sys of 0.2 (above the relation's resolution 0.15)."""
    no_sys = paper_like_payload(relation_offset=relation_offset)
    wide = paper_like_payload(relation_offset=relation_offset)
    for model in no_sys["olsson_teitel"]:
        no_sys["olsson_teitel"][model]["beta_difference_sys"] = math.nan
        wide["olsson_teitel"][model]["beta_difference_sys"] = 0.2
    return [no_sys, wide]


def _static_packings(exponents, seeds=4, phis=(0.66, 0.67, 0.68, 0.69, 0.70, 0.72)):
    rng = np.random.default_rng(1)
    packings = []
    for model, exponent in exponents.items():
        for phi in phis:
            for seed in range(seeds):
                pressure = 30.0 * (phi - PAPER_PHI_J) ** exponent * (1.0 + 0.03 * rng.standard_normal())
                packings.append(StaticPacking(model, phi, 100, seed, pressure, pressure, 6.5, 1e-8, True, 100, "t"))
    return packings


def _claims(tmp_path, payload, shift=0.0, static_exponents=None):
    from jamrheo.analysis.table import read_table

    rows = read_table(write_paper_like_table(tmp_path / "results.csv", shift=shift))
    packings = _static_packings(static_exponents or claims_module.PAPER_STATIC_EXPONENT)
    static = {model: fit_static_exponent(packings, model, PAPER_PHI_J) for model in ("linear", "hertz")}
    return {claim.number: claim for claim in evaluate_claims(ClaimInputs(rows, payload, static, PAPER_PHI_J,
                                                                         ["linear", "hertz"]))}


def test_claims_agree_on_data_that_follow_the_paper(tmp_path):
    claims = _claims(tmp_path, paper_like_payload())
    # the eight of the paper, the correlation length and the relation between the two scaling forms
    assert sorted(claims) == list(range(1, 11))
    for number in (1, 2, 3, 6, 7, 8, 10):
        assert claims[number].verdict == AGREES, [(check.label, check.reason) for check in claims[number].checks]
    assert len(claims[3].checks) == 12
    # claim 5: the yield values of the table go as |Phi|^a exactly, and the static packings as |Phi|^alpha
    table_i = [check for check in claims[5].checks if "vs Table I" in check.label]
    static = [check for check in claims[5].checks if "static P" in check.label]
    assert len(table_i) == 4 and all(check.verdict == AGREES for check in table_i + static)
    # claim 4: collapse values agree; the direct slope at the density closest to phi_J is close to a/b
    for check in claims[4].checks:
        if "collapse" in check.label:
            assert check.verdict == AGREES
        else:
            assert check.verdict != DISAGREES and math.isfinite(check.value)


def test_claims_disagree_with_shifted_exponents_and_are_undetermined_without_an_analysis(tmp_path):
    shifted = _claims(tmp_path, paper_like_payload(shift=0.6), shift=0.6, static_exponents={"linear": 1.5,
                                                                                            "hertz": 1.0})
    assert shifted[3].verdict == DISAGREES
    assert all(check.verdict == DISAGREES for check in shifted[3].checks if "y_Φ (" in check.label
               or "y'_Φ (" in check.label or "x_Φ (" in check.label)
    assert [check.verdict for check in shifted[5].checks if "static P" in check.label] == [DISAGREES, DISAGREES]
    assert shifted[8].verdict == DISAGREES  # beta = b - a moved by -0.6
    assert shifted[10].verdict == AGREES  # both forms moved together: their relation still holds
    # the two forms' relation: beta_OT - (b - a) = 0.2 against sigma = sqrt(2 * 0.03^2 + 0.02^2) = 0.047 (4.2 sigma)
    broken = _claims(tmp_path, paper_like_payload(relation_offset=0.2))
    relation = [check for check in broken[10].checks if "β_OT" in check.label]
    assert [check.verdict for check in relation] == [DISAGREES, DISAGREES] and broken[10].verdict == DISAGREES
    assert relation[0].stat == pytest.approx(math.hypot(0.03, 0.03)) and relation[0].sys == 0.02
    assert broken[8].verdict == AGREES  # each form's beta still agrees with 0.7: the relation is its own claim
    # Delta_OT - a alone: 0.2 apart makes the claim disagree, a sys above the resolution leaves it undetermined
    for delta_sys, verdict in ((0.02, DISAGREES), (0.2, UNDETERMINED)):
        entry = paper_like_payload()
        for model in entry["olsson_teitel"]:
            entry["olsson_teitel"][model].update(delta_difference=0.2, delta_difference_sys=delta_sys)
        claims = _claims(tmp_path, entry)
        assert [check.verdict for check in claims[10].checks if "Δ_OT" in check.label] == [verdict, verdict]
        assert [check.verdict for check in claims[10].checks if "β_OT" in check.label] == [AGREES, AGREES]
        assert claims[10].verdict == verdict
    # without a sys of the difference, or with a difference too uncertain to test the relation: undetermined
    for entry in unsure_payloads(0.2):
        claims = _claims(tmp_path, entry)
        relation = [check for check in claims[10].checks if "β_OT" in check.label]
        assert [check.verdict for check in relation] == [UNDETERMINED, UNDETERMINED]
        assert claims[10].verdict == UNDETERMINED
    missing = _claims(tmp_path, None)
    for number in (3, 4, 6, 8, 10):
        assert missing[number].verdict == UNDETERMINED
    assert missing[1].verdict == AGREES  # Bagnold needs the table only


# --- static packings -------------------------------------------------------------------------------------------------

def test_static_pressure_of_relaxed_packings_is_cached(tmp_path, monkeypatch):
    cache = tmp_path / "static.json"
    packings, computed = measure_static_pressure(["linear"], [0.50, 0.72], 64, [1, 2], cache)
    assert computed == 4 and len(packings) == 4
    by_phi = {phi: [p.pressure for p in packings if p.phi == phi] for phi in (0.50, 0.72)}
    # below jamming FIRE removes every overlap: P is at the level of the force tolerance; well above it is O(1)
    assert max(by_phi[0.50]) < 1e-5 and min(by_phi[0.72]) > 0.1
    assert all(packing.converged for packing in packings)

    from jamrheo.reproduce import static_pressure

    def refuse(*arguments):
        raise AssertionError("a cached packing was recomputed")

    monkeypatch.setattr(static_pressure, "relaxed_packing", refuse)
    again, computed = measure_static_pressure(["linear"], [0.50, 0.72], 64, [1, 2], cache)
    assert computed == 0 and again == packings


def test_static_exponent_of_a_known_power_law():
    fit = fit_static_exponent(_static_packings({"hertz": 1.5}), "hertz", PAPER_PHI_J)
    assert abs(fit.exponent - 1.5) < 3 * fit.exponent_err and fit.exponent_err < 0.1
    assert abs(fit.exponent_free - 1.5) < 3 * fit.exponent_free_err + 0.05
    assert abs(fit.phi_j_free - PAPER_PHI_J) < 0.005 and math.isfinite(fit.systematic)


# --- figures ---------------------------------------------------------------------------------------------------------

def test_paper_figures_have_panels_a_linear_b_hertz_in_png_and_pdf(tmp_path):
    import matplotlib.image

    from jamrheo.analysis.table import read_table

    rows = read_table(write_paper_like_table(tmp_path / "results.csv"))
    figures = paper_figures(rows, paper_like_payload(), ["linear", "hertz"], tmp_path / "figures")
    assert [figure.spec.number for figure in figures] == [1, 2, 3, 4, 5]
    for figure in figures:
        assert figure.png.read_bytes().startswith(PNG_MAGIC) and figure.pdf.read_bytes().startswith(b"%PDF")
        height, width = matplotlib.image.imread(figure.png).shape[:2]
        assert width > 2 * height  # two panels side by side
    assert figures[4].spec.guides[1][0] == 1.0  # Fig. 5 carries the gamma^1 line as well as gamma^2


def test_sweep_wall_time_counts_stopped_sittings_and_says_what_it_cannot():
    """A sitting killed from outside counts to its last heartbeat; one with no record makes the total a lower bound."""
    from jamrheo.reproduce.pipeline import sweep_wall_time

    sessions = [{"started": "2026-12-14T05:41:21+00:00"},
                {"sweep_wall_seconds": 600.0, "stopped_early": True},
                {"sweep_wall_seconds": 1200.0, "stopped_early": False}]
    assert sweep_wall_time(sessions) == (
        "20 min this session, 30 min in all (3 session(s); 1 stopped from outside, counted to their last record; "
        "1 stopped before any record, not counted: the total is a lower bound)")
    assert sweep_wall_time(sessions[2:]) == "20 min this session, 20 min in all (1 session(s))"
    interrupted = [*sessions[1:], {"sweep_wall_seconds": 300.0, "stopped_early": True, "interrupted": True}]
    assert sweep_wall_time(interrupted) == (
        "5 min this session, 35 min in all (3 session(s); 1 interrupted (Ctrl-C), counted in full; 1 stopped from "
        "outside, counted to their last record)")


def test_ctrl_c_during_the_sweep_records_the_sitting_to_its_end(tmp_path, monkeypatch):
    """A KeyboardInterrupt in the sweep reaches the caller; the sitting's state says it was interrupted and how long
    it ran, so the next sitting's total counts it in full (no simulation runs: the sweep is replaced)."""
    from jamrheo.reproduce import pipeline

    def interrupted_sweep(*arguments, **options):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "sweep", interrupted_sweep)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        reproduce(TINY_PRESET, out, workers=1, progress=False)
    session = json.loads((out / "reproduce.json").read_text())["sessions"][-1]
    assert session["interrupted"] is session["stopped_early"] is True and session["sweep_wall_seconds"] >= 0.0
    assert "points_run" not in session


def test_progress_heartbeat_records_the_elapsed_time_while_the_sweep_runs(monkeypatch):
    """The progress thread calls the heartbeat every HEARTBEAT_SECONDS while the sweep runs."""
    import threading

    from jamrheo.reproduce import pipeline

    monkeypatch.setattr(pipeline, "POLL_SECONDS", 0.01)
    monkeypatch.setattr(pipeline, "HEARTBEAT_SECONDS", 0.0)
    beats = threading.Event()
    bar = pipeline._Progress([], 1, "test", enabled=False, heartbeat=beats.set)
    bar.start()
    try:
        assert beats.wait(5.0)
    finally:
        bar.stop()
        bar.close()


# --- a tiny real reproduction ----------------------------------------------------------------------------------------

def test_reproduce_end_to_end_then_resume_without_rerunning(tmp_path):
    """The whole chain on a real (tiny) campaign through the CLI; a second run finishes at once."""
    preset_file = tmp_path / "tiny.toml"
    from jamrheo.reproduce.presets import dump_toml

    preset_file.write_text(dump_toml(TINY_PRESET))
    out = tmp_path / "out"
    result = jamrheo("reproduce", "--preset", str(preset_file), "--out", str(out), "--workers", "2", "--quiet")
    assert result.returncode == 0, result.stderr
    assert "claim 8:" in result.stdout and "16 points done, 16 run now" in result.stdout
    assert load_campaign(out / "campaign.toml").config == load_preset(preset_file).campaign
    for name in ("report.html", "claims.md", "claims.json", "exponents.csv", "results.csv", "static_pressure.json",
                 "reproduce.json"):
        assert (out / name).exists(), name
    for number in range(1, 6):
        assert (out / "figures" / f"fig{number}.png").exists() and (out / "figures" / f"fig{number}.pdf").exists()
    claims = json.loads((out / "claims.json").read_text())["claims"]
    assert [claim["number"] for claim in claims] == list(range(1, 11))
    assert all(claim["verdict"] in (AGREES, DISAGREES, UNDETERMINED) for claim in claims)
    markdown = (out / "claims.md").read_text()
    assert "| 8 |" in markdown
    # Table I beside ours, one row per fitted exponent pair, as in exponents.csv
    table_rows = [line for line in markdown.split("## Table I")[1].split("\n## ")[0].splitlines()
                  if line.startswith("| ") and not line.startswith("| observable")]
    with (out / "exponents.csv").open() as handle:
        assert len(table_rows) == sum(1 for _ in handle) - 1 > 0

    again = reproduce(preset_file, out, workers=2, progress=False)
    assert again.sweep.ran == 0 and again.sweep.done == 16 and again.static_computed == 0
    state = json.loads((out / "reproduce.json").read_text())
    assert len(state["sessions"]) == 2 and state["sessions"][0]["points_run"] == 16
    assert state["sessions"][1]["points_run"] == 0

    # another campaign in the same directory is refused; fewer models are refused, more models extend it
    with pytest.raises(ReproduceError, match="holds another campaign"):
        plan_reproduction({**TINY_PRESET, "rates": [2e-2]}, out)
    with pytest.raises(ReproduceError, match=r"--models: .* holds this campaign with models linear, hertz"):
        plan_reproduction(TINY_PRESET, out, models="linear")
    linear_only = tmp_path / "linear"
    linear_only.mkdir()
    (linear_only / "campaign.toml").write_text(campaign_toml(load_preset(TINY_PRESET).with_models(["linear"])))
    assert plan_reproduction(TINY_PRESET, linear_only).resumed
