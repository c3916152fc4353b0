#!/usr/bin/env bash
# Render a datagen dataset as a Slurm array job, then write its manifest once.
#
#   examples/slurm_render.sh                 # on a login node: submits both steps
#   TASKS=36 CPUS=1 OUT=/shared/data/paper examples/slurm_render.sh
#
# Step 1, an array of TASKS jobs: job i runs `datagen render ... --shard i/TASKS` and renders
# the shards k with k % TASKS == i, each with --workers = its CPUs. Shards are the work unit
# (whole instances of one category and split), every view's seed derives from the global seed
# and the view's own indices, so the dataset does not depend on TASKS or --workers.
# Step 2, one small job after every array job succeeded: the same command without --shard.
# It finds every shard complete, renders nothing and writes manifest.json and DATASET_CARD.md.
# (Any run that finds every shard complete writes them, so the array job that ends last
# usually has already; step 2 makes it certain, and writing them twice is harmless.)
# If some array jobs failed (node lost, time limit), step 2 never starts (afterok): run this
# script again; complete shards are kept and only the missing ones are rendered. (With
# --dependency=afterany, step 2 would instead render the missing shards itself, on one node.)
#
# Sizing: a task's --workers run its shards in parallel, so CPUs beyond its shard count idle.
# The paper recipe has 36 shards (4 instances x 20 poses x 8 views = 640 views, ~160 MB each);
# the defaults below, 9 tasks x 4 CPUs, give each CPU one shard.
#
# OUT must be a folder every node sees (shared storage): each job writes its shards
# there, as <name>.partial-<pid> first and renamed when complete.
#
# The #SBATCH lines below are defaults for both steps; the submit commands at the bottom
# override what differs (array, CPUs, time). Add your cluster's partition/account lines.
#SBATCH --job-name=datagen-render
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=2G
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

# ---- what to render (any `datagen render` options except --out/--shard/--workers) ----
RENDER_ARGS=(--recipe "${RECIPE:-paper}" --seed "${SEED:-0}")
OUT="${OUT:-$PWD/data/${RECIPE:-paper}}"
TASKS="${TASKS:-9}"             # array size; more tasks than shards leaves some idle
CPUS="${CPUS:-4}"               # CPUs (= --workers) per array task
VENV="${VENV:-$PWD/.venv}"      # the environment scripts/setup.sh made (same path on every node)
export OUT VENV                 # the jobs get the submitting environment (--export=ALL)

render() {  # render [extra options...]
  source "$VENV/bin/activate"
  # One llvmpipe raster thread per worker process: --workers already uses every CPU.
  export LP_NUM_THREADS="${LP_NUM_THREADS:-1}"
  datagen render "${RENDER_ARGS[@]}" --out "$OUT" --no-progress "$@"
}

case "${1:-submit}" in
  submit)  # on the login node
    mkdir -p "$OUT"
    array=$(sbatch --parsable --array="0-$((TASKS - 1))" --cpus-per-task="$CPUS" --export=ALL "$0" shard)
    merge=$(sbatch --parsable --dependency="afterok:${array%%;*}" --cpus-per-task=1 --time=00:30:00 \
      --job-name=datagen-manifest --output="slurm-%x-%j.out" --export=ALL "$0" manifest)
    echo "submitted array job ${array%%;*} ($TASKS tasks) and manifest job ${merge%%;*}; output in $OUT"
    ;;
  shard)  # one array task; needs an array of indices 0..TASKS-1 (step 1, as submitted above)
    render --shard "$SLURM_ARRAY_TASK_ID/${SLURM_ARRAY_TASK_COUNT:-$TASKS}" --workers "${SLURM_CPUS_PER_TASK:-1}"
    ;;
  manifest)  # step 2: every shard exists, so this only writes the manifest
    render --workers "${SLURM_CPUS_PER_TASK:-1}"
    ;;
  *)
    echo "usage: $0 [submit|shard|manifest]" >&2
    exit 2
    ;;
esac
