# uniexo: the two commands a newcomer runs are `make repro` and `make test` (see README.md).
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
export PATH := $(abspath $(BIN)):$(PATH)
export MUJOCO_GL ?= disable

include mk/team.mk

.PHONY: help install repro lint test test-fast ui metrics clean-artifacts deploy

help:
	@echo "make repro   - set up .venv, run the default (smoke) pipeline with dvc repro, print its summary"
	@echo "make test    - set up .venv and run the test suite (includes a smoke dvc repro)"
	@echo "make lint    - ruff (120 columns, import order, formatting)"
	@echo "make ui      - MLflow dashboard on http://127.0.0.1:5000"

$(STAMP): pyproject.toml deploy/pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[test,team]" -e ./deploy
	touch $(STAMP)

install: $(STAMP)

repro: $(STAMP)
	test -d .dvc || $(BIN)/dvc init -q
	@since=$$(date +%s) && echo "$(BIN)/dvc repro" && $(BIN)/dvc repro && $(BIN)/uniexo summary --since $$since

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: $(STAMP) lint
	$(BIN)/python -m pytest -n 2 --dist loadgroup  # the smoke repro (one xdist group) beside the other tests

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

metrics: $(STAMP)
	$(BIN)/dvc metrics show

ui: $(STAMP)
	@case "$${MLFLOW_TRACKING_URI:-}" in \
	  http://*|https://*) echo "MLFLOW_TRACKING_URI points at a tracking server: open $$MLFLOW_TRACKING_URI in a browser";; \
	  *) echo "runs: http://127.0.0.1:5000/#/experiments/1/runs?workflowType=machine_learning&viewStateShareKey=uniexo-training"; \
	     $(BIN)/mlflow ui --backend-store-uri "$${MLFLOW_TRACKING_URI:-sqlite:///$(CURDIR)/mlflow.db}" --host 127.0.0.1 --port 5000 --workers 1;; \
	esac

# Flash the exoskeleton controller onto the Pi: make deploy HOST=pi5 [BUNDLE=dir|models:/uniexo-exo-controller/N]
# [DEVICE=device.yaml] [DRY=1]. User and key come from UNIEXO_PI_USER / UNIEXO_PI_KEY (never stored in the repo).
deploy: $(STAMP)
	@test -n "$(HOST)" || { echo "usage: make deploy HOST=<pi host> [BUNDLE=...] [DRY=1]"; exit 2; }
	$(BIN)/uniexo deploy $(or $(BUNDLE),artifacts/export/bundle) --host $(HOST) $(if $(DEVICE),--device-config $(DEVICE)) $(if $(DRY),--dry-run)

clean-artifacts:
	rm -rf artifacts
