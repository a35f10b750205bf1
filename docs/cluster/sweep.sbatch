#!/bin/bash
# A parameter sweep as a Slurm job array: each task solves one shard of the
# points with the otoc Docker image, and a dependent job merges the shards.
#   sbatch --array=0-7 docs/cluster/sweep.sbatch sweep.json
#   sbatch --dependency=afterok:JOBID --wrap \
#     'docker run --rm -v "$PWD":/work -w /work --entrypoint otoc otoc:latest \
#        sweep-merge --sweep sweep.json out/shard-*.jsonl > table.jsonl'
#SBATCH --job-name=otoc-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=out/slurm-%A_%a.log
set -euo pipefail
sweep=${1:?usage: sbatch --array=0-N docs/cluster/sweep.sbatch SWEEP.json}
mkdir -p out
# Apptainer/Singularity users: apptainer exec docker://otoc:latest otoc sweep ...
docker run --rm -v "$PWD":/work -w /work --entrypoint otoc otoc:latest \
  sweep "$sweep" --threads "${SLURM_CPUS_PER_TASK:-1}" \
  --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
  > "out/shard-$SLURM_ARRAY_TASK_ID.jsonl"
