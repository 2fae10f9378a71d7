"""runs/REPORT.md: every quantitative claim of the paper beside what granforce computes.

It reads only the JSON files the reproduction steps leave in the runs folder (see the
``reproduce`` and ``certify`` targets of the Makefile); a missing step shows as "not run".

A certified row (an optimum or an exact front over all 2^23 patterns) shows the certificate
where ``make certify`` left one in the folder, with its date and commit (the ``.stamp.json``
beside its JSON, written by ``python -m granforce.reproduce.report stamp FILE``). Where none is there
it says "not certified in this run", and shows what the searches of ``make reproduce`` found
beside the certified value stored in the package (granforce/reproduce/data), marked as stored.
"""
from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import json
import subprocess
import sys
from pathlib import Path

from granforce.genome import NAMED_GENOMES

PAPER_OPTIMA_NOTE = "../shared/reference/paper_optima.csv"
ROOT = Path(__file__).resolve().parents[2]   # the repository: its git commit stamps a certificate
# the certified values granforce's own enumerations gave, kept inside the package (data/README.md)
STORED_DATA = Path(__file__).resolve().parent / "data"
STORED_ENUMERATION = STORED_DATA / "certified_enumeration.json"
STORED_DESIGN = STORED_DATA / "certified_design.json"
# derived from the folder itself, so the report names where the values are even after they move again
STORED_LABEL = f"(stored, {STORED_DATA.relative_to(ROOT).as_posix()})"
UNCERTIFIED = "not certified in this run: `{cmd}`"


def load_json(folder: Path, name: str):
    """A run's JSON output in ``folder``, or None where it is missing or empty."""
    p = folder / name
    if not p.is_file():
        return None
    text = p.read_text().strip()
    return json.loads(text) if text else None


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _commit() -> str:
    """The checkout's commit (short), '+changes' where tracked files differ from it."""
    def git(*args):
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, timeout=30)

    try:
        head = git("rev-parse", "--short", "HEAD")
        if head.returncode != 0:
            raise OSError
        dirty = git("diff", "--quiet", "HEAD", "--").returncode != 0
    except (OSError, subprocess.SubprocessError):
        from granforce import __version__

        return f"not a git checkout (granforce {__version__})"
    return head.stdout.strip() + ("+changes" if dirty else "")


def stamp(path) -> Path:
    """Write ``NAME.stamp.json`` beside a certifying step's ``NAME.json``: when, at which
    commit, and the digest of the JSON it vouches for (a JSON written again without a new
    stamp no longer matches, and the report then says its date and commit are unknown)."""
    path = Path(path)
    if not path.is_file() or not path.read_text().strip():
        raise SystemExit(f"{path}: no such certificate to stamp (empty or missing)")
    out = path.with_name(path.stem + ".stamp.json")
    out.write_text(json.dumps({
        "file": path.name, "sha256": _digest(path),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "commit": _commit(),
    }, indent=1) + "\n")
    return out


def certificate(folder: Path, name: str):
    """A certifying step's JSON in ``folder`` and a line saying when and at which commit it was
    made: ``(data, 'certified 2026-12-20, commit 6e67f68')``, or ``(None, None)``."""
    data = load_json(folder, name)
    if not data:
        return None, None
    st = load_json(folder, Path(name).stem + ".stamp.json") or {}
    if st.get("sha256") != _digest(folder / name):
        return data, "certified here; date and commit not recorded (no matching .stamp.json)"
    return data, f"certified {st['date'][:10]}, commit {st['commit']}"


def stored(name: str) -> dict:
    """The certified values kept in the package (granforce/reproduce/data): 'enumeration' or 'design'."""
    p = STORED_ENUMERATION if name == "enumeration" else STORED_DESIGN
    return json.loads(p.read_text()) if p.is_file() else {}


