#!/usr/bin/env bash
# Period jitter of `nanotele serve --realtime` at 10 kHz against cyclictest (Debian's rt-tests)
# under the same CPU, priority, policy and period, one after the other, and their ratio
# (issue 14: p99.9 within 1.5 x cyclictest's on an otherwise idle CPU). Not part of .ci/run.
#
#   benches/realtime-jitter.sh [SECONDS] [CPU] [ROUNDS]   (defaults: 10 s, the last CPU, 3)
#
# The two alternate ROUNDS times (cyclictest, serve, cyclictest, serve, ...), since a shared
# machine's stalls come and go; each round's numbers are printed and the medians compared.
#
# Both measure wake-up minus deadline of an absolute-time sleep on a periodic schedule:
# cyclictest's latency, the engine's `jitter` in timing.json. The engine runs against the
# example driver (examples/driver.rs, on the other CPUs). Without the privilege for
# SCHED_FIFO both run under SCHED_OTHER (cyclictest -p 0), and the script says so.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-10}
cpu=${2:-$(( $(nproc) - 1 ))}
prio=80
rate=10000
interval_us=$(( 1000000 / rate ))
loops=$(( secs * rate ))

if ! command -v cyclictest >/dev/null; then
    echo "installing rt-tests (cyclictest)" >&2
    if [ "$(id -u)" = 0 ]; then apt-get install -y -q rt-tests >/dev/null; else sudo apt-get install -y -q rt-tests >/dev/null; fi
fi
cargo build --release -q --bin nanotele --example driver
work=$(mktemp -d)
trap '[ -n "${KEEP:-}" ] && echo "kept $work" || rm -rf "$work"' EXIT

# can this shell raise a thread to SCHED_FIFO? (chrt fails without the privilege)
if chrt -f "$prio" true 2>/dev/null; then policy=fifo; cprio=$prio; else policy=other; cprio=0; fi
echo "machine: $(nproc) CPUs, load $(cut -d' ' -f1-3 /proc/loadavg), CPU $cpu, policy $policy, $rate Hz, $secs s"

one_round() {
# cyclictest: one thread on $cpu, absolute-time sleeps (clock_nanosleep TIMER_ABSTIME is its
# default), memory locked, histogram in us
cyclictest -q -m -a "$cpu" -t 1 -p "$cprio" -i "$interval_us" -l "$loops" -h 20000 \
    --histfile="$work/hist" >/dev/null
ct=$(awk -v q=0.999 '
    /^#/ {next}
    {n[$1+0]+=$2+0; tot+=$2+0}
    END {acc=0; for (us=0; us<=20000; us++) {acc+=n[us]; if (acc>=q*tot) {print us; exit}}}' "$work/hist")

# the engine: --realtime on the same CPU and priority, the driver elsewhere
rm -rf "$work/serve"
./target/release/nanotele serve --realtime --cpu "$cpu" --priority "$prio" --listen 127.0.0.1:0 \
    --rate "$rate" --duration "$secs" --set realtime.watchdog_periods=5000 \
    --out "$work/serve" >"$work/serve.log" 2>"$work/serve.err" &
srv=$!
for _ in $(seq 100); do grep -q "listening on" "$work/serve.log" && break; sleep 0.1; done
addr=$(sed -n 's/^listening on //p' "$work/serve.log")
others=$(seq -s, 0 $(( $(nproc) - 1 )) | sed "s/\b$cpu\b,\?//; s/,$//")
taskset -c "${others:-0}" ./target/release/examples/driver --connect "$addr" --rate "$rate" \
    --duration $(( secs + 5 )) >/dev/null 2>&1 || true
wait "$srv" || true
[ -s "$work/serve.err" ] && sed 's/^/serve: /' "$work/serve.err"
read -r eng eng_first overruns stalls < <(python3 - "$work/serve" "$interval_us" <<'PY'
import csv, json, sys
d, t = sys.argv[1], float(sys.argv[2])
timing = json.load(open(f"{d}/timing.json"))
print(timing["clock"], file=sys.stderr)
rows = list(csv.DictReader(open(f"{d}/timeseries.csv")))
late = [float(r["lateness_us"]) for r in rows]
comp = [float(r["compute_us"]) for r in rows]
# cyclictest skips the periods a stall made it miss; the engine runs each of them at once,
# late. Counting as cyclictest does: a period whose deadline passed before the previous one
# was done is a catch-up and not counted.
first = [late[k] for k in range(len(late)) if k == 0 or late[k - 1] + comp[k - 1] <= t]
first.sort()
q = first[min(len(first) - 1, int(0.999 * len(first)))]
# the engine's own overruns (its compute longer than the period) and the host's stalls (a
# period woken more than a period late after one that finished in time)
overruns = sum(c > t for c in comp)
stalls = sum(late[k] > t and (k == 0 or late[k - 1] + comp[k - 1] <= t) for k in range(len(late)))
print(timing["jitter"]["p999_us"], q, overruns, stalls)
PY
)
echo "round $1: cyclictest ${ct} us; serve --realtime ${eng} us, counted as cyclictest counts ${eng_first} us; engine overruns (compute > period) ${overruns}, host stalls ${stalls}"
cts+=("$ct"); engs+=("$eng"); firsts+=("$eng_first")
}

rounds=${3:-3}
cts=(); engs=(); firsts=()
for r in $(seq "$rounds"); do one_round "$r"; done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
ct=$(median "${cts[@]}"); eng=$(median "${engs[@]}"); eng_first=$(median "${firsts[@]}")
ratio() { python3 -c "import sys; print(f'{float(sys.argv[1]) / max(float(sys.argv[2]), 1.0):.2f}')" "$1" "$2"; }
echo "p99.9 jitter, medians of $rounds rounds: cyclictest ${ct} us; serve --realtime ${eng} us (ratio $(ratio "$eng" "$ct")), counted as cyclictest counts (catch-up periods after a stall left out) ${eng_first} us (ratio $(ratio "$eng_first" "$ct"))"
