# granforce: reproduction and development targets. Run `make help` for a list.
REF ?= ../shared/reference

# The interpreter (PEP 668: nothing goes into a system Python). The python3 on the PATH is used
# as it is when it runs in a virtual environment (sys.prefix != sys.base_prefix, activated or
# not); any other (Debian's or Ubuntu's, pyenv, conda base) gets ./.venv, made here.
PYTHON ?= python3
VENV ?= .venv
ACTIVE_VENV := $(shell $(PYTHON) -c 'import sys; print(sys.executable if sys.prefix != sys.base_prefix else "")' 2>/dev/null)
ifneq ($(ACTIVE_VENV),)
PY := $(ACTIVE_VENV)
# a stamp per interpreter, so that another venv first on the PATH gets its own install
INSTALLED := .installed-$(shell printf '%s' '$(ACTIVE_VENV)' | cksum | cut -d' ' -f1)
else
PY := $(VENV)/bin/python
INSTALLED := $(VENV)/.installed
endif
GF = $(PY) -m granforce
EXTRAS = .[test,dask,video,lammps,cholmod]
# NUMBA_CACHE_DIR is left to the user: the Makefile, the tests and the installed command share
# one kernel cache (granforce/__init__.py: ~/.cache/granforce/numba by default)

.PHONY: help install which-python demo test validate bench enumerate reproduce certify fronts report fig3 fig4 fig-feasibility fig-case1 fig-case2 fig-case3 fig-case4 fig-shield figS3 clean distclean
.PHONY: design design-steps router thermal thermal-enumerate fig4-friction friction friction-design
.PHONY: fig-vib vibration vibration-steps

help:
	@grep -E '^[a-zA-Z0-9 %-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/; s/: fig-%//'

install: $(INSTALLED) ## install granforce with its test, dask, video, lammps and cholmod extras (editable) into ./.venv or the active venv

$(VENV)/bin/python:
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null || { echo "make: granforce needs Python >= 3.10, and '$(PYTHON)' is $$($(PYTHON) --version 2>&1 || echo missing); pass PYTHON=python3.X" >&2; exit 1; }
	@$(PYTHON) -m venv $(VENV) >/dev/null 2>&1 || { rm -rf $(VENV); echo "make: '$(PYTHON) -m venv $(VENV)' failed: install the python3-venv package (sudo apt install python3-venv), or put a virtual environment's python3 first on the PATH" >&2; exit 1; }

# --no-compile: pip byte-compiles none of the 1.2 GB it installs (19 s of a 50 s install on the
# 2-core machine); Python writes the .pyc of what is imported, when it is first imported
$(VENV)/.installed: pyproject.toml | $(VENV)/bin/python
	$(PY) -m pip install -q --no-compile -e '$(EXTRAS)'
	@touch $@
	@echo "granforce is installed in $(VENV): run $(VENV)/bin/granforce, or 'source $(VENV)/bin/activate' and then granforce" >&2

.installed-%: pyproject.toml
	$(PY) -m pip install -q --no-compile -e '$(EXTRAS)'
	@touch $@

which-python: ## print the interpreter the targets use
	@echo $(PY)

demo: install ## install, then solve the paper's best packing C* on the default scene
	mkdir -p runs
	$(GF) simulate configs/feasibility.yaml --genome 'C*' --out runs/demo.h5 --plot runs/demo.png --overwrite

# `make test` runs on every usable core (pytest-xdist; -n auto counts the cores this process may
# use, tests/conftest.py), each test file on one worker (--dist loadfile: a module's fixtures,
# the Dask cluster among them, are built once). TEST_WORKERS=0 runs it in this process;
# TEST_ARGS adds pytest options (.ci/run: --durations).
TEST_WORKERS ?= auto
TEST_ARGS ?=
test: install ## the test suite (what CI runs), on every core
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile $(TEST_ARGS)

validate: install ## long validations: all 15,000 published values, full budgets (one process: the enumeration uses every core)
	$(PY) -m pytest -q -m slow $(TEST_ARGS)

