# igx_lite: `make test` runs every test; `make reproduce` runs the main job.
# Both create the virtual environment .venv from environment.txt first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Budgets: notebooks read IGX_BUDGET (smoke, class or full; full by default) through igx_lite.course.budgets, and
# IGX_SMOKE=1 means smoke: tiny budgets under test. The committed notebooks are the instructor
# edition (solutions in the exercise cells); `make student` writes the student edition into $(STUDENT).
NBVAL := --nbval-lax --nbval-current-env

.PHONY: venv test test-fast notebooks readme lab student solutions grade site reproduce bench clean
STUDENT ?= student

# The JupyterHub test (tests/test_hub.py) needs the hub's proxy, configurable-http-proxy, from npm: installed with
# `npm ci` from tests/hub/package-lock.json (the exact versions) into .venv/hub-proxy, and only where npm is
# (without Node.js the test is skipped). Nothing is downloaded when the tests run.
NPM := $(shell command -v npm 2>/dev/null)
HUB_PROXY := $(VENV)/hub-proxy/node_modules/.bin/configurable-http-proxy
NODE_TOOLS := $(if $(NPM),$(HUB_PROXY))

venv: $(STAMP) $(NODE_TOOLS)

$(STAMP): environment.txt pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	touch $(STAMP)

# Order-only on the stamp: the virtual environment is made first (a .venv holding only hub-proxy/ would stop
# `test -d` above from making it).
$(HUB_PROXY): tests/hub/package.json tests/hub/package-lock.json | $(STAMP)
	rm -rf $(VENV)/hub-proxy && mkdir -p $(VENV)/hub-proxy
	cp tests/hub/package.json tests/hub/package-lock.json $(VENV)/hub-proxy/
	cd $(VENV)/hub-proxy && npm ci --no-audit --no-fund --no-update-notifier --loglevel=error
	touch $@

test: $(STAMP) $(NODE_TOOLS)
	IGX_SMOKE=1 IGX_BUDGET=smoke MPLBACKEND=Agg $(BIN)/python -m pytest tests notebooks $(NBVAL)

test-fast: $(STAMP)
	$(BIN)/python -m pytest tests -q

# Re-execute every notebook in full mode (IGX_SMOKE unset; MPLBACKEND unset, so figures are drawn inline
# and kept) and store its outputs in place; then the computed blocks of docs/results.md from data/.
notebooks: $(STAMP)
	cd notebooks && for nb in *.ipynb; do \
		env -u IGX_SMOKE -u IGX_BUDGET -u MPLBACKEND ../$(BIN)/jupyter nbconvert --to notebook --execute --inplace \
			--ExecutePreprocessor.timeout=3600 "$$nb" || exit 1; \
	done
	$(MAKE) readme

# The computed blocks of docs/results.md (experiments 4, 5 and 6) from data/: run it after committing new runs.
readme: $(STAMP)
	$(BIN)/python -c "from igx_lite.experiments import exp4_report, exp5, exp6; \
		exp4_report.write_readme_block('docs/results.md', 'data'); \
		exp4_report.write_readme_block('docs/results.md', 'data', exp5.README_START, exp5.README_END, exp5.readme_block); \
		exp4_report.write_readme_block('docs/results.md', 'data', exp6.README_START, exp6.README_END, exp6.readme_block)"
	$(BIN)/python -c "from igx_lite.course import schedule; schedule.write_course_block('docs/course.md'); \
		schedule.write_hub_block('docs/teaching.md')"

# As root (a container) JupyterLab refuses to start without --allow-root.
lab: $(STAMP)
	$(BIN)/jupyter lab notebooks/ $(if $(filter 0,$(shell id -u)),--allow-root,)

# The student edition (nbgrader generate_assignment): every solution replaced by `raise NotImplementedError`, the
# check cells read-only, no outputs. tests/test_student_edition.py runs it with nothing filled in.
student: $(STAMP)
	$(BIN)/python -m igx_lite student --out $(STUDENT)

# The solutions release, to hand out after the deadline: solutions, the worked answers after each exercise and the
# model answers, without hidden tests or rubrics.
SOLUTIONS ?= solutions
solutions: $(STAMP)
	$(BIN)/python -m igx_lite student --solutions --out $(SOLUTIONS)

# Grade a class: SUBMISSIONS/<student>/*.ipynb through nbgrader (autograde, feedback) into $(GRADING)/grades.csv.
GRADING ?= grading
grade: $(STAMP)
	@test -n "$(SUBMISSIONS)" || { echo "make grade SUBMISSIONS=folder (one folder per student, holding notebooks)"; exit 2; }
	$(BIN)/python -m igx_lite grade "$(SUBMISSIONS)" --out $(GRADING)

# The course's website from the committed notebooks and docs/ (Sphinx, MyST-NB, Furo; offline): open site/index.html.
SITE ?= site
site: $(STAMP)
	$(BIN)/python -m igx_lite site --out $(SITE)

reproduce: $(STAMP)
	$(BIN)/python -m igx_lite reproduce
	$(BIN)/python -m igx_lite reproduce exp1 --preset live

bench: $(STAMP)
	$(BIN)/python -m igx_lite bench env

clean:
	rm -rf $(VENV) .pytest_cache
