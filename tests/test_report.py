"""runs/REPORT.md puts the paper's numbers beside granforce's, step by step."""
from __future__ import annotations

import contextlib
import io
import json
import sys

from granforce.reproduce.report import build_report
from tests.conftest import CERTIFIED, REFERENCE, run_cli


def test_report_rows_from_a_compare_step(tmp_path):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert run_cli(["compare", "--experiments", str(REFERENCE / "experiments"), "--no-sweep", "--json"]) == 0
    (tmp_path / "compare.json").write_text(buf.getvalue())
    text = build_report(tmp_path, REFERENCE)
    row = next(line for line in text.splitlines() if "authors' data" in line)
    assert "0.4753476990" in row and "0.47534769" in row.split("|")[3]
    assert "| O0_exp of C*, slope above 4 N | 0.5000 | 0.49" in text
    assert "not run" in text  # the steps that did not run say so
    json.loads(buf.getvalue())


# ---- certified rows with and without a certificate in the runs folder (issue 22, section 1) ----
import subprocess  # noqa: E402

from granforce.reproduce.report import report_rows, stamp  # noqa: E402
from tests.conftest import DATA, ROOT  # noqa: E402

STORED = json.loads((CERTIFIED / "certified_enumeration.json").read_text())
STORED_DESIGN = json.loads((CERTIFIED / "certified_design.json").read_text())
CASES = (("feasibility", "O0"), ("case1", "O1"), ("case2", "O2"))
# from the tests' own path to the stored values, not the report's, so a label naming another folder fails
LABEL = f"(stored, {CERTIFIED.relative_to(ROOT).as_posix()})"


def _searches(folder, shortfall=0.0):
    """What `make reproduce` leaves for the report's certified rows: AFPO seeds 1-3 of every
    case (seed 3 short of the optimum by ``shortfall``), the random searches, Cases III-IV's
    archive fronts (the stored exact fronts) and the shield search."""
    for case, obj in CASES:
        v = STORED["optima"][obj]["value"]
        runs = [{"seed": s, "first_generation_of_best": 10 * s, "best": {"objectives": {obj: v - (shortfall if s == 3 else 0)}}}
                for s in (1, 2, 3)]
        (folder / f"evolve_{case}.json").write_text(json.dumps({"runs": runs}))
        (folder / f"rs_{case}.json").write_text(json.dumps({"best": {"objectives": {obj: v - 0.01}}}))
    for case in ("case3", "case4"):
        front = STORED[f"front_{case}"]["front"]
        (folder / f"evolve_{case}.json").write_text(json.dumps({"runs": [{"seed": 1, "front": front}]}))
    best = STORED_DESIGN["shield"]["S12"]
    hv = STORED_DESIGN["shield_power"]["hypervolume"]
    (folder / "design.json").write_text(json.dumps({
        "shield": {"certified": None, "packings": {"optimum": {"genome": best["genome"], "S12": best["value"]}},
                   "relief": {"all-soft": 0.466}},
        "shield_power": {"exact": None, "seeds": [{"seed": 1, "front": [{}] * 9, "hypervolume": hv}]},
        "shield_damaged": None, "router": None}))


def _certify(folder):
    """A small certificate, as `make certify` leaves it: the stored optima and fronts, stamped."""
    (folder / "enumerate.json").write_text(json.dumps({"optima": STORED["optima"]}))
    names = ["enumerate.json"]
    for case in ("case3", "case4"):
        (folder / f"enumerate_{case}.json").write_text(json.dumps({"front": STORED[f"front_{case}"]["front"]}))
        names.append(f"enumerate_{case}.json")
    for name in names:
        stamp(folder / name)


def _rows(folder):
    return {r["claim"]: r for r in report_rows(build_report(folder, REFERENCE))}


def test_without_a_certificate_every_certified_row_says_so_beside_the_stored_value(tmp_path):
    _searches(tmp_path, shortfall=0.001)
    rows = _rows(tmp_path)
    for case, obj in CASES:
        stored_value = STORED["optima"][obj]["value"]
        row = rows[f"certified global optimum of {obj}"]
        # the searches found the stored optimum (seeds 1-2), and the stored value is marked as stored
        assert row["granforce"] == (f"not certified in this run: `make certify`; best found by AFPO seeds 1-3 and the "
                                    f"random search {stored_value:.10f}; certified {stored_value:.10f} {LABEL}")
        assert row["difference"] == "+0.0000000000 (found - stored)"
        # the stored certificate is the published optimum (paper_optima.csv) to 2e-8
        assert abs(stored_value - float(row["paper"])) < 2e-8
        seeds = rows[f"{case}: seeds ending on the certified optimum"]
        assert seeds["granforce"] == "2, against the stored certified value (not certified in this run: `make certify`)"
        found = rows[f"the paper's EA found the global optimum of {obj}"]
        assert found["granforce"] == "yes, by the stored certified value (not certified in this run: `make certify`)"
    for case in ("case3", "case4"):
        row = rows[f"{case}: exact front size (enumeration)"]
        assert row["granforce"] == ("not certified in this run: `make certify`; archive front (min over seeds 1-3) 20; "
                                    f"certified 20 {LABEL}")
        assert rows[f"{case}: archive hypervolume / exact (min over seeds)"]["granforce"].startswith(
            "1.000000, against the stored exact front (not certified in this run: `make certify`)")
    shield = rows["shield: certified min of particle 12's largest contact force / F_i"]["granforce"]
    assert shield == ("not certified in this run: `make certify`; best found by AFPO (shield_power seeds 1-3) 0.074057; "
                      f"certified 0.074057 {LABEL}")
    assert rows["shield_power: exact front size (S12 against soft count)"]["granforce"].endswith(
        f"archive front (min over seeds 1-3) 9; certified 9 {LABEL}")
    assert rows["shield_damaged: certified min S12 (12 soft, at most 8 soft)"]["granforce"] == (
        "not certified in this run: `make certify`; searched by no stage of `make reproduce`; certified 0.078115 "
        f"{LABEL}")
    assert rows["router: exact front size (F_5 left against F_1 right)"]["granforce"].startswith(
        "not certified in this run: `make router`")
    assert LABEL in rows["router: most even design (the larger of its smaller force)"]["granforce"]