bench: install ## speed against error (granforce bench), faithfulness and throughput
	mkdir -p runs
	$(GF) bench --n 2000 --out runs/bench.json --plot runs/bench.png --overwrite
	$(PY) benchmarks/faithfulness.py 20000 | tee runs/faithfulness.json
	$(PY) benchmarks/throughput.py 300000 | tee runs/throughput.json
	$(PY) benchmarks/targets.py | tee runs/targets.json

EXP = $(REF)/experiments
STIFF = $(EXP)/particle_stiffness
# the stages of `make reproduce`, each timed into runs/timing.json, in two phases. A cold
# compile runs on one core, so while fig4 compiles the solver, fig3 and then fig-vib (which
# compiles the vibration kernels) take the other. The searches then solve their own patterns
# (no enumeration: that is `make certify`); none needs another's output, so they run two at a
# time, each stage's output kept together (--output-sync).
EARLY = fig4 fig3 fig-vib
LATE = fig-case4 fig-case3 fig-case2 fig-case1 fig-shield fig-feasibility figS3 fig4-friction
STAGES = $(EARLY) $(LATE)

# a single stage (`make fig3`) installs first too: its commands run on $(PY)
$(STAGES) enumerate fronts report design router vibration-steps thermal thermal-enumerate friction friction-design: install

reproduce: install ## the paper and the GECCO figures into runs/ (every figure, runs/REPORT.md; no 2^23 enumeration: make certify), each stage timed in runs/timing.json
	mkdir -p runs
	@rm -f runs/.stage_times
	@$(MAKE) --no-print-directory -j2 --output-sync=target $(addprefix timed-,$(EARLY))
	@$(MAKE) --no-print-directory -j2 --output-sync=target $(addprefix timed-,$(LATE))
	@$(PY) benchmarks/stage_times.py runs/.stage_times > runs/timing.json && rm -f runs/.stage_times
	$(GF) report runs --out runs/REPORT.md --overwrite
	@echo "runs/REPORT.md written; stage times in runs/timing.json"

certify: install ## the certificates: all 2^23 patterns (make enumerate; a rerun after a kill continues it), then the certified optima, the exact fronts of Cases III-IV and make design from its table; times in runs/timing_certify.json
	mkdir -p runs
	@rm -f runs/.certify_times
	@$(MAKE) --no-print-directory timed-enumerate STAGE_TIMES=runs/.certify_times
	@$(MAKE) --no-print-directory timed-fronts STAGE_TIMES=runs/.certify_times
	@$(MAKE) --no-print-directory timed-design-steps STAGE_TIMES=runs/.certify_times
	@$(PY) benchmarks/stage_times.py runs/.certify_times > runs/timing_certify.json && rm -f runs/.certify_times
	$(GF) report runs --out runs/REPORT.md --overwrite
	@echo "runs/REPORT.md written with the certificates; stage times in runs/timing_certify.json (the heat model's enumeration is make thermal-enumerate, the router's make router)"

# one stage, its start and end appended to $(STAGE_TIMES) once it has succeeded
STAGE_TIMES ?= runs/.stage_times
timed-%:
	@t=$$(date +%s.%N); $(MAKE) --no-print-directory $* && \
	echo "$* $$t $$(date +%s.%N)" >> $(STAGE_TIMES)

# date, commit and digest of a certifying step's JSON (FILE.stamp.json), which runs/REPORT.md shows
STAMP = $(PY) -m granforce.reproduce.report stamp

report: ## rebuild runs/REPORT.md from the JSON files already in runs/
	$(GF) report runs --out runs/REPORT.md --overwrite

fig3: ## Fig. 3B-C: Hertz-law fits of the Instron compressions
	mkdir -p runs
	$(GF) fit-law $(STIFF)/softparticles.mat $(STIFF)/stiffparticles1.mat $(STIFF)/emptyparticles.mat --plot runs/fig3b.png --overwrite --json > runs/law.json
	$(GF) fit-law $(STIFF)/allstiffdata.mat --groups 1-2,3-5,6-8,9-11,12-14,15-16,17-19 --temperatures 27,35.8,42.3,52.6,61.8,66.5,75.7 --plot runs/fig3c.png --overwrite --json > runs/law_temperature.json

fig4: ## Fig. 4E: experiment against simulation
	mkdir -p runs
	$(GF) compare --experiments $(EXP) --plot runs/fig4e.png --overwrite --json > runs/compare.json

