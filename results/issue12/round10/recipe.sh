#!/bin/bash
# PROFILE SEED: train results/issue12/round10/PROFILE.yaml, then the staged tune (round 10's
# trainings ran this from a worktree of this commit, with actors in /work/exp10/).
set -e
cd "$(dirname "$0")/../../.."; source .venv/bin/activate
P=$1; S=$2; O=${OUT:-/work/exp10}/$P$S
echo "train start $(date +%s) $(date)"
tornado -q train --profile results/issue12/round10/$P.yaml --seed $S --out $O > $O.train.log 2>&1
echo "train end $(date +%s) $(date)"
python scripts/tune_guidance.py $O/final.safetensors ${O}_tuned.safetensors > ${O}_tune.txt 2>&1
echo "tune end $(date +%s) $(date)"
