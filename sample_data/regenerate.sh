#!/bin/sh
# Regenerate the bundled sample scenes with the glasscore TLS simulator.
# Deterministic: the same seed and step give the same points (only the LAS header's
# creation date changes). Run from anywhere; uses $PYTHON (default: python).
# `glasscore-eval simulate ...` (after `pip install -e .`) is the same command.
set -e
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
$PY -m evaluation.simulate office --seed 1 --step 0.25 --out sample_data/office --overwrite
$PY -m evaluation.simulate hall --seed 1 --step 0.25 --out sample_data/hall --overwrite
$PY -m evaluation.simulate corridor --seed 1 --step 0.3 --origin 85000 445000 2.5 --rotation-deg 30 \
    --out sample_data/corridor --overwrite
# The office's IFC4 model for the README's demo (score the scan against a model): the
# simulator writes truth/model.ifc into every folder where IfcOpenShell is installed;
# this writes it again and fails without IfcOpenShell, and the bundle keeps only the
# office's (hall and corridor make their own with the simulator).
$PY -m evaluation.simulate.ifc_scene sample_data/office
rm -f sample_data/hall/truth/model.ifc sample_data/corridor/truth/model.ifc
# The office without its windows (walls and slabs only, as an architect's model before
# the as-built windows), for the README's demo of `glasscore ifc add`.
$PY -m evaluation.simulate.ifc_scene --walls-only sample_data/office