fig4-friction: ## Fig. 4E against the Instron ramp with friction (docs/experiments.md section 4; about 10 s)
	mkdir -p runs
	$(GF) compare --config configs/friction_ramp.yaml --experiments $(EXP) --plot runs/fig4e_friction.png --overwrite --json > runs/compare_friction.json

friction: ## the friction issue's numbers: fig4-friction, fit-friction with and without a modulus scale, the 1% and 2% ensembles (a few minutes)
	mkdir -p runs/friction
	$(MAKE) --no-print-directory fig4-friction
	$(GF) fit-friction configs/friction_ramp.yaml --experiments $(EXP) --json > runs/friction/fit.json
	$(GF) fit-friction configs/friction_ramp.yaml --experiments $(EXP) --scale --json > runs/friction/fit_scale.json
	$(GF) compare --config configs/friction_ensemble_1pct.yaml --experiments $(EXP) --json > runs/friction/ensemble_1pct.json
	$(GF) compare --config configs/friction_ensemble_2pct.yaml --experiments $(EXP) --json > runs/friction/ensemble_2pct.json

friction-design: ## design under friction: AFPO seeds 1-3 of configs/friction_slope.yaml at the paper's budget and of friction_slope_worst.yaml (2% polydispersity, worst of 20 draws), on quasi-static ramps, then md's check of the bests (about 30 minutes)
	mkdir -p runs/friction
	$(GF) evolve configs/friction_slope.yaml --seeds 1-3 --jobs 2 --out 'runs/friction/slope_{seed}.h5' --overwrite --json > runs/friction/evolve_slope.json
	$(GF) evolve configs/friction_slope_worst.yaml --seeds 1-3 --jobs 2 --out 'runs/friction/worst_{seed}.h5' --overwrite --json > runs/friction/evolve_worst.json
	$(PY) benchmarks/friction_design.py runs/friction > runs/friction/design_check.md

fig-feasibility fig-case1 fig-case2: fig-%: ## Figs. 4B-D, 5B-D, 5F-H: AFPO seeds 1-3 and the random search
	mkdir -p runs
	$(GF) evolve configs/$*.yaml --seeds 1-3 --jobs 3 --out 'runs/$*_{seed}.h5' --overwrite --json > runs/evolve_$*.json
	$(GF) random-search configs/$*.yaml --n 5000 --seed 1 --out runs/rs_$*.h5 --overwrite --json > runs/rs_$*.json
	$(GF) plot runs/$*_1.h5 runs/$*_2.h5 runs/$*_3.h5 runs/rs_$*.h5 --out runs/fig_$* --overwrite

fig-case3 fig-case4: fig-%: ## Figs. 6-7: bi-objective AFPO, TOPSIS picks and switch plans
	mkdir -p runs
	$(GF) evolve configs/$*.yaml --seeds 1-3 --jobs 3 --out 'runs/$*_{seed}.h5' --overwrite --json > runs/evolve_$*.json
	$(GF) plot runs/$*_1.h5 runs/$*_2.h5 runs/$*_3.h5 --out runs/fig_$* --overwrite
	$(GF) topsis runs/$*_1.h5 --weights 1,0 --json > runs/topsis_$*_1_0.json
	$(GF) topsis runs/$*_1.h5 --weights 0,1 --json > runs/topsis_$*_0_1.json
	$(GF) topsis runs/$*_1.h5 --weights 0.5,0.5 --plot runs/fig_$*_topsis.png --overwrite --json > runs/topsis_$*_0.5_0.5.json
	$(GF) switch configs/$*.yaml --run runs/$*_1.h5 --plot runs/fig_$*_switch.png --overwrite --json > runs/switch_$*.json

fig-shield: ## docs/design.md's shield, searched: AFPO seeds 1-3 of shield_power solving their own patterns, the figures (certified by make certify)
	mkdir -p runs
	$(GF) evolve configs/shield_power.yaml --seeds 1-3 --jobs 3 --out 'runs/shield_power_{seed}.h5' --overwrite --json > runs/evolve_shield_power.json
	$(PY) -m granforce.reproduce.designs runs

