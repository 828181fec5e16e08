#!/bin/bash
# One seed of the recipe, end to end, with timestamps: train, then the staged tune.
set -e
cd /work/main; source .venv/bin/activate
S=$1; O=/work/exp8/seed$S
echo "train start $(date +%s) $(date)"
tornado -q train --profile tornado --seed $S --out $O > /work/exp8/train_seed$S.log 2>&1
echo "train end $(date +%s) $(date)"
python scripts/tune_guidance.py $O/final.safetensors /work/exp8/seed${S}_tuned.safetensors > /work/exp8/tune_seed$S.txt 2>&1
echo "tune end $(date +%s) $(date)"