def _fmt(v, digits=4):
    if v is None:
        return "not run"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def _row(rows, claim, paper, ours, cmd, digits=4):
    diff = ""
    if isinstance(paper, (int, float)) and isinstance(ours, (int, float)):
        diff = f"{ours - paper:+.{digits}f}"
    # the paper's number is no run: a missing one means the reference data was not found
    paper_text = "not in the reference data" if paper is None else _fmt(paper, digits)
    rows.append(f"| {claim} | {paper_text} | {_fmt(ours, digits)} | {diff} | `{cmd}` |")


def _certified_row(rows, claim, paper, cert, when, found, found_what, stored_value, cmd, digits=4,
                   certify_cmd="make certify"):
    """A certified row: the certificate with its date and commit where this run made one;
    otherwise "not certified in this run", what the searches found and the stored value."""
    if cert is not None:
        diff = f"{cert - paper:+.{digits}f}" if isinstance(paper, (int, float)) else ""
        paper_text = "not in the reference data" if paper is None else _fmt(paper, digits)
        rows.append(f"| {claim} | {paper_text} | {_fmt(cert, digits)} ({when}) | {diff} | `{certify_cmd}` |")
        return
    if found is not None:
        found_text = f"{found_what} {_fmt(found, digits)}"
    else:
        found_text = found_what if cmd is None else f"{found_what}: not run (`{cmd}`)"
    stored_text = "none stored" if stored_value is None else f"{_fmt(stored_value, digits)} {STORED_LABEL}"
    diff = ""
    if isinstance(found, (int, float)) and isinstance(stored_value, (int, float)):
        diff = f"{found - stored_value:+.{digits}f} (found - stored)"
    paper_text = "not in the reference data" if paper is None else _fmt(paper, digits)
    rows.append(f"| {claim} | {paper_text} | {UNCERTIFIED.format(cmd=certify_cmd)}; {found_text}; certified "
                f"{stored_text} | {diff} | `{certify_cmd}` |")


COLUMNS = ("claim", "paper", "granforce", "difference", "command")


def report_rows(text: str) -> list[dict]:
    """The report's table as JSON rows (``granforce report --json``), read off its Markdown."""
    out = []
    for line in text.splitlines():
        if not line.startswith("| ") or line.startswith(("| claim |", "|---")):
            continue
        # split on every bar: a cell left empty is written "| |" as often as "|  |"
        cells = [c.strip() for c in line.strip()[1:-1].split("|")]
        row = dict(zip(COLUMNS, cells))
        row["command"] = row.get("command", "").strip("`")
        out.append(row)
    return out


def _paper_fig4(reference: Path) -> dict:
    """The paper's O0_sim and O0_exp of the Fig. 4D packings, from the published data."""
    from granforce.experiments.compare import read_packings
    from granforce.errors import UserError

    try:
        return {p.name: (p.o_sim_paper, p.o_exp_paper) for p in read_packings(Path(reference) / "experiments")}
    except UserError:
        return {}


def _published_optima(reference: Path) -> dict:
    p = reference / "paper_optima.csv"
    if not p.is_file():
        return {}
    with open(p) as fh:
        return {r["objective"]: (r["genome"], float(r["value"])) for r in csv.DictReader(fh)}


