# Team scale (docs/team.md): a shared DVC remote on S3 and an MLflow tracking server.
# Included by the Makefile. Credentials come from the environment only (AWS_ACCESS_KEY_ID,
# AWS_SECRET_ACCESS_KEY); nothing here writes them anywhere.
#
#   make team-servers-up          # PostgreSQL + S3 (moto) + MLflow on 127.0.0.1, for trying it out
#   eval "$(make -s team-env)"    # point this shell at them
#   make dvc-remote push          # configure the remote (.dvc/config.local) and push the cache
#   make team-servers-down

BIN              ?= .venv/bin
TEAM_DIR         ?= /tmp/uniexo-team-$(shell id -u)
DVC_REMOTE       ?= team
DVC_REMOTE_URL   ?= $(or $(UNIEXO_DVC_REMOTE_URL),s3://uniexo/dvc)
S3_ENDPOINT      ?= $(UNIEXO_S3_ENDPOINT)
MLFLOW_HOST      ?= 127.0.0.1
MLFLOW_PORT      ?= 5000
MLFLOW_BACKEND_STORE_URI     ?= sqlite:///$(CURDIR)/mlflow.db
MLFLOW_ARTIFACTS_DESTINATION ?= $(CURDIR)/mlartifacts

.PHONY: team-servers-up team-servers-down team-servers-status team-env dvc-remote push pull tracking-server relog test-team

team-servers-up:
	$(BIN)/python scripts/team/servers.py start --dir $(TEAM_DIR) --mlflow-port $(MLFLOW_PORT)

team-servers-down:
	$(BIN)/python scripts/team/servers.py stop --dir $(TEAM_DIR)

team-servers-status:
	$(BIN)/python scripts/team/servers.py status --dir $(TEAM_DIR)

team-env:
	@$(BIN)/python scripts/team/servers.py env --dir $(TEAM_DIR)

# The remote's URL and endpoint go to .dvc/config.local (git-ignored), so every member can point
# at their own endpoint; drop --local on the `add` to share the URL through git instead.
dvc-remote:
	$(BIN)/dvc remote add --local --force --default $(DVC_REMOTE) $(DVC_REMOTE_URL)
	$(if $(S3_ENDPOINT),$(BIN)/dvc remote modify --local $(DVC_REMOTE) endpointurl $(S3_ENDPOINT),@echo "no S3_ENDPOINT: using AWS S3")

push:
	$(BIN)/dvc push

pull:
	$(BIN)/dvc pull
	$(BIN)/dvc status

# A tracking server in the foreground. Defaults keep it on one machine (sqlite + a folder); for the
# team set MLFLOW_BACKEND_STORE_URI=postgresql+psycopg2://... and MLFLOW_ARTIFACTS_DESTINATION=s3://...
# (with AWS_* and, for a non-AWS store, MLFLOW_S3_ENDPOINT_URL in the server's environment).
tracking-server:
	MLFLOW_SERVER_ENABLE_JOB_EXECUTION=$${MLFLOW_SERVER_ENABLE_JOB_EXECUTION:-false} \
	$(BIN)/mlflow server --backend-store-uri "$(MLFLOW_BACKEND_STORE_URI)" \
	  --artifacts-destination "$(MLFLOW_ARTIFACTS_DESTINATION)" \
	  --host $(MLFLOW_HOST) --port $(MLFLOW_PORT) --workers 1

relog:
	$(BIN)/python -m uniexo.cli relog

test-team:
	$(BIN)/python -m pytest tests/team tests/test_tracking.py