fronts: ## the exact fronts of Cases III and IV from the stored table of make enumerate (part of make certify)
	test -f runs/enumerate.h5 || $(MAKE) --no-print-directory enumerate
	$(GF) enumerate configs/case3.yaml --forces runs/enumerate.h5 --json > runs/enumerate_case3.json
	$(STAMP) runs/enumerate_case3.json
	$(GF) enumerate configs/case4.yaml --forces runs/enumerate.h5 --json > runs/enumerate_case4.json
	$(STAMP) runs/enumerate_case4.json

# an enumeration that was killed is continued where it stopped (FILE.progress, docs/hdf5.md)
resume_if_killed = $(if $(wildcard $(1).progress),--resume)

enumerate: ## all 2^23 patterns: certified optima of O0, O1, O2 and S12 (the long step of make certify; a rerun after a kill continues it)
	mkdir -p runs
	$(GF) enumerate configs/enumerate.yaml --out runs/enumerate.h5 --plot runs/enumerate.png --overwrite $(call resume_if_killed,runs/enumerate.h5) --max-minutes 60 --json > runs/enumerate.json
	$(STAMP) runs/enumerate.json

design: ## beyond the paper (docs/design.md): shield, shield_power, shield_damaged from the stored table; prints its time
	mkdir -p runs
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory design-steps && \
	echo "make design took $$(( $$(date +%s) - start )) s"

design-steps:
	test -f runs/enumerate.h5 || $(MAKE) --no-print-directory enumerate
	$(GF) enumerate configs/shield.yaml --forces runs/enumerate.h5 --json > runs/enumerate_shield.json
	$(GF) enumerate configs/shield_power.yaml --forces runs/enumerate.h5 --json > runs/enumerate_shield_power.json
	$(GF) enumerate configs/shield_damaged.yaml --forces runs/enumerate.h5 --json > runs/enumerate_shield_damaged.json
	$(STAMP) runs/enumerate_shield.json runs/enumerate_shield_power.json runs/enumerate_shield_damaged.json
	$(GF) evolve configs/shield_power.yaml --seeds 1-3 --jobs 3 --out 'runs/shield_power_{seed}.h5' --overwrite --forces runs/enumerate.h5 --json > runs/evolve_shield_power.json
	$(PY) -m granforce.reproduce.designs runs
	$(GF) report runs --out runs/REPORT.md --overwrite

router: ## the router's exact front: two load cases with point loads, all 2^23 patterns each (long; a rerun after a kill continues it)
	mkdir -p runs
	$(GF) enumerate configs/router.yaml --out runs/enumerate_router.h5 --overwrite $(call resume_if_killed,runs/enumerate_router.h5) --max-minutes 120 --json > runs/enumerate_router.json
	$(STAMP) runs/enumerate_router.json

.PHONY: gradient-compare
gradient-compare: install ## docs/design.md "Gradient design": --algorithm gradient against AFPO at equal evaluations, seeds 1-5, on the paper's scene (and AFPO at the paper's budgets) and a 410-disk lattice (about 15 min; run files kept in runs/gradient_compare/, a rerun reads them)
	mkdir -p runs
	$(PY) benchmarks/gradient_compare.py --out runs/gradient_compare --figure docs/img/gradient_compare.png --large --paper-budget

.PHONY: gates-welch
gates-welch: install ## docs/gates.md: Welch et al. 2025's static gates, every gate x condition, AFPO and the gradient design at 2,000 designs a seed (seeds 1-5) beside their 30 seeds (run files kept in runs/gates_welch/, a rerun reads them)
	mkdir -p runs
	$(PY) benchmarks/gates_welch.py --out runs/gates_welch --jobs 2 --figure docs/img/gates_welch.png

.PHONY: gates-certify
gates-certify: install ## docs/gates.md "Gates on the paper's scene, certified": all 2^23 patterns in the press cases of configs/gates_paper.yaml (3 solved, 01 read off 10), the md-certified best AND, OR, XOR, NAND, NOR, XNOR by margin at every bottom disk, AFPO and the gradient design seeds 1-5 to each, over the mirror-symmetric patterns too where the optimum is symmetric, at 10x the budget where no seed reaches it (74 min of solves on 2 cores, measured 2026-12-24, plus about 30 min of searches on one core; not in make reproduce; a rerun after a kill continues it)
	mkdir -p runs/gates_certify
	$(PY) -m granforce.pipeline.gates_certify configs/gates_paper.yaml --out runs/gates_certify $(call resume_if_killed,runs/gates_certify/enumerate.h5) --max-minutes 300

