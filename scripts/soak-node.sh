#!/usr/bin/env bash
# Soak test of the live node (issue 15): a simulated set's bag looped into `reachcast node`
# by `rosbag play -l` at RATE x real time for MINUTES, with the node's resident memory
# sampled every 10 s. Halfway, the ROS master is killed (kill -9 of rosmaster) and a new
# roscore started on the same port, and the player restarted: the node must keep running,
# register again by itself and go on deciding.
#
#   scripts/soak-node.sh [--ros2] [MINUTES=30] [RATE=4]
#
# --ros2: the ROS 2 node (`reachcast node --ros-args`, Fast DDS) fed by `reachcast play
# --loop --rate RATE`, both unicast on 127.0.0.1 only (ROS_LOCALHOST_ONLY=1, a domain of the
# soak's own); halfway the player is killed (kill -9) and a new one started (a new DDS
# participant the node must discover): it must go on deciding. There is no master to restart.
#
# Passes (exit 0) when the node is alive at the end, decided before and after the master
# restart, and its resident memory after warm-up (the first fifth of the run, at least
# 2 minutes) never grew beyond 5 % of the warm-up figure. The samples are in
# $SOAK_DIR/rss.csv (default build/soak), the node's log in $SOAK_DIR/node.log.
# A model and a recording are made in $SOAK_DIR on the first run (one participant's set,
# binned depth as the demo records it, a compact fusion model of a few epochs; about
# 2 minutes); REC=folder-of-bags RUN=run-folder use others.
set -euo pipefail
cd "$(dirname "$0")/.."
ROS2=0
if [[ ${1:-} == --ros2 ]]; then ROS2=1; shift; fi
MINUTES=${1:-30}
RATE=${2:-4}
BIN=$PWD/build/bin/reachcast
DIR=$(realpath -m "${SOAK_DIR:-build/soak}")
[[ -x $BIN ]] || { echo "soak: $BIN missing: run scripts/build.sh first" >&2; exit 2; }
[[ $MINUTES =~ ^[0-9]+$ && $MINUTES -ge 2 ]] || { echo "soak: MINUTES = '$MINUTES': a whole number, at least 2" >&2; exit 2; }
mkdir -p "$DIR"
REC=${REC:-$DIR/rec}
RUN=${RUN:-$DIR/run}
if [[ ! -f $RUN/reachnet.ts.pt ]]; then
  "$BIN" simulate --participants 1 --sets 1 --seed 7 --depth-mode nfov_binned --out "$REC"
  "$BIN" extract --recordings "$REC" --out "$DIR/ds"
  "$BIN" train --dataset "$DIR/ds" --out "$RUN" --folds 0 --epochs 3 --min-epochs 0