def _design_rows(rows, folder: Path) -> None:
    """Beyond the paper (docs/design.md): the paper's Fig. 1 made a design target, and others.
    The paper gives no number for these, so its column says what it shows instead. `make
    reproduce` searches the shield (`make fig-shield`); `make certify` certifies it over the
    stored table (`make design`), `make router` the router."""
    design = load_json(folder, "design.json") or {}
    kept = stored("design")
    sh = design.get("shield") or {}
    cert = sh.get("certified") or {}
    _, when = certificate(folder, "enumerate_shield.json")
    best = (sh.get("packings") or {}).get("optimum")
    kept_shield = (kept.get("shield") or {}).get("S12") or {}
    _certified_row(rows, "shield: certified min of particle 12's largest contact force / F_i", "",
                   cert.get("value"), when, None if cert else (best or {}).get("S12"),
                   "best found by AFPO (shield_power seeds 1-3)", kept_shield.get("value"), "make fig-shield", 6)
    if cert:
        rows.append(f"| shield: its packing | Fig. 1C (a chain around 12) | {cert['genome']} ({when}) | | "
                    "`make certify` |")
    else:
        found = f"best found by AFPO {best['genome']}" if best else "AFPO: not run (`make fig-shield`)"
        rows.append(f"| shield: its packing | Fig. 1C (a chain around 12) | {UNCERTIFIED.format(cmd='make certify')}; "
                    f"{found}; certified {kept_shield.get('genome', 'none')} {STORED_LABEL} | | `make certify` |")
    of = "the certified optimum" if cert else "the best packing found, not certified"
    for name, relief in (sh.get("relief") or {}).items():
        _row(rows, f"shield: relief of particle 12 against {name} (by {of})", "", relief,
             "make certify" if cert else "make fig-shield", 3)
    if not sh.get("relief"):
        _row(rows, "shield: relief of particle 12 against all-soft", "", None, "make fig-shield", 3)
    power = design.get("shield_power") or {}
    kept_power = kept.get("shield_power") or {}
    _, when = certificate(folder, "enumerate_shield_power.json")
    seeds = power.get("seeds", [])
    sizes = [len(s["front"]) for s in seeds if s.get("front") is not None]
    _certified_row(rows, "shield_power: exact front size (S12 against soft count)", "",
                   len(power["exact"]) if power.get("exact") else None, when, min(sizes) if sizes else None,
                   "archive front (min over seeds 1-3)", kept_power.get("front_size"), "make fig-shield", 0)
    claim = "shield_power: AFPO archive hypervolume / exact (min over seeds 1-3)"
    if power.get("exact"):
        ratios = [s["ratio"] for s in seeds if s.get("ratio") is not None]
        _row(rows, claim, "", min(ratios) if ratios else None, "make certify", 6)
    else:
        hvs = [s["hypervolume"] for s in seeds if s.get("hypervolume") is not None]
        if hvs and kept_power.get("hypervolume"):
            rows.append(f"| {claim} | | {min(hvs) / kept_power['hypervolume']:.6f}, against the stored exact "
                        f"hypervolume ({UNCERTIFIED.format(cmd='make certify')}) | | `make fig-shield` |")
        else:
            _row(rows, claim, "", None, "make fig-shield", 6)
    damaged = (design.get("shield_damaged") or {}).get("S12")
    _, when = certificate(folder, "enumerate_shield_damaged.json")
    _certified_row(rows, "shield_damaged: certified min S12 (12 soft, at most 8 soft)", "",
                   damaged.get("value") if damaged else None, when, None,
                   "searched by no stage of `make reproduce`", ((kept.get("shield_damaged") or {}).get("S12") or {})
                   .get("value"), None, 6)
    router = design.get("router") or {}
    kept_router = kept.get("router") or {}
    _, when = certificate(folder, "enumerate_router.json")
    _certified_row(rows, "router: exact front size (F_5 left against F_1 right)", "",
                   len(router["front"]) if router.get("front") else None, when, None,
                   "searched by no stage of `make reproduce`", kept_router.get("front_size"), None, 0,
                   certify_cmd="make router")
    even = router.get("most_even") if router.get("front") else None
    claim = "router: most even design (the larger of its smaller force)"
    if even:
        values = ", ".join(f"{k} {v:.4f}" for k, v in even["objectives"].items())
        rows.append(f"| {claim} | | {even['genome']}, {values} ({when}) | | `make router` |")
    else:
        even = kept_router.get("most_even")
        values = "none stored" if not even else (
            f"{even['genome']}, " + ", ".join(f"{k} {v:.4f}" for k, v in even["objectives"].items()))
        rows.append(f"| {claim} | | {UNCERTIFIED.format(cmd='make router')}; certified {values} {STORED_LABEL} | | "
                    "`make router` |")


