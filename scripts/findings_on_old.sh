#!/usr/bin/env bash
# Issue 22's findings on the code before their fixes: ports today's tests to the commit before
# the first fix (7fbfa6b, the parent of df492a7) in a scratch worktree and runs them there, then
# repeats the process-level reproductions against that commit's binary. The evidence it prints
# is recorded in benches/results/findings.md. Debug builds only, in target/old-bin (removed at
# the end unless KEEP=1). Needs the test venv (make setup; TRAJX_PYTHON) for the PyPI mcap reader.
#
#   scripts/findings_on_old.sh            # everything
#   ONLY="f8 f6" scripts/findings_on_old.sh
#   scripts/findings_on_old.sh f3radar f4free   # the same as ONLY="f3radar f4free"
# Today's side of the live reproductions runs NEW_EXE (default: the newer of target/release
# and target/debug trajx-rs, as built from the working tree). SEED=1 first copies the shared
# target's third-party debug artifacts into the old target dir (about 14 GB; the old build then
# takes minutes instead of most of an hour on 2 cores). f4free mounts a tmpfs: needs root.
# f3radar and f4free need python3 and the test venv's PyPI mcap (TRAJX_PYTHON), nothing else.
set -u
ROOT=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
OLD=${OLD:-7fbfa6b}
WT=${WT:-/work/wt-old}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR_OLD:-$ROOT/target/old-bin}
ONLY=${ONLY:-f1 f2 f3 f3radar f4 f4free f5 f6 f7 f8}
[ $# -gt 0 ] && ONLY="$*"
OUT=$(mktemp -d)
# the old build and its tests share 2 cores with other work: cargo at nice 19 (NICE), the
# live daemons at normal priority (their timing is what they measure)
cargo() { nice -n "${NICE:-19}" cargo "$@"; }
want() { [[ " $ONLY " == *" $1 "* ]]; }

[ -d "$WT" ] || git -C "$ROOT" worktree add --detach "$WT" "$OLD" >/dev/null
if [ "${SEED:-0}" = 1 ] && [ ! -d "$CARGO_TARGET_DIR/debug/deps" ]; then
    mkdir -p "$CARGO_TARGET_DIR/debug"
    (cd "$ROOT/target/debug" && for sub in deps .fingerprint build; do ls "$sub" | grep -v -E '^(lib)?trajx' | sed "s|^|$sub/|"; done |
        tar cf - -T - | tar xf - -C "$CARGO_TARGET_DIR/debug")
fi
NEW=${NEW_EXE:-$(ls -t "$ROOT"/target/{release,debug}/trajx-rs 2>/dev/null | head -1)}
cd "$WT" || exit 1
# the ports: the CLI tests as they are (error_names without --color); no_overwrite without its new-API test; limits without
# the typed error that did not exist yet
cp "$ROOT"/bin/trajx-rs/tests/{error_names,bounded_input,damaged_recording}.rs bin/trajx-rs/tests/
cp "$ROOT"/crates/trajx-log/tests/no_overwrite.rs crates/trajx-log/tests/
cp "$ROOT"/crates/trajx-map/tests/limits.rs crates/trajx-map/tests/
python3 - <<'PY'
import re
p = 'crates/trajx-log/tests/no_overwrite.rs'
s = open(p).read()
s = s.replace(", create_new_log_file, log_file_name}", ", log_file_name}")
s = s[:s.index("#[test]\nfn suffixed_names_sort_after_the_taken_one")]
open(p, 'w').write(s)
p = 'crates/trajx-map/tests/limits.rs'
s = open(p).read()
s = s.replace("use trajx_map::{MapError, parse_str};", "use trajx_map::parse_str;")
s = re.sub(r"    assert!\(\n        matches!\(.*?\"\{e\}\"\n    \);\n", "", s, flags=re.S)
open(p, 'w').write(s)
# --color came later: the old CLI refuses it before it reaches the case under test
p = 'bin/trajx-rs/tests/error_names.rs'
s = open(p).read()
s = s.replace('c.args(["--log", "error", "--color", "never"])', 'c.args(["--log", "error"])')
open(p, 'w').write(s)
PY

cargo build -q -p trajx-rs --locked 2>"$OUT/build.err" || { cat "$OUT/build.err"; exit 1; }
EXE=$CARGO_TARGET_DIR/debug/trajx-rs

summary() { # the test binary's verdict lines and first failure lines
    grep -E "^test .* \.\.\. |panicked at|^thread '.*' panicked|assertion|left:|right:|memory allocation|overflow|signal|Caused by|error:" "$1" | head -${2:-30}
}
if want f8; then
    echo "== finding 8: bin/trajx-rs/tests/error_names.rs on $OLD"
    cargo test -q -p trajx-rs --locked --test error_names >"$OUT/f8" 2>&1; summary "$OUT/f8" 40
fi
if want f6; then
    echo "== finding 6: bin/trajx-rs/tests/bounded_input.rs on $OLD (under a 4 GiB address-space limit, 300 s)"
    # the unbounded cases grow without end on the old code: bound the test's own run
    cargo test -q -p trajx-rs --locked --test bounded_input --no-run 2>/dev/null
    (ulimit -v 4194304; timeout 300 cargo test -q -p trajx-rs --locked --test bounded_input >"$OUT/f6" 2>&1; echo "exit $?" >>"$OUT/f6"); summary "$OUT/f6" 30; tail -1 "$OUT/f6"
    echo "== finding 6: the two inputs of bounded_input.rs through $OLD's binary, resident memory every 5 s"
    d=$OUT/f6; mkdir -p "$d"
    printf '1,1,100,100,50,40,0.9,-1,-1,-1\n4294967295,1,100,100,50,40,0.9,-1,-1,-1\n' >"$d/det.txt"
    printf 'name = "long"\nduration_secs = 1e12\n' >"$d/long.toml"
    for cmd in "track $d/det.txt --out $d/res.txt" "sim record --scenario $d/long.toml --out $d/out"; do
        # shellcheck disable=SC2086
        "$EXE" --log error $cmd >/dev/null 2>&1 &
        p=$!; line="  ${cmd%% *}:"
        for i in 1 2 3 4; do
            sleep 5; line="$line $(awk '/VmRSS/ {print int($2 / 1024)}' /proc/$p/status 2>/dev/null || echo gone) MiB at $((i * 5)) s,"
        done
        kill $p 2>/dev/null; wait $p 2>/dev/null; echo "$line"
    done
    echo "== finding 6: crates/trajx-map/tests/limits.rs on $OLD"
    cargo test -q -p trajx-map --locked --test limits >"$OUT/f6m" 2>&1; echo "exit $?" >>"$OUT/f6m"; summary "$OUT/f6m" 20; tail -1 "$OUT/f6m"
fi
if want f1; then
    echo "== finding 1: bin/trajx-rs/tests/damaged_recording.rs on $OLD"
    cargo test -q -p trajx-rs --locked --test damaged_recording >"$OUT/f1" 2>&1; summary "$OUT/f1" 20
fi
if want f2; then
    echo "== finding 2: crates/trajx-log/tests/no_overwrite.rs on $OLD"
    cargo test -q -p trajx-log --locked --test no_overwrite >"$OUT/f2" 2>&1; grep -A1 panicked "$OUT/f2" | head -2
    echo "== finding 2: the same without its name assertion (do the 60 previous files survive?)"
    sed -i '/assert!(name.ends_with("_0000_001.mcap"), "{name}");/d' crates/trajx-log/tests/no_overwrite.rs
    cargo test -q -p trajx-log --locked --test no_overwrite >"$OUT/f2b" 2>&1; grep -A3 panicked "$OUT/f2b" | head -4
fi
if want f5; then
    echo "== finding 5: the cases of crates/trajx-daemon/tests/check_config.rs through $OLD's check-config"
    d=$OUT/f5; mkdir -p "$d"
    "$EXE" --log error sim config --scenario "$ROOT/fixtures/scenarios/merge_xodr.toml" --out "$d/site.toml" --mcap-dir "$d/out" >/dev/null
    : >"$d/clip.mp4"; : >"$d/model.onnx"; printf 'car\ntruck\n' >"$d/names.txt"
    "$EXE" --log error check-config --config "$d/site.toml" >/dev/null || echo "the good site fails"
    total=0; passed=0; unnamed=0
    while IFS='|' read -r what expect file rest; do
        total=$((total + 1))
        rm -f "$d"/pairs.csv "$d"/camera.yaml "$d"/bad.xodr
        if [[ $file == F:* ]]; then
            f=${file#F:}; name=${f%%:*}; printf '%b' "${f#*:}" >"$d/$name"
        fi
        args=()
        IFS='|' read -ra sets <<<"$rest"
        for s in "${sets[@]}"; do args+=(--set "${s//\{dir\}/$d}"); done
        if err=$("$EXE" --log error check-config --config "$d/site.toml" "${args[@]}" 2>&1 >/dev/null); then
            passed=$((passed + 1)); echo "  PASSED (not refused): $what"
        elif [[ $err != *"$expect"* ]]; then
            unnamed=$((unnamed + 1)); echo "  refused without naming \`$expect\`: $what: $(echo "$err" | tr '\n' ' ' | cut -c1-160)"
        fi
    done <"$ROOT/scripts/findings_check_config_cases.txt"
    echo "  $passed of $total bad configurations passed check-config; $unnamed more refused without naming the key or file"
fi
if want f4; then
    echo "== finding 4: run onto a full disk on $OLD (every name the writer can pick in the next 2 minutes is /dev/full)"
    d=$OUT/f4; mkdir -p "$d/out"
    "$EXE" --log error sim config --scenario "$ROOT/fixtures/scenarios/merge_short.toml" --out "$d/site.toml" --mcap-dir "$d/out" >/dev/null
    prefix=$(sed -n 's/^prefix = "\(.*\)"/\1/p' "$d/site.toml" | head -1)
    now=$(date +%s)
    for s in $(seq 0 120); do
        ln -s /dev/full "$d/out/${prefix}_$(date -u -d @$((now + s)) +%Y%m%dT%H%M%SZ)_0000.mcap"
    done
    "$EXE" --log warn run --config "$d/site.toml" --duration-secs 3 >"$d/stdout" 2>"$d/stderr"
    rc=$?
    sed -i 's/\x1b\[[0-9;]*m//g' "$d/stderr"
    echo "  exit $rc; stdout (the summary) $(wc -l <"$d/stdout") lines; stderr:"; sed 's/^/    /' "$d/stderr" | cut -c1-400 | head -8
fi
# The simulated site's daemon ($1, the binary) in folder $2 for $3 seconds, fed by the Python
# body $4 (given the camera's `sensor`, `host`, `port` and a UDP socket `s`); RC is its exit.
READY_PY='import json, os, socket, sys, time
for _ in range(300):
    if os.path.exists(sys.argv[1]) and os.path.getsize(sys.argv[1]) > 0:
        break
    time.sleep(0.01)
sensor, addr = next(iter(json.load(open(sys.argv[1]))["cameras"].items()))
host, port = addr.rsplit(":", 1)
port = int(port)
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
'
live() {
    local exe=$1 d=$2
    mkdir -p "$d"
    "$exe" --log error sim config --scenario "$ROOT/fixtures/scenarios/merge_short.toml" --out "$d/site.toml" --mcap-dir "$d/out" >/dev/null
    "$exe" --log info run --config "$d/site.toml" --ready-file "$d/ready.json" --duration-secs "$3" >"$d/stdout" 2>"$d/stderr" &
    local pid=$!
    python3 -c "$READY_PY$4" "$d/ready.json"
    wait "$pid"
    RC=$?
    sed -i 's/\x1b\[[0-9;]*m//g' "$d/stderr"
}
stopped() { grep -E "daemon stopped" "$1/stderr" | sed "s/.*daemon stopped/  stopped:/" | cut -c1-200; }
flood() { # $1: the binary, $2: a folder; 20,000 malformed datagrams at the camera port
    local d=$2
    live "$1" "$d" 6 'for i in range(20000):
    s.sendto(b"{\"t\": oops", (host, port))'
    echo "  exit $RC; warning lines $(grep -c ' WARN ' "$d/stderr"), of them 'malformed' $(grep -c 'malformed' "$d/stderr"); stderr $(wc -c <"$d/stderr") bytes"
    grep -i 'malformed' "$d/stdout" | head -2 | sed 's/^/  summary: /'
    stopped "$d"
}
if want f7; then
    echo "== finding 7: 20,000 malformed datagrams at the camera port, $OLD's daemon"
    flood "$EXE" "$OUT/f7old"
    if [ -x "$NEW" ]; then
        echo "== finding 7: the same against today's binary ($NEW)"
        flood "$NEW" "$OUT/f7new"
    fi
fi
ahead() { # $1: the binary, $2: a folder; 40 frames, one stamped a year ahead, 40 frames
    local d=$2
    live "$1" "$d" 8 'for i in range(81):
    now = time.time_ns()
    t_ns = now + 365 * 86400 * 10**9 if i == 40 else now
    s.sendto(json.dumps({"t": t_ns, "sensor": int(sensor), "detections": []}).encode(), (host, port))
    time.sleep(0.04)'
    echo "  exit $RC; last health: $(grep " health " "$d/stderr" | tail -1 | grep -o "late=[0-9]*")"
    stopped "$d"
    grep -E 'late|trajectories;' "$d/stdout" | head -2 | sed 's/^/  summary: /'
    "${TRAJX_PYTHON:-python3}" - "$d/out" <<'PY'
import glob, sys
from mcap.reader import make_reader
for f in sorted(glob.glob(sys.argv[1] + "/*.mcap")):
    st = make_reader(open(f, "rb")).get_summary().statistics
    print(f"  recording {f.rsplit('/', 1)[1]}: {st.message_count} messages over {(st.message_end_time - st.message_start_time) / 1e9:.0f} s")
PY
}
if want f3; then
    echo "== finding 3: a camera frame stamped a year ahead among 80 good ones, $OLD's daemon"
    ahead "$EXE" "$OUT/f3old"
    if [ -x "$NEW" ]; then
        echo "== finding 3: the same against today's binary"
        ahead "$NEW" "$OUT/f3new"
    fi
fi
# The simulated site's daemon ($1, the binary) in folder $2, running $3 seconds, fed the short
# merge scene in real time by `sim stream` of $SENDER (today's binary when there is one: the
# old one's `sim stream` has the same flags and datagrams) at the addresses of ready file $4
# (written by whatever stands between, or the daemon's own); RC is the daemon's exit.
SCENE=$ROOT/fixtures/scenarios/merge_short.toml
SENDER=${NEW:-$EXE}
[ -x "$SENDER" ] || SENDER=$EXE
streamed() {
    local exe=$1 d=$2 pid i
    "$exe" --log error sim config --scenario "$SCENE" --out "$d/site.toml" --mcap-dir "$d/out" >/dev/null
    "$exe" --log info run --config "$d/site.toml" --ready-file "$d/ready.json" --duration-secs "$3" >"$d/stdout" 2>"$d/stderr" &
    pid=$!
    for i in $(seq 300); do [ -s "$4" ] && break; sleep 0.1; done
    "$SENDER" --log warn sim stream --scenario "$SCENE" --ready "$4" --truth "$d/truth.json" >"$d/stream.out" &
    SENT=$!
    [ -n "${DURING:-}" ] && "$DURING" "$d" "$pid"
    wait "$SENT"
    wait "$pid"
    RC=$?
    sed -i 's/\x1b\[[0-9;]*m//g' "$d/stderr"
}
# today's health line names each sensor's status and the recording's; the old one has neither
health_states() { grep ' health ' "$1/stderr" | grep -o 'sensors=.*' | uniq -c | sed 's/^ */    /'; }
radar_ahead() { # $1: the binary, $2: a folder, $3: seconds ahead (0: the run to compare with)
    local d=$2 proxy
    mkdir -p "$d"
    python3 "$ROOT/scripts/findings_radar_shift.py" --ready "$d/ready.json" --out "$d/proxy.json" --ahead-secs "$3" >"$d/proxy.out" &
    proxy=$!
    streamed "$1" "$d" 53 "$d/proxy.json"
    wait "$proxy"
    echo "  exit $RC; $(cat "$d/proxy.out"); $(head -1 "$d/stream.out")"
    grep -E 'trajectories;' "$d/stdout" | sed 's/^/  summary: /'
    stopped "$d"
    health_states "$d" | sed '1s/^/  health lines (count, states):\n/'
    "${TRAJX_PYTHON:-python3}" "$ROOT/scripts/findings_recording.py" --truth "$d/truth.json" --stderr "$d/stderr" "$d"/out/*.mcap
}
if want f3radar; then
    for who in old new; do
        exe=$EXE; [ $who = new ] && exe=$NEW
        [ -x "$exe" ] || continue
        echo "== finding 3 (radar): the short merge scene through $who's daemon ($exe), radar as sent"
        radar_ahead "$exe" "$OUT/f3r${who}0" 0
        echo "== finding 3 (radar): the same with the radar's object lists 10..20 s into the scene stamped 5 s ahead"
        radar_ahead "$exe" "$OUT/f3r${who}5" 5
    done
fi
# Finding 4, the other half: the recording folder a tmpfs of TMPFS_MB MiB; 8 s into the scene a
# filler file takes all its free space, 12 s later it is deleted; the recording files' sizes are
# sampled every second.
TMPFS_MB=${TMPFS_MB:-16}
fill_then_free() { # DURING hook: $1 the folder, $2 the daemon's pid
    local d=$1 i
    : >"$d/sizes"
    for i in $(seq 1 60); do
        sleep 1
        case $i in
            8) dd if=/dev/zero of="$d/out/filler" bs=64k 2>/dev/null
               echo "$i filled: $(df --output=avail -B1 "$d/out" | tail -1) bytes free" >>"$d/sizes" ;;
            20) rm -f "$d/out/filler"
                echo "$i freed: $(df --output=avail -B1 "$d/out" | tail -1) bytes free" >>"$d/sizes" ;;
        esac
        echo "$i $(cd "$d/out" && stat -c '%n=%s' ./*.mcap 2>/dev/null | sed 's|^\./||' | xargs)" >>"$d/sizes"
        kill -0 "$2" 2>/dev/null || break
    done
}
if want f4free; then
    for who in old new; do
        exe=$EXE; [ $who = new ] && exe=$NEW
        [ -x "$exe" ] || continue
        d=$OUT/f4free$who; mkdir -p "$d/out"
        mount -t tmpfs -o size=${TMPFS_MB}m tmpfs "$d/out" || { echo "  cannot mount a tmpfs (root?)"; break; }
        echo "== finding 4: $who's daemon ($exe) recording onto a ${TMPFS_MB} MiB tmpfs, filled 8 s into the scene, freed at 20 s"
        DURING=fill_then_free streamed "$exe" "$d" 50 "$d/ready.json"
        echo "  exit $RC; stdout (the summary) $(wc -l <"$d/stdout") lines:"
        sed 's/^/    /' "$d/stdout" | cut -c1-200 | head -6
        echo "  recording files, bytes, at seconds after the scene's start:"
        grep -E '^(5|7|8|9|10|15|19|20|21|25|30|35|40|45|50) ' "$d/sizes" | sed 's/^/    /'
        echo "  stderr's ERROR and WARN lines (first 6 of $(grep -c -E ' (ERROR|WARN) ' "$d/stderr")):"
        grep -E ' (ERROR|WARN) ' "$d/stderr" | cut -c1-300 | head -6 | sed 's/^/    /'
        grep -E '^(Error|error|Caused by)' -A3 "$d/stderr" | head -6 | sed 's/^/    /'
        grep ' health ' "$d/stderr" | grep -o 'recording=[a-z ()_-]*' | uniq -c | sed 's/^/  health /'
        stopped "$d"
        for f in "$d"/out/*.mcap; do
            "${TRAJX_PYTHON:-python3}" - "$f" <<'PY'
import sys
from mcap.reader import make_reader
try:
    st = make_reader(open(sys.argv[1], "rb")).get_summary().statistics
    print(f"  {sys.argv[1].rsplit('/', 1)[1]}: finished, {st.message_count} messages over {(st.message_end_time - st.message_start_time) / 1e9:.0f} s")
except Exception as e:  # an unfinished file has no summary
    print(f"  {sys.argv[1].rsplit('/', 1)[1]}: no summary ({type(e).__name__})")
    sys.exit(1)
PY
            # the unfinished file, through today's `recover` (the old binary has none)
            [ $? = 1 ] && [ -x "$NEW" ] && "$NEW" --log error recover "$f" "$d/recovered_$(basename "$f")" 2>&1 | sed 's/^/    recover: /' | head -3
        done
        umount "$d/out"
    done
fi
if [ "${KEEP:-0}" != 1 ]; then
    cd "$ROOT" && git worktree remove --force "$WT" && rm -rf "$CARGO_TARGET_DIR"
fi
rm -rf "$OUT"
