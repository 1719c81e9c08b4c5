# Build the shipped default library from sample_data/ (and check it).
# The creation time is pinned (SOURCE_DATE_EPOCH) so that a rebuild gives the same content.
SOURCE_DATE_EPOCH ?= 1765584000
export SOURCE_DATE_EPOCH
DMPCTL ?= dmpctl
LIB ?= library/primitives.h5
SAMPLES := $(wildcard sample_data/*.csv sample_data/*.mcap sample_data/strokes/*.csv sample_data/shelf/*.csv)

.PHONY: library test lint

library: $(LIB)

# Every primitive goes into a new file that replaces the old one only when all succeeded.
$(LIB): $(SAMPLES) Makefile
	rm -f $@.new
	$(DMPCTL) learn --library $@.new sample_data/arm_reach_place.mcap --take 1 --name arm_reach --tag arm
	$(DMPCTL) learn --library $@.new sample_data/arm_reach_place.mcap --name arm_reach_avg --tag arm
	$(DMPCTL) learn --library $@.new sample_data/pour.csv --segment auto --name pour --tag pour
	$(DMPCTL) learn --library $@.new --each sample_data/strokes/*.csv --tag strokes
	$(DMPCTL) learn --library $@.new sample_data/wiping.csv --kind rhythmic --name wiping --tag rhythmic
	$(DMPCTL) learn --library $@.new sample_data/ee_pose_ros2.mcap --name ee_pose --tag pose
	$(DMPCTL) learn --library $@.new sample_data/noisy_reach.csv --name noisy_reach --dt 0.01 --smooth 15 --tag tracker
	$(DMPCTL) learn --library $@.new sample_data/shelf/reach_*.csv --name shelf_reach --parameterized --query z --tag reach
	mv $@.new $@ && rm -f $@.new.lock

test:
	python -m pytest

lint:
	ruff check . && ruff format --check .