.PHONY: gradient-success
gradient-success: install ## docs/design.md "Gradient design": the success table in the manner of Rocks et al., 50 random (press, target) pairs of the 105-disk lattice, gradient and AFPO at 100 evaluations (about 10 min)
	mkdir -p runs
	$(PY) benchmarks/gradient_success.py --sizes 105 --pairs 50 --budget 100 --out runs/gradient_success.json

.PHONY: design-scale
design-scale: install ## docs/design.md "Gradient design at scale": gradient against AFPO at B = 400 on a 410-disk lattice (shield, router; seeds 1-5) the success table of random (source, target) pairs at 105, 410 and 1,007 disks (50 each), gradient and AFPO at 100 evaluations, and the shield and router on a 1,000-disk pack scene at B = 100, seeds 1-5 (about 6 hours on one core, four and a half of them the pack scene's 20 runs; run files kept in runs/design_scale/, a rerun reads them)
	mkdir -p runs
	$(PY) benchmarks/design_scale.py --parts compare --seeds 1-5 --out runs/design_scale --figure docs/img/design_scale.png
	$(PY) benchmarks/design_scale.py --parts success --out runs/design_scale --sizes 105,410 --pairs 50 --afpo
	$(PY) benchmarks/design_scale.py --parts success --out runs/design_scale --sizes 1007 --pairs 50 --afpo
	$(PY) benchmarks/design_scale.py --parts pack --out runs/design_scale --pack-seeds 1-5 --pack-budget 100 --pack-figure docs/img/design_pack.png

THERMAL_RUNS = runs/thermal
ALL_STIFF = 11111111111111111111111
thermal: ## the heat model (docs/thermal.md): C* held, ESI S1 at three powers, Case III's switch, a fit of a log (about 40 s)
	mkdir -p $(THERMAL_RUNS)
	$(GF) thermal configs/feasibility.yaml --genome 'C*' --plot $(THERMAL_RUNS)/hold_cstar.png --overwrite --json > $(THERMAL_RUNS)/hold_cstar.json
	$(GF) thermal configs/feasibility.yaml --genome $(ALL_STIFF) --heat 7,8,11,13,16,17 --power 2,3.5,5 --seconds 900 --plot $(THERMAL_RUNS)/s1.png --overwrite > $(THERMAL_RUNS)/s1.txt
	$(PY) benchmarks/thermal_s1.py > $(THERMAL_RUNS)/s1.json
	$(PY) benchmarks/thermal_switch.py > $(THERMAL_RUNS)/switch.json
	$(GF) thermal configs/feasibility.yaml --genome $(ALL_STIFF) --heat 12 --power 3.5 --seconds 900 --log $(THERMAL_RUNS)/one_particle.csv --overwrite > /dev/null
	$(GF) fit-thermal $(THERMAL_RUNS)/one_particle.csv --config configs/feasibility.yaml --genome $(ALL_STIFF) --fit loss_W_per_K,heat_capacity_J_per_K,latent_J --plot $(THERMAL_RUNS)/fit.png --overwrite --json > $(THERMAL_RUNS)/fit.json

thermal-enumerate: ## every 2^23 pattern held or not, and the shield's exact front in watts (about 12 min; a rerun after a kill continues it)
	mkdir -p runs
	$(GF) enumerate configs/shield_power_W.yaml --out runs/shield_power_W.h5 --overwrite $(call resume_if_killed,runs/shield_power_W.h5) --max-minutes 60 --json > runs/shield_power_W.json

figS3: ## ESI S3: quasi-static load sweep of C*
	mkdir -p runs
	$(GF) simulate configs/sweep.yaml --genome 'C*' --out runs/sweep.h5 --plot runs/figS3.png --overwrite --json > runs/sweep.json

