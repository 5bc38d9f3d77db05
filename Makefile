# The two commands of the README's quick start. Both install the system packages first
# (scripts/install-deps.sh: libopenblas-dev and libgfortran, via apt-get, only if missing).

CARGO ?= cargo
PLAYSAFE := target/release/playsafe

.PHONY: demo test deps lint datasets

deps:
	@bash scripts/install-deps.sh

## The main job on the shipped data: certify every scenario from its shipped datasets and
## write certificates/<scenario>.cert.json.
demo: deps
	$(CARGO) build --release --locked -p playsafe-cli
	$(PLAYSAFE) demo

## All tests of the workspace, with a one-line summary at the end.
test: deps
	@CARGO=$(CARGO) bash scripts/test.sh

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings

SCENARIOS := point-mass rigid-object rigid-object-wide rigid-object-maze quadrotor-2d

## Regenerates the shipped datasets: the planner's (a 3×3 grid over Init per scenario) and
## the example recordings from input files (byte-identical output).
datasets:
	$(CARGO) build --release --locked -p playsafe-cli
	$(PLAYSAFE) simulate --scenario rigid-object --input-kind core --name steer.py --force \
	  --input datasets/rigid-object/external/inputs/steer-below.csv \
	  --out datasets/rigid-object/external/steer-below.mcap
	$(PLAYSAFE) simulate --scenario point-mass --input-kind plant --name steer.py --force \
	  --input datasets/point-mass/external/inputs/steer-below.csv \
	  --out datasets/point-mass/external/steer-below.mcap
	$(PLAYSAFE) simulate --scenario quadrotor-2d --input-kind core --name steer.py --force \
	  --input datasets/quadrotor-2d/external/inputs/steer-below.csv \
	  --out datasets/quadrotor-2d/external/steer-below.mcap
	@for s in $(SCENARIOS); do \
	  echo "$(PLAYSAFE) plan --scenario $$s --grid 3 --force --out datasets/$$s/planner/$$s.mcap"; \
	  $(PLAYSAFE) plan --scenario $$s --grid 3 --force --out datasets/$$s/planner/$$s.mcap || exit 1; \
	done
