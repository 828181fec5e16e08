#!/bin/bash
set -e
cd /work/main; source .venv/bin/activate
P=$1; S=$2; O=/work/exp9/$P$S
echo "train start $(date +%s) $(date)"
tornado -q train --profile /work/exp9/$P.yaml --seed $S --out $O > /work/exp9/train_$P$S.log 2>&1
echo "train end $(date +%s) $(date)"
python scripts/tune_guidance.py $O/final.safetensors /work/exp9/$P${S}_tuned.safetensors > /work/exp9/tune_$P$S.txt 2>&1
echo "tune end $(date +%s) $(date)"
