# The two commands of the README's quick start. Both install the system packages first
# (scripts/install-deps.sh: libopenblas-dev and libgfortran, via apt-get, only if missing).

CARGO ?= cargo
PLAYSAFE := target/release/playsafe

.PHONY: demo test deps lint datasets operator-model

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

SCENARIOS := point-mass rigid-object rigid-object-wide rigid-object-maze quadrotor-2d corridors car-sbend car-wide car-heading point-mass-velocity rigid-object-velocity quadrotor-velocity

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

## Regenerates the operator-model datasets: one simulated player (playsafe bot) plays
## OPERATOR_EPISODES episodes of every scenario through the game server at 20× real time.
## The player reacts to wall-clock message timing, so the files differ from run to run.
OPERATOR_EPISODES ?= 8
# Not car-heading: the game serves box Inits only, not one over a heading (DESIGN.md §2.2); not
# the *-velocity scenarios: their planner data covers them. Not corridors: its 67 s
# episodes would double the demo test's time in a debug build (the
# operator model does reach its goal, in 66.9–67.6 s: datasets/README.md).
OPERATOR_SCENARIOS := point-mass rigid-object rigid-object-wide rigid-object-maze quadrotor-2d car-sbend car-wide
operator-model:
	$(CARGO) build --release --locked -p playsafe-cli
	@for s in $(OPERATOR_SCENARIOS); do \
	  tmp=$$(mktemp -d); \
	  $(PLAYSAFE) bot --serve --scenario $$s --episodes $(OPERATOR_EPISODES) --speed 20 --seed 1 --dataset $$tmp || exit 1; \
	  mkdir -p datasets/$$s/operator-model; \
	  mv $$tmp/operator-model/*.mcap datasets/$$s/operator-model/operator-model.mcap; \
	  rm -rf $$tmp; \
	done
