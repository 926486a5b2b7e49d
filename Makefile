# Two commands do all the set-up on a fresh machine:
#   make train   -- create .venv, install, start the default training run
#   make test    -- create .venv, install, run the whole test suite
VENV   ?= .venv
PYTHON ?= python3
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: install train test bench clean system-deps mutation

system-deps:
	@bash scripts/install_system_deps.sh

$(STAMP): pyproject.toml requirements.lock
	@$(MAKE) --no-print-directory system-deps
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c requirements.lock -e '.[test]'
	@bash scripts/link_ros_python.sh $(VENV)
	touch $(STAMP)

install: $(STAMP)

train: install
	$(VENV)/bin/wildwalk train $(ARGS)

test: install
	$(PY) -m pytest $(ARGS)

bench: install
	$(VENV)/bin/wildwalk bench $(ARGS)

clean:
	rm -rf $(VENV) *.egg-info

# Mutation score of the reward, estimator, learner losses, replay, validation and safety modules (not part of CI):
# writes docs/mutation.md. Slow: minutes to hours, niced, one module at a time.
mutation: install
	$(PY) -m pip install --quiet -c requirements.lock -e '.[mutation]'
	$(PY) scripts/mutation.py $(ARGS)
