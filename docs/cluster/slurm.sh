#!/bin/bash
# Slurm job array: 64 shards of the procedural dataset, 8 cores each.
# Submit: sbatch docs/cluster/slurm.sh   (re-submitting resumes: complete objects are skipped)
#SBATCH --job-name=shapegrasp-data
#SBATCH --array=0-63
#SBATCH --cpus-per-task=8
#SBATCH --mem=16G
#SBATCH --time=24:00:00
#SBATCH --output=logs/data-%A_%a.out
set -euo pipefail
OUT=${OUT:-/scratch/$USER/shapegrasp-data}
N_OBJECTS=${N_OBJECTS:-57000}
mkdir -p logs "$OUT"
srun shapegrasp --threads "$SLURM_CPUS_PER_TASK" data make \
  --procedural "$N_OBJECTS" --out "$OUT" --views 100 --scale-aug --seed 0 \
  --shard "$SLURM_ARRAY_TASK_ID" --num-shards "$SLURM_ARRAY_TASK_COUNT"