fi
BAG=$(ls "$REC"/*.bag | head -1)

if ((ROS2)); then
  export ROS_LOCALHOST_ONLY=1 ROS_DOMAIN_ID=$((1 + $$ % 200))
  pids=()
  cleanup() { for p in "${pids[@]}"; do kill -INT -- "-$p" 2>/dev/null || true; done; sleep 2;
              for p in "${pids[@]}"; do kill -9 -- "-$p" 2>/dev/null || true; done; }
  trap cleanup EXIT
  start_player() { setsid "$BIN" play --loop --rate "$RATE" "$BAG" > "$DIR/player$1.log" 2>&1 & player=$!; pids+=($player); }
  setsid "$BIN" node --ros-args -p model:="$RUN" -r __node:=reachcast_soak > "$DIR/node.log" 2>&1 & node=$!
  pids+=($node)
else
PORT=$((20000 + $$ % 20000))
export ROS_MASTER_URI=http://127.0.0.1:$PORT ROS_IP=127.0.0.1 ROS_HOME=$DIR/ros_home
mkdir -p "$ROS_HOME"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -INT -- "-$p" 2>/dev/null || true; done; sleep 2;
            for p in "${pids[@]}"; do kill -9 -- "-$p" 2>/dev/null || true; done
            pkill -9 -f "rosmaster --core -p $PORT" 2>/dev/null || true; pkill -9 -f "__log:=$ROS_HOME" 2>/dev/null || true; }
trap cleanup EXIT
start_master() { setsid roscore -p "$PORT" > "$DIR/roscore$1.log" 2>&1 & pids+=($!);
                 for _ in $(seq 100); do rosparam get /run_id >/dev/null 2>&1 && return 0; sleep 0.2; done
                 echo "soak: no ROS master on port $PORT" >&2; exit 1; }
start_player() { setsid rosbag play -q -l -r "$RATE" "$BAG" > "$DIR/player$1.log" 2>&1 & player=$!; pids+=($player); }
start_master 1
setsid "$BIN" node __name:=reachcast_soak _model:="$RUN" > "$DIR/node.log" 2>&1 & node=$!
pids+=($node)
fi
for _ in $(seq 300); do grep -q "reachcast node:" "$DIR/node.log" && break; sleep 0.2; done
sleep 2
start_player 1

total=$((MINUTES * 60)); warm=$((total / 5)); ((warm < 120)) && warm=120; half=$((total / 2))
echo "elapsed_s,rss_kib,decisions" > "$DIR/rss.csv"
rss() { awk '/^VmRSS/ {print $2}' "/proc/$node/status" 2>/dev/null || echo 0; }
decisions() { grep -c "\] decision " "$DIR/node.log" || true; }
t0=$(date +%s); restarted=0; before_restart=0
while :; do
  now=$(($(date +%s) - t0))
  kill -0 "$node" 2>/dev/null || { echo "soak: the node died at ${now} s; its log:" >&2; tail -20 "$DIR/node.log" >&2; exit 1; }
  echo "$now,$(rss),$(decisions)" >> "$DIR/rss.csv"
  ((now >= total)) && break
  if ((ROS2 && restarted == 0 && now >= half)); then
    before_restart=$(decisions)
    kill -9 -- "-$player" 2>/dev/null || true                     # the player crashes
    sleep 3
    start_player 2
    restarted=1
  elif ((restarted == 0 && now >= half)); then
    before_restart=$(decisions)
    kill -9 "$(pgrep -f "rosmaster --core -p $PORT" | head -1)"   # the master crashes
    kill -INT -- "-$player" 2>/dev/null || true
    kill -INT -- "-${pids[0]}" 2>/dev/null || true                # roscore takes rosout down
    sleep 3
    start_master 2
    start_player 2
    restarted=1
  fi
  sleep 10
done
after_restart=$(($(decisions) - before_restart))
awk -F, -v ros2="$ROS2" -v warm="$warm" -v after="$after_restart" -v before="$before_restart" -v mins="$MINUTES" -v rate="$RATE" '
  NR == 1 { next }
  $1 <= warm { w = $2 }
  $1 > warm { if ($2 > peak) peak = $2; last = $2 }
  END {
    g = 100 * (peak - w) / w
    printf "soak: %s min at %sx: resident memory at warm-up (%d s) %.1f MiB, peak after %.1f MiB (%+.2f %%), last %.1f MiB (%+.2f %%)\n",
           mins, rate, warm, w / 1024, peak / 1024, g, last / 1024, 100 * (last - w) / w
    printf "soak: %d decisions before the %s restart, %d after; node alive\n", before, (ros2 ? "player" : "master"), after
    if (g > 5) { print "soak: FAIL: resident memory grew more than 5 % after warm-up"; exit 1 }
    if (before < 1 || after < 1) { print "soak: FAIL: no decisions on one side of the restart"; exit 1 }
    print "soak: pass"
  }' "$DIR/rss.csv"
((ROS2)) || grep -q "registered again" "$DIR/node.log" || { echo "soak: FAIL: the node did not log registering again" >&2; exit 1; }