clean: ## remove the outputs in runs/ (the virtual environment stays)
	rm -rf runs/*.h5 runs/*.png runs/*.progress .pytest_cache .numba_cache

distclean: clean ## also remove ./.venv
	rm -rf $(VENV) .installed-*

# The vibration scene (docs/vibration.md). Designs nand_s1 and nand_s3 of
# ../shared/reference/gecco2023/configs.csv (inputs there are 0-based; here 1..N).
NAND_S1 = 9.1 6.1 6.8 2.3 7.2 9.5 8.5 7.3 1.4 6.6 6.5 6.2 7.9 8.1 1.6 7.4 4.3 3.8 3.9 8.1 9.4 5.8 4.9 3.1 9.4 8.2 6.3 7.2 5.9 8.3
NAND_S3 = 5.7 8.3 1.4 8.3 4.7 9.2 9.3 6.5 2.7 6.7 3.7 4.3 5.1 9.2 5.6 1.2 3.8 5 4.1 6.4 7 2 6 9.5 5.3 5.3 9.5 7.2 5.2 8.5

fig-vib: ## GECCO 2023 Fig. 7 (both frequency sweeps by md), Fig. 8 (packing by gain) and a short NAND search re-checked by md
	mkdir -p runs
	$(GF) vibrate configs/nand.yaml --stiffness "$(NAND_S1)" --inputs 30,3 --omegas 1:54 --method md --plot runs/fig7_s1_md.png --overwrite --json > runs/vib_s1_md.json
	$(GF) vibrate configs/nand.yaml --stiffness "$(NAND_S3)" --inputs 6,25 --omegas 1:54 --method md --plot runs/fig7_s3_md.png --overwrite --json > runs/vib_s3_md.json
	$(GF) vibrate configs/nand.yaml --stiffness "$(NAND_S1)" --inputs 30,3 --outputs all --plot runs/fig8_s1.png --overwrite --json > runs/vib_s1_outputs.json
	$(GF) evolve configs/nand.yaml --seed 1 --generations 50 --threads 1 --out runs/vib_nand_short.h5 --overwrite --json > runs/evolve_vib_nand_short.json
	$(GF) vibrate configs/nand.yaml --run runs/vib_nand_short.h5 --method md --json > runs/vib_nand_short_md.json

vibration: install ## the full vibration searches (docs/vibration.md): AFPO seeds 1-5 as the authors, and 100 times their budget; prints its time
	mkdir -p runs/vib
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory vibration-steps && \
	echo "make vibration took $$(( $$(date +%s) - start )) s"

vibration-steps:
	$(GF) evolve configs/nand.yaml --seeds 1-5 --jobs 2 --threads 1 --out 'runs/vib/nand_{seed}.h5' --overwrite --json > runs/vib/evolve_nand.json
	$(GF) evolve configs/poly.yaml --seeds 1-5 --jobs 2 --threads 1 --out 'runs/vib/poly_{seed}.h5' --overwrite --json > runs/vib/evolve_poly.json
	$(GF) evolve configs/nand.yaml --seeds 11-12 --population 500 --generations 2500 --jobs 2 --threads 1 --out 'runs/vib/nand_big_{seed}.h5' --overwrite --json > runs/vib/evolve_nand_big.json
	$(GF) evolve configs/poly.yaml --seeds 11-12 --population 500 --generations 2500 --jobs 2 --threads 1 --out 'runs/vib/poly_big_{seed}.h5' --overwrite --json > runs/vib/evolve_poly_big.json
	for f in runs/vib/nand_1 runs/vib/nand_2 runs/vib/nand_3 runs/vib/nand_4 runs/vib/nand_5 runs/vib/nand_big_11 runs/vib/nand_big_12; do \
	  $(GF) vibrate configs/nand.yaml --run $$f.h5 --method md --json > $$f.md.json || exit 1; done
	for f in runs/vib/poly_1 runs/vib/poly_2 runs/vib/poly_3 runs/vib/poly_4 runs/vib/poly_5 runs/vib/poly_big_11 runs/vib/poly_big_12; do \
	  $(GF) vibrate configs/poly.yaml --run $$f.h5 --method md --omegas 10:20:10 --json > $$f.md.json || exit 1; done