def build_report(folder: Path, reference: Path) -> str:
    folder = Path(folder)
    rows = ["| claim | paper | granforce | difference | command |", "|---|---|---|---|---|"]
    law = load_json(folder, "law.json")
    groups = {g["name"]: g for g in (law or {}).get("groups", [])}
    soft, stiff, empty = (groups.get(n, {}) for n in ("softparticles", "stiffparticles1", "emptyparticles"))
    _row(rows, "k_soft (MPa), Fig. 3B", 0.34, soft.get("k_mean_MPa"), "make fig3", 3)
    _row(rows, "k_stiff (MPa), Fig. 3B", 1.0, stiff.get("k_mean_MPa"), "make fig3", 3)
    _row(rows, "k_stiff / k_soft", 3.0, stiff.get("k_ratio"), "make fig3", 2)
    _row(rows, "empty shell k (MPa)", 0.2, empty.get("k_mean_MPa"), "make fig3", 3)

    cmp = load_json(folder, "compare.json")
    packs = {p["name"]: p for p in (cmp or {}).get("packings", [])}
    value_c = _published_optima(Path(reference)).get("O0", (None, None))[1]
    _row(rows, "O0_sim of C* in the authors' data (paper_optima.csv)", value_c,
         packs.get("best solution C*", {}).get("O0_sim"), "make fig4", 10)
    paper_fig4 = _paper_fig4(reference)
    for name, label in (("best solution C*", "C*"), ("Random 1", "Random 1"), ("Random 2", "Random 2")):
        p = packs.get(name, {})
        sim_paper, exp_paper = paper_fig4.get(name, (None, None))
        _row(rows, f"O0_sim of {label} (text)", p.get("O0_sim_paper", sim_paper), p.get("O0_sim"), "make fig4")
        _row(rows, f"O0_exp of {label}, slope above 4 N", p.get("O0_exp_paper", exp_paper), p.get("O0_exp"),
             "make fig4")

    # the friction issue: the experiment's own ramp (make fig4-friction, docs/experiments.md section 4)
    fcmp = load_json(folder, "compare_friction.json")
    fpacks = {p["name"]: p for p in (fcmp or {}).get("packings", [])}
    mu = (fcmp or {}).get("friction", {}).get("mu")
    for name, label in (("best solution C*", "C*"), ("Random 1", "Random 1"), ("Random 2", "Random 2")):
        p = fpacks.get(name, {})
        exp_paper = paper_fig4.get(name, (None, None))[1]
        what = f"mu = {mu:g}" if mu is not None else "with friction"
        _row(rows, f"O0_exp of {label} against the Instron ramp's slope above 4 N, {what}", exp_paper,
             p.get("slope_mu"), "make fig4-friction", 3)
        if fcmp is None:
            rows.append(f"| rearrangement of {label} below 10 N, {what} | none (ESI S3) | not run | | "
                        "`make fig4-friction` |")
        else:
            got = p.get("first_rearranged_N_mu")
            rows.append(f"| rearrangement of {label} below 10 N, {what} | none (ESI S3) | "
                        f"{'none' if got is None else f'at {got:.2f} N'} | | `make fig4-friction` |")
            travel = p.get("travel_exp_mm") or []
            measured = [t for t in travel if t is not None]
            _row(rows, f"travel of {label} from 4 to 10 N (mm): Instron crosshead, mean", 
                 sum(measured) / len(measured) if measured else None, p.get("travel_sim_mm"), "make fig4-friction", 2)

    enum, enum_when = certificate(folder, "enumerate.json")
    kept = stored("enumeration")
    published = _published_optima(Path(reference))
    paper_gens = {"feasibility": 100, "case1": 80, "case2": 80}
    for case, obj in (("feasibility", "O0"), ("case1", "O1"), ("case2", "O2")):
        ev = load_json(folder, f"evolve_{case}.json")
        runs = (ev or {}).get("runs", [])
        gens = [r["first_generation_of_best"] for r in runs]
        bests = [r["best"]["objectives"][obj] for r in runs]
        rs = load_json(folder, f"rs_{case}.json")
        rs_best = ((rs or {}).get("best") or {}).get("objectives", {}).get(obj)
        # the searches' best, in the objective's sense (O0, O1, O2 are all maximised)
        found = max(bests + ([rs_best] if rs_best is not None else []), default=None)
        certified = (enum or {}).get("optima", {}).get(obj, {}).get("value")
        kept_value = kept.get("optima", {}).get(obj, {}).get("value")
        target = certified if certified is not None else kept_value
        hits = sum(abs(b - target) < 2e-8 for b in bests) if target is not None and runs else None
        _row(rows, f"{case}: generations until the optimum (mean of seeds 1-3)", paper_gens[case],
             sum(gens) / len(gens) if gens else None, f"make fig-{case}", 1)
        if certified is None and hits is not None:
            rows.append(f"| {case}: seeds ending on the certified optimum | 3 | {hits}, against the stored certified "
                        f"value ({UNCERTIFIED.format(cmd='make certify')}) | {hits - 3:+d} | `make fig-{case}` |")
        else:
            _row(rows, f"{case}: seeds ending on the certified optimum", 3, hits, f"make fig-{case}", 0)
        genome, value = published.get(obj, (None, None))
        _certified_row(rows, f"certified global optimum of {obj}", value, certified, enum_when, found,
                       "best found by AFPO seeds 1-3 and the random search", kept_value, f"make fig-{case}", 10)
        best = certified if certified is not None else kept_value
        if best is not None and value is not None:
            found_it = "yes" if abs(best - value) < 2e-8 else "no"
            if certified is None:
                found_it += f", by the stored certified value ({UNCERTIFIED.format(cmd='make certify')})"
            else:
                found_it += f" ({enum_when})"
            rows.append(f"| the paper's EA found the global optimum of {obj} | {genome} | {found_it} | | `make certify` |")

    for case, force, start in (("case3", "O2", "C1*m"), ("case4", "O1", "C2*")):
        ev = load_json(folder, f"evolve_{case}.json")
        runs = (ev or {}).get("runs", [])
        exact, exact_when = certificate(folder, f"enumerate_{case}.json")
        kept_front = kept.get(f"front_{case}", {}).get("front")
        sizes = [len(r.get("front", [])) for r in runs]
        _row(rows, f"{case}: front size (archive, min over seeds 1-3)", 20, min(sizes) if sizes else None,
             f"make fig-{case}", 0)
        _certified_row(rows, f"{case}: exact front size (enumeration)", 20, len(exact["front"]) if exact else None,
                       exact_when, min(sizes) if sizes else None, "archive front (min over seeds 1-3)",
                       len(kept_front) if kept_front else None, f"make fig-{case}", 0)
        front = exact["front"] if exact else kept_front
        if front and runs:
            from granforce.design.exhaustive import front_hypervolume

            hv_exact = front_hypervolume(front)
            ratio = min(front_hypervolume(r["front"]) for r in runs) / hv_exact
            if exact:
                _row(rows, f"{case}: archive hypervolume / exact (min over seeds)", 0.999, ratio, f"make fig-{case}", 6)
            else:
                rows.append(f"| {case}: archive hypervolume / exact (min over seeds) | 0.999 | {ratio:.6f}, against the "
                            f"stored exact front ({UNCERTIFIED.format(cmd='make certify')}) | {ratio - 0.999:+.6f} | "
                            f"`make fig-{case}` |")
        else:
            _row(rows, f"{case}: archive hypervolume / exact (min over seeds)", 0.999, None, f"make fig-{case}", 6)
        for w, expect in (("1,0", f"the start {start}"), ("0,1", "C2*" if case == "case3" else "C1* or C1*m"),
                          ("0.5,0.5", "Fig. 6C" if case == "case3" else "Fig. 7C")):
            t = load_json(folder, f"topsis_{case}_{w.replace(',', '_')}.json")
            pick = None
            if t:
                g = t["choice"]["genome"]
                named = [n for n, bits in NAMED_GENOMES.items() if bits == g]
                pick = f"{named[0] if named else g} ({t['choice']['flips']} flips)"
            rows.append(f"| {case}: TOPSIS pick, W = [{w}] | {expect} | {_fmt(pick)} | | `make fig-{case}` |")
        sw = load_json(folder, f"switch_{case}.json")
        if sw:
            rows.append(f"| {case}: switch plan at W = [0.5,0.5] | | heat {sw['heat']}, cool {sw['cool']}, "
                        f"{sw['energy_J']:.0f} J | | `make fig-{case}` |")

    _design_rows(rows, folder)

    sweep = load_json(folder, "sweep.json")
    if sweep:
        import numpy as np

        loads = np.array(sweep["loads"])
        f3 = np.array([row[len(row) // 2] if row else np.nan for row in sweep["forces"]])
        drops = f3[:-1] - f3[1:]
        k = int(np.nanargmax(drops))
        rows.append(f"| ESI S3: F_o,3 proportional to F_i until a discontinuous drop (C*) | yes | F_o,3/F_i "
                    f"{f3[0]:.3f} at F_i = {loads[0]:.3f}, {f3[k]:.3f} at {loads[k]:.3f}, then {f3[k + 1]:.3f} at "
                    f"{loads[k + 1]:.3f} (k_soft D^2) | | `make figS3` |")
    else:
        rows.append("| ESI S3: F_o,3 proportional to F_i until a discontinuous drop (C*) | yes | not run | | `make figS3` |")
    timing = load_json(folder, "timing.json")
    timing_certify = load_json(folder, "timing_certify.json")
    lines = ["# granforce: the paper, reproduced", "",
             "Made by `make reproduce` from the JSON files in this folder (`granforce report runs`).",
             "Paper values are the paper's text, `../shared/reference` (published data) where noted.",
             "A certified row (an optimum or an exact front over all 2^23 patterns) shows its certificate, with its "
             "date and commit, where `make certify` ran in this folder; otherwise it says so, and gives what the "
             "searches found beside the certified value stored in the package (granforce/reproduce/data), marked as stored.", ""]
    if timing:
        lines += [f"Wall time of `make reproduce`: {timing.get('seconds', 0):.0f} s on {timing.get('machine', '?')}.", ""]
    if timing_certify:
        lines += [f"Wall time of `make certify`: {timing_certify.get('seconds', 0):.0f} s on "
                  f"{timing_certify.get('machine', '?')}.", ""]
    lines += rows
    lines += ["", "Figures (PNG, this folder): `fig3b`, `fig3c` (Fig. 3B-C), `fig_feasibility_{curves,histogram,best}` "
              "(4B-D), `fig4e` (4E), `fig_case1_*` (5B-D), `fig_case2_*` (5F-H), `fig_case3_topsis`, "
              "`fig_case4_topsis` (6A, 7A), `fig_case3_switch`, `fig_case4_switch` (6B-D, 7B-D), `fig_case3_front`, "
              "`fig_case4_front` (fronts of seeds 1-3), `figS3` (ESI S3), `fig_shield_network`, `fig_shield_front` "
              "(docs/design.md), and after `make certify` `enumerate` (every pattern)."]
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    """``python -m granforce.reproduce.report stamp FILE...``: date and commit for a certifying step's JSON."""
    if len(argv) < 2 or argv[0] != "stamp":
        print("usage: python -m granforce.reproduce.report stamp FILE.json ...", file=sys.stderr)
        return 2
    for name in argv[1:]:
        stamp(name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
