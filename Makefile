# The two set-up commands for a fresh machine: `make demo` and `make test`.
# Each creates or reuses .venv and installs everything itself. torch==2.13.0 is installed first so
# that pip takes the CPU build on disk instead of downloading a multi-GB CUDA build.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
MKDOCS := NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs

.PHONY: demo test docs lint bench bench-quick bench-rollout walker-assets push-assets clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m soppi_gym.demo

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(MKDOCS) build --strict -d build/site
	OMP_NUM_THREADS=1 $(PY) -m pytest -q -n 2

# the docs site (mkdocs.yml, docs/): --strict fails on a broken link, a missing page or an unreadable docstring.
# (No --quiet: it hides the warnings that --strict counts, and the build passes.) Preview: .venv/bin/mkdocs serve
docs: $(STAMP)
	$(MKDOCS) build --strict -d site

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench-quick: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) benchmarks/control_step.py --quick

bench: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) benchmarks/control_step.py

bench-rollout: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) benchmarks/rollout.py

# the walker task's shipped files: the PPO reference gait (~14 min on 2 cores) and the learned model (~2 min)
# install=true: replace the shipped reference gait (assets/reference/walker2d/, a pickle-free export)
walker-assets: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m soppi_gym.train_reference env=walker2d progress=false install=true
	OMP_NUM_THREADS=1 $(PY) -m soppi_gym.train_dynamics env=walker2d \
	    policy=soppi_gym/assets/reference/walker2d policy_noise=0.3 num_steps=40000 \
	    random_steps=10000 epochs=20 progress=false out=soppi_gym/assets/dynamics/walker2d.pt \
	    hydra.run.dir=logs/train_dynamics/walker2d_shipped
	cp logs/train_dynamics/walker2d_shipped/train_result.json soppi_gym/assets/dynamics/walker2d_train_result.json

push-assets: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m soppi_gym.train_dynamics env=panda_push 'env.kwargs={random_start:true}' \
	    num_steps=12000 workers=2 action_smoothing=0.0 history=2 epochs=60 batch_size=128 progress=false \
	    out=soppi_gym/assets/dynamics/panda_push.pt hydra.run.dir=logs/train_dynamics/panda_push_shipped
	cp logs/train_dynamics/panda_push_shipped/train_result.json soppi_gym/assets/dynamics/panda_push_train_result.json

clean:
	rm -rf $(VENV) outputs site build/site
