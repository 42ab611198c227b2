#!/bin/bash
# A sharded `swrc sweep` as a Slurm array job, plus `swrc sweep merge` as a job that starts
# only when every shard succeeded. Submit both, from a login node, with:
#
#   SHARDS=16 OUT=$PWD/sweep-theta-alpha bash examples/cluster/sweep.sbatch
#
# which runs (this file submits itself):
#
#   JOBID=$(sbatch --parsable --array=0-15 examples/cluster/sweep.sbatch)
#   sbatch --dependency=afterok:$JOBID --export=ALL,SWRC_MERGE=1 examples/cluster/sweep.sbatch
#
# Array task K runs slice SLURM_ARRAY_TASK_ID = K of SLURM_ARRAY_TASK_COUNT (0-based: the
# array must be 0-(N-1)) and writes its points into $OUT, a folder every node sees. A task
# that failed or was killed resumes when rerun: it computes only the points not yet on
# disk (`sbatch --array=K --export=ALL,SWRC_SHARD_COUNT=16 ...` reruns task K alone; the
# count must stay that of the whole array). The merge checks that the shards cover the
# grid exactly once, with the same settings, and writes sweep.csv, sweep.json and the PNGs.
#
#SBATCH --job-name=swrc-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --output=swrc-sweep-%A_%a.log

set -euo pipefail

SHARDS=${SHARDS:-16}
OUT=${OUT:-$PWD/sweep-theta-alpha}
SWRC=${SWRC:-swrc}
SELF=${SWRC_SBATCH:-$0}

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" && -z "${SWRC_MERGE:-}" ]]; then
    # On the login node: submit the shards, then the merge after them.
    export SHARDS OUT SWRC SWRC_SBATCH="$SELF"
    JOBID=$(sbatch --parsable --array=0-$((SHARDS - 1)) --export=ALL "$SELF")
    JOBID=${JOBID%%;*}
    MERGE=$(sbatch --parsable --dependency=afterok:"$JOBID" --job-name=swrc-sweep-merge \
        --cpus-per-task=1 --output=swrc-sweep-merge-%j.log --export=ALL,SWRC_MERGE=1 "$SELF")
    echo "shards: job $JOBID (array 0-$((SHARDS - 1))), merge: job ${MERGE%%;*}, into $OUT"
    exit 0
fi

if [[ -n "${SWRC_MERGE:-}" ]]; then
    exec "$SWRC" sweep merge "$OUT"
fi

# The shard index and count come from SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT.
exec "$SWRC" sweep --task mc,ipc \
    --param theta --values 5e-11,1e-10,2e-10,4e-10,8e-10 \
    --param2 alpha --values2 5e-4,5e-3,5e-2 \
    --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$OUT"