def test_with_a_certificate_the_rows_show_it_with_its_date_and_commit(tmp_path):
    _searches(tmp_path)
    without = list(_rows(tmp_path))
    _certify(tmp_path)
    rows = _rows(tmp_path)
    assert list(rows) == without  # the same rows, none dropped or added by the certificate
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    date = json.loads((tmp_path / "enumerate.stamp.json").read_text())["date"][:10]
    for case, obj in CASES:
        row = rows[f"certified global optimum of {obj}"]
        assert row["granforce"].startswith(f"{STORED['optima'][obj]['value']:.10f} (certified {date}, commit {commit}")
        assert "stored" not in row["granforce"] and row["command"] == "make certify"
        assert rows[f"{case}: seeds ending on the certified optimum"]["granforce"] == "3"
        assert rows[f"the paper's EA found the global optimum of {obj}"]["granforce"].startswith(f"yes (certified {date}")
    for case in ("case3", "case4"):
        assert rows[f"{case}: exact front size (enumeration)"]["granforce"].startswith(f"20 (certified {date}, commit")
        assert rows[f"{case}: archive hypervolume / exact (min over seeds)"]["granforce"] == "1.000000"
    # a certificate written again after its stamp no longer carries the stamp's date and commit
    (tmp_path / "enumerate.json").write_text(json.dumps({"optima": STORED["optima"]}, indent=2))
    row = _rows(tmp_path)["certified global optimum of O0"]
    assert row["granforce"].endswith("(certified here; date and commit not recorded (no matching .stamp.json))")


def test_the_stamp_command_of_the_makefile(tmp_path):
    (tmp_path / "enumerate_case3.json").write_text(json.dumps({"front": []}))
    done = subprocess.run([sys.executable, "-m", "granforce.reproduce.report", "stamp", str(tmp_path / "enumerate_case3.json")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    st = json.loads((tmp_path / "enumerate_case3.stamp.json").read_text())
    assert st["file"] == "enumerate_case3.json" and len(st["sha256"]) == 64 and st["commit"]


def test_the_stored_design_certificates_are_the_solvers_values():
    # granforce/reproduce/data/certified_design.json against docs/design.md's recorded digits and a fresh solve
    from granforce.config import case_scenes, load_config, objective_specs, solver_settings
    from granforce.design.evaluate import simulate_genomes

    recorded = {"shield": 0.0740566290, "shield_damaged": 0.0781150165}
    for name, value in recorded.items():
        kept = STORED_DESIGN[name]["S12"]
        assert round(kept["value"], 10) == value
        cfg, _ = load_config(ROOT / "configs" / f"{name}.yaml")
        spec = objective_specs(cfg)[0]
        sim = simulate_genomes(case_scenes(cfg), [kept["genome"]], solver_settings(cfg), [spec], with_loads=True)
        assert abs(float(sim.objectives[0, 0]) - kept["value"]) < 1e-12


def test_the_friction_rows_read_make_fig4_friction_s_file(tmp_path):
    from granforce.reproduce.report import report_rows

    packings = [{"name": "best solution C*", "slope_mu": 0.461, "first_rearranged_N_mu": None,
                 "travel_exp_mm": [3.65, 3.15, 3.11], "travel_sim_mm": 5.76},
                {"name": "Random 2", "slope_mu": 0.253, "first_rearranged_N_mu": 7.04,
                 "travel_exp_mm": [3.0, None], "travel_sim_mm": 5.24}]
    (tmp_path / "compare_friction.json").write_text(json.dumps({"friction": {"mu": 0.3}, "packings": packings}))
    rows = {r["claim"]: r for r in report_rows(build_report(tmp_path, REFERENCE))}
    slope = rows["O0_exp of C* against the Instron ramp's slope above 4 N, mu = 0.3"]
    assert (slope["paper"], slope["granforce"]) == ("0.500", "0.461")   # the paper's measured 0.50
    assert rows["rearrangement of C* below 10 N, mu = 0.3"]["granforce"] == "none"
    assert rows["rearrangement of Random 2 below 10 N, mu = 0.3"]["granforce"] == "at 7.04 N"
    travel = rows["travel of C* from 4 to 10 N (mm): Instron crosshead, mean"]
    assert (travel["paper"], travel["granforce"]) == ("3.30", "5.76")   # (3.65 + 3.15 + 3.11) / 3
    assert rows["travel of Random 2 from 4 to 10 N (mm): Instron crosshead, mean"]["paper"] == "3.00"
