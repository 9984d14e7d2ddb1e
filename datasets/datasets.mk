# The bundled datasets (datasets/README.md), one rule per file: the rule's command IS how the
# file was made. Included by the top-level Makefile; `make datasets` rebuilds every file from
# its seed and checks the bytes against datasets/SHA256SUMS.
#
# Flights: `spinid simulate` (closed loop, truth plant, sensor noise, NMPC + INDI), logs
# written with --compress (zstd MCAP chunks / bz2 ROS 1 chunks). Seeds: 100 x prototype
# (I=1, II=2, III=3) + 10 x speed [m/s] (hover: + 0). Hover 20 s; lemniscates ramp
# (max(2 s, v / 1 m/s^2)) + 4 s at speed. Bench CSVs: `spinid simulate-bench` of the
# prototype-II rotors (the three prototypes share their hardware), seeds 901-903.
# Truth files: datasets/make_truth.py.

DATASETS ?= datasets
SIMULATE = $(BIN)/spinid simulate --compress
BENCH = $(BIN)/spinid simulate-bench

DATASET_FILES := \
  $(DATASETS)/fit/I/hover.mcap \
  $(DATASETS)/fit/I/lemniscate_2mps.mcap \
  $(DATASETS)/fit/I/lemniscate_3mps.mcap \
  $(DATASETS)/fit/I/lemniscate_4mps.mcap \
  $(DATASETS)/fit/I/lemniscate_5mps.mcap \
  $(DATASETS)/fit/II/hover.mcap \
  $(DATASETS)/fit/II/lemniscate_2mps.mcap \
  $(DATASETS)/fit/II/lemniscate_3mps.mcap \
  $(DATASETS)/fit/II/lemniscate_4mps.mcap \
  $(DATASETS)/fit/II/lemniscate_5mps.mcap \
  $(DATASETS)/fit/III/hover.mcap \
  $(DATASETS)/fit/III/lemniscate_2mps.mcap \
  $(DATASETS)/fit/III/lemniscate_3mps.mcap \
  $(DATASETS)/fit/III/lemniscate_4mps.mcap \
  $(DATASETS)/fit/III/lemniscate_5mps.mcap \
  $(DATASETS)/heldout/I/lemniscate_3.5mps.mcap \
  $(DATASETS)/heldout/II/lemniscate_2.5mps.mcap \
  $(DATASETS)/heldout/II/lemniscate_3.5mps.mcap \
  $(DATASETS)/heldout/II/lemniscate_4.5mps.mcap \
  $(DATASETS)/heldout/III/lemniscate_3.5mps.mcap \
  $(DATASETS)/ros1/II/lemniscate_3mps.bag \
  $(DATASETS)/ros1/II/lemniscate_5mps.bag \
  $(DATASETS)/bench/rotor_1.csv \
  $(DATASETS)/bench/rotor_2.csv \
  $(DATASETS)/bench/rotor_3.csv \
  $(DATASETS)/truth/prototype_I.toml \
  $(DATASETS)/truth/prototype_II.toml \
  $(DATASETS)/truth/prototype_III.toml

$(DATASETS)/fit/I/hover.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe I --trajectory hover --duration 20 --seed 100 -o $@

$(DATASETS)/fit/I/lemniscate_2mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe I --trajectory lemniscate --speed 2 --duration 6 --seed 120 -o $@

$(DATASETS)/fit/I/lemniscate_3mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe I --trajectory lemniscate --speed 3 --duration 7 --seed 130 -o $@

$(DATASETS)/fit/I/lemniscate_4mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe I --trajectory lemniscate --speed 4 --duration 8 --seed 140 -o $@

$(DATASETS)/fit/I/lemniscate_5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe I --trajectory lemniscate --speed 5 --duration 9 --seed 150 -o $@

$(DATASETS)/fit/II/hover.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory hover --duration 20 --seed 200 -o $@

$(DATASETS)/fit/II/lemniscate_2mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 2 --duration 6 --seed 220 -o $@

$(DATASETS)/fit/II/lemniscate_3mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 3 --duration 7 --seed 230 -o $@

$(DATASETS)/fit/II/lemniscate_4mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 4 --duration 8 --seed 240 -o $@

$(DATASETS)/fit/II/lemniscate_5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 5 --duration 9 --seed 250 -o $@

$(DATASETS)/fit/III/hover.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe III --trajectory hover --duration 20 --seed 300 -o $@

$(DATASETS)/fit/III/lemniscate_2mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe III --trajectory lemniscate --speed 2 --duration 6 --seed 320 -o $@

$(DATASETS)/fit/III/lemniscate_3mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe III --trajectory lemniscate --speed 3 --duration 7 --seed 330 -o $@

$(DATASETS)/fit/III/lemniscate_4mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe III --trajectory lemniscate --speed 4 --duration 8 --seed 340 -o $@

$(DATASETS)/fit/III/lemniscate_5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe III --trajectory lemniscate --speed 5 --duration 9 --seed 350 -o $@

$(DATASETS)/heldout/I/lemniscate_3.5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe I --trajectory lemniscate --speed 3.5 --duration 7.5 --seed 135 -o $@

$(DATASETS)/heldout/II/lemniscate_2.5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 2.5 --duration 6.5 --seed 225 -o $@

$(DATASETS)/heldout/II/lemniscate_3.5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 3.5 --duration 7.5 --seed 235 -o $@

$(DATASETS)/heldout/II/lemniscate_4.5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 4.5 --duration 8.5 --seed 245 -o $@

$(DATASETS)/heldout/III/lemniscate_3.5mps.mcap:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe III --trajectory lemniscate --speed 3.5 --duration 7.5 --seed 335 -o $@

$(DATASETS)/ros1/II/lemniscate_3mps.bag:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 3 --duration 7 --seed 230 -o $@

$(DATASETS)/ros1/II/lemniscate_5mps.bag:
	@mkdir -p $(@D)
	$(SIMULATE) --airframe II --trajectory lemniscate --speed 5 --duration 9 --seed 250 -o $@

$(DATASETS)/bench/rotor_1.csv:
	@mkdir -p $(@D)
	$(BENCH) --airframe II --rotor 1 --seed 901 -o $@

$(DATASETS)/bench/rotor_2.csv:
	@mkdir -p $(@D)
	$(BENCH) --airframe II --rotor 2 --seed 902 -o $@

$(DATASETS)/bench/rotor_3.csv:
	@mkdir -p $(@D)
	$(BENCH) --airframe II --rotor 3 --seed 903 -o $@

$(DATASETS)/truth/prototype_I.toml: datasets/make_truth.py
	$(BIN)/python datasets/make_truth.py $(@D) I

$(DATASETS)/truth/prototype_II.toml: datasets/make_truth.py
	$(BIN)/python datasets/make_truth.py $(@D) II

$(DATASETS)/truth/prototype_III.toml: datasets/make_truth.py
	$(BIN)/python datasets/make_truth.py $(@D) III
