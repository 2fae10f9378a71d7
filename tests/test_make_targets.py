"""`make reproduce` and `make certify` (issue 22, section 1): the searches of `make reproduce`
solve their own patterns and enumerate nothing; `make certify` enumerates, then reads the table."""
from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from tests.conftest import ROOT

MAKEFILE = (ROOT / "Makefile").read_text()
pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="no make on this machine")


def _stages(name: str) -> list[str]:
    return re.search(rf"^{name} = (.*)$", MAKEFILE, flags=re.M).group(1).split()


def _dry_run(*targets: str) -> str:
    # the stages themselves hold no $(MAKE) line, so -n runs none of their commands
    done = subprocess.run(["make", "--no-print-directory", "-n", *targets], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_reproduce_enumerates_nothing_and_reads_no_table():
    stages = _stages("EARLY") + _stages("LATE")
    assert "enumerate" not in stages and "fig-shield" in stages
    text = _dry_run(*stages)
    assert "--forces" not in text and " enumerate " not in text
    # Cases 0-IV, the shield and the short NAND search of fig-vib; the random searches of Cases 0-II
    assert text.count(" evolve ") == 7 and text.count(" random-search ") == 3
    reproduce = re.search(r"^reproduce:.*?(?=^\S)", MAKEFILE, flags=re.M | re.S).group(0)
    assert "enumerate" not in reproduce.split("##")[1].split("\n", 1)[1]


def test_certify_enumerates_then_reads_its_table():
    certify = re.search(r"^certify:.*?(?=^\S)", MAKEFILE, flags=re.M | re.S).group(0)
    body = certify.split("\n", 1)[1]
    order = [m.group(1) for m in re.finditer(r"timed-(\S+)", body)]
    assert order == ["enumerate", "fronts", "design-steps"]
    text = _dry_run("enumerate", "fronts", "design-steps")
    assert "enumerate configs/enumerate.yaml --out runs/enumerate.h5" in text
    for config in ("case3", "case4", "shield", "shield_power", "shield_damaged"):
        assert f"enumerate configs/{config}.yaml --forces runs/enumerate.h5" in text
    # every certificate the report shows is stamped with its date and commit
    for name in ("enumerate", "enumerate_case3", "enumerate_case4", "enumerate_shield", "enumerate_shield_power",
                 "enumerate_shield_damaged"):
        assert re.search(rf"granforce\.reproduce\.report stamp .*runs/{name}\.json", text), name
