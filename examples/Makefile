# The pouring example, end to end: learn -> compose -> rollout -> Rerun.
#
#   make -C examples                 # everything, into examples/out/
#   make -C examples OUT=/tmp/pour   # somewhere else
#
# Every target is a file with its real prerequisites, so `make` rebuilds only what
# changed (edit pour_new_cup.toml: only the composition and its outputs are redone;
# `make -q` says whether anything is out of date). The creation times stored in the
# library are pinned (SOURCE_DATE_EPOCH) so that a rebuild gives the same content.
SOURCE_DATE_EPOCH ?= 1765584000
export SOURCE_DATE_EPOCH
DMPCTL ?= dmpctl
OUT ?= out
SAMPLES ?= ../sample_data
LIB := $(OUT)/primitives.h5
DEMO := $(SAMPLES)/pour.csv

.PHONY: all learn compose rollout rrd clean

all: learn compose rollout rrd

# learn: cut the long demonstration at its rests into pour.1 ... pour.6 and store the
# task `pour` that sequences them (one library write; a new file replaces the old one
# only when everything succeeded).
learn: $(LIB)
$(LIB): $(DEMO) Makefile | $(OUT)
	rm -f $@.new
	$(DMPCTL) learn --library $@.new $(DEMO) --segment auto --name pour --tag pour --json > $(OUT)/learn.json
	mv $@.new $@ && rm -f $@.new.lock

# compose: the stored task (it reproduces the demonstration) and the new cup's task
# (the same primitives, new goals for the lift and the tilt), with their summaries
# (the largest jumps in position, velocity and acceleration at each hand-over).
compose: $(OUT)/pour.csv $(OUT)/pour_new_cup.csv $(OUT)/pour_new_cup.json
$(OUT)/pour.csv: $(LIB)
	$(DMPCTL) compose --library $(LIB) pour -o $@
$(OUT)/pour_new_cup.csv: pour_new_cup.toml $(LIB)
	$(DMPCTL) compose --library $(LIB) pour_new_cup.toml -o $@
$(OUT)/pour_new_cup.json: pour_new_cup.toml $(LIB)
	$(DMPCTL) compose --library $(LIB) pour_new_cup.toml --json > $@.tmp && mv $@.tmp $@

# rollout: one primitive on its own, the tilt toward the new cup.
rollout: $(OUT)/tilt_new_cup.csv
$(OUT)/tilt_new_cup.csv: $(LIB)
	$(DMPCTL) rollout --library $(LIB) pour.4 --start panda_joint1=-0.25 \
		--goal panda_joint1=-0.25,panda_joint7=2.6 --tau 1.2 -o $@

# rrd: the new cup's trajectory over the demonstration, for the Rerun viewer
# (`rerun out/pour_new_cup.rrd`).
rrd: $(OUT)/pour_new_cup.rrd
$(OUT)/pour_new_cup.rrd: pour_new_cup.toml $(LIB) $(DEMO)
	$(DMPCTL) compose --library $(LIB) pour_new_cup.toml --rrd $@ --demo $(DEMO)

$(OUT):
	mkdir -p $@

clean:
	rm -rf $(OUT)
