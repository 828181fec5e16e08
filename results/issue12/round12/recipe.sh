#!/bin/bash
# PROFILE SEED: train results/issue12/round12/PROFILE.yaml. Round 12 ran it from a copy of the working tree
# (/work/exp12/snap, commit 73832bc plus these profiles) so edits made meanwhile could not reach the runs.
set -e
cd "$(dirname "$0")/../../.."; source /work/main/.venv/bin/activate; export PYTHONPATH=$PWD
P=$1; S=$2; O=/work/exp12/$P$S
echo "train start $(date +%s) $(date)"
python -m tornadodrone -q train --profile results/issue12/round12/$P.yaml --seed $S --out $O > $O.train.log 2>&1
echo "train end $(date +%s) $(date)"
