#!/bin/sh
# The evaluations stored in a shipped policy's provenance.json ("evaluations"), one JSON each.
# Usage: docs/ship/final_evals.sh POLICY OUT_DIR   (POLICY: a run directory or shipped name)
# All under the paper protocol's defaults (100 envs, seed 0, Table III DR on) unless a flag says.
# CTBC: the ctbc command to run (default: ctbc on PATH).
set -eu
P=$1
D=$2
mkdir -p "$D"
E="${CTBC:-ctbc} eval --policy $P"
$E --json "$D/paper.json"                                                   # 8-22 cm
$E --heights 0.04,0.06 --json "$D/low_heights.json"
$E --terrain open-stairs --heights 0.08,0.16,0.20 --json "$D/open_stairs.json"
$E --terrain hole --json "$D/hole.json"                                     # 10 cm pit
$E --protocol tracking --speeds 0.3,0.5,0.8,1.0 --json "$D/tracking.json"
$E --dr off --heights 0.08,0.10,0.12,0.15 --json "$D/dr_off.json"
$E --dr friction_range=0.6,1.3 --dr restitution_range=0,0.5 --heights 0.08,0.10,0.12,0.15 \
    --json "$D/dr_physx_average_legged_gym_ground.json"
$E --robot r0 --heights 0.05,0.075 --json "$D/zero_shot_r0.json"
