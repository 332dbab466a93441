#!/usr/bin/env bash
# The sweep on a real single-node Slurm: start Slurm (.ci/slurm.sh), run a sweep locally, emit
# its Slurm script (a 4-task job array and a dependent merge job), submit it, wait for both jobs,
# and compare the merged points.csv with the local one byte for byte.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$PWD/target/release/nanotele
[ -x "$bin" ] || cargo build --release -q
out=${SLURM_SWEEP_DIR:-/tmp/nanotele-slurm-sweep}
rm -rf "$out" && mkdir -p "$out"
bash .ci/slurm.sh start
export SLURM_CONF=${SLURM_TEST_DIR:-/tmp/nanotele-slurm}/slurm.conf
trap 'bash .ci/slurm.sh stop' EXIT
args=(--study zwidth --set task.duration_s=1.5 --grid device.damping_n_s_per_m=0:2.6:8 --grid wall.stiffness_n_per_m=500:5000:6)
"$bin" sweep "${args[@]}" --out "$out/local" >/dev/null
"$bin" sweep "${args[@]}" --shards 4 --emit-slurm "$out/sweep.sbatch" --out "$out/slurm"
(cd "$out" && bash "$out/sweep.sbatch")
for _ in $(seq 1 300); do
  if [ -z "$(squeue -h -o %i 2>/dev/null)" ]; then break; fi
  sleep 1
done
if [ -n "$(squeue -h -o %i 2>/dev/null)" ]; then
  echo "slurm jobs did not finish in 300 s"; squeue; exit 1
fi
if ! cmp "$out/local/points.csv" "$out/slurm/points.csv"; then
  echo "slurm sweep differs from the local run"; tail -n 5 "$out"/slurm/logs/*.out || true; exit 1
fi
echo "slurm: 4 array tasks and the merge gave the local points.csv ($(($(wc -l < "$out/local/points.csv") - 1)) points)"
