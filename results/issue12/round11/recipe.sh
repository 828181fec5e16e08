#!/bin/bash
# PROFILE SEED: train results/issue12/round11/PROFILE.yaml, then the staged tune. Round 11 ran it from a copy of
# the working tree (/work/exp11/snap, the law of commit aa12377) so edits made meanwhile could not reach the runs.
set -e
cd "$(dirname "$0")"; source /work/main/.venv/bin/activate; export PYTHONPATH=$PWD
P=$1; S=$2; O=/work/exp11/$P$S
echo "train start $(date +%s) $(date)"
python -m tornadodrone -q train --profile results/issue12/round11/$P.yaml --seed $S --out $O > $O.train.log 2>&1
echo "train end $(date +%s) $(date)"
python scripts/tune_guidance.py $O/final.safetensors ${O}_tuned.safetensors > ${O}_tune.txt 2>&1
echo "tune end $(date +%s) $(date)"
