#!/usr/bin/env bash
# The service's retention policy (issue 14 item 10; config service: keep_runs,
# keep_mb): after each run the datasets the policy does not keep are removed
# and logged, never the ones behind results/current.yaml (here a result from
# before the .dataset links: found by its time) and current.yaml.prev, nor the
# newest of each kind. A state directory with made-up old datasets (200 kB of
# random bytes each) is pruned by runs aborted at once (cheap), then one real
# calibration checks the links it leaves: current.yaml.prev and
# <result>.dataset. Every wait is a bounded loop of short sleeps.
set -u
# svc_test_setup, check, ctl, jfield, state_is, start_service, stop_service
. tests/e2e/service_common.bash
svc_test_setup
names() { ls "$STATE/$1" | tr '\n' ' ' | sed 's/ $//'; }
reload() { # config file, expected count of "configuration reloaded"
	cp "$1" cell.yaml
	kill -HUP "$svc_pid"
	local i
	for ((i = 0; i < 50; i++)); do [ "$(grep -c 'configuration reloaded' svc.log)" -ge "$2" ] && return 0; sleep 0.1; done
	return 1
}
# a run aborted before its first pose: a new (empty) dataset, then the policy
aborted_run() {
	"$CTL_BIN" --socket "$SOCK" calibrate >/dev/null && "$CTL_BIN" --socket "$SOCK" abort >/dev/null
}
# policy CONFIG KEYS...: the fast cell (36 poses, no motion time) with a service: section
policy() {
	sed -e 's/^  steps: 3/  steps: 1/' -e "s/^output:/service: {$1}\n\noutput:/" "$ROOT/config/sim.yaml"
}

# ---- the state directory: six old calibration datasets, three verify ones ----
D=20200101T00000
mkdir -p "$STATE/datasets" "$STATE/verify" "$STATE/results"
for k in 1 2 3 4 5 6; do mkdir "$STATE/datasets/${D}${k}Z"; head -c 200000 /dev/urandom >"$STATE/datasets/${D}${k}Z/frame.pgm"; done
for k in 1 2 3; do mkdir "$STATE/verify/${D}${k}Z"; head -c 200000 /dev/urandom >"$STATE/verify/${D}${k}Z/frame.pgm"; done
for k in 2 3 4; do cp "$ROOT/tests/fuzz/corpus/result/solved.yaml" "$STATE/results/${D}${k}Z.yaml"; done
ln -s "../datasets/${D}2Z" "$STATE/results/${D}2Z.dataset"
ln -s "../datasets/${D}3Z" "$STATE/results/${D}3Z.dataset"
ln -s "${D}2Z.yaml" "$STATE/results/current.yaml.prev"
ln -s "${D}4Z.yaml" "$STATE/results/current.yaml" # no .dataset link: found by its time

# ---- keep_runs: 2 ----
policy "keep_runs: 2" >cell.yaml
check "service starts" start_service svc.log -c cell.yaml
check "nothing removed at start-up" test "$(ls "$STATE/datasets" | wc -l)" -eq 6
check "a run aborted at once" aborted_run
new1=$(ls "$STATE/datasets" | grep -v "^$D")
check "its dataset is there ($new1)" test -n "$new1" -a -d "$STATE/datasets/$new1"
check "datasets kept: the newest 2, behind current and .prev ($(names datasets))" \
	test "$(names datasets)" = "${D}2Z ${D}4Z ${D}6Z $new1"
check "verify datasets kept: the newest 2 ($(names verify))" test "$(names verify)" = "${D}2Z ${D}3Z"
check "each removal logged with its size and why" \
	grep -q "retention: removed $STATE/datasets/${D}1Z (0.2 MB): older than the newest service.keep_runs calibration runs" svc.log
check "... the verify one too" grep -q "retention: removed $STATE/verify/${D}1Z (0.2 MB): older than the newest service.keep_runs verify runs" svc.log
check "the summary: 4 removed, the space freed" grep -q 'retention: removed 4 datasets, freed 0.8 MB; 6 kept' svc.log
check "the link of a removed dataset is gone" test ! -L "$STATE/results/${D}3Z.dataset"
check "... the results themselves stay" test -f "$STATE/results/${D}3Z.yaml"
check "the link behind .prev stays" test -L "$STATE/results/${D}2Z.dataset"

# ---- keep_mb: 0.3 (and keep_runs: 0, off) ----
# (below what is kept whatever the budget: the datasets behind current and
# .prev and the newest of each kind, so the warning is due however little
# the aborted run recorded)
policy "keep_runs: 0, keep_mb: 0.3" >mb.yaml
check "SIGHUP: keep_mb 0.3" reload mb.yaml 1
check "another run aborted at once" aborted_run
new2=$(ls "$STATE/datasets" | grep -v -e "^$D" -e "^$new1\$")
check "datasets kept: behind current and .prev, the newest ($(names datasets))" \
	test "$(names datasets)" = "${D}2Z ${D}4Z $new2"
check "verify: the newest kept ($(names verify))" test "$(names verify)" = "${D}3Z"
check "removals over the budget logged" grep -q "retention: removed $STATE/datasets/${D}6Z (0.2 MB): over the service.keep_mb budget" svc.log
check "what cannot go over the budget is said" grep -Eq 'retention: the datasets kept take [0-9]+\.[0-9] MB, over service.keep_mb 0.3' svc.log

# ---- a real calibration: current.yaml.prev and the .dataset link ----
policy "keep_runs: 1" >one.yaml
check "SIGHUP: keep_runs 1" reload one.yaml 2
# No pause: when the runs above and this one start in one second, this one's
# dataset is named above theirs even where retention freed a name (a CI run
# once reused the freed "<stamp>" and kept the wrong one as newest).
check "calibrate" bash -c "'$CTL_BIN' --socket '$SOCK' calibrate >/dev/null"
for ((i = 0; i < 900; i++)); do state_is running || break; sleep 0.1; done
ctl --json status >st.json
check "converged" grep -q '"state":"idle".*"outcome":"converged"' st.json
res=$(jfield last_result <st.json)
ds=$(sed -n 's/.*"last_run":{[^}]*"dataset":"\([^"]*\)".*/\1/p' st.json)
stem=$(basename "$res" .yaml)
check "current.yaml -> the new result" test "$(readlink "$STATE/results/current.yaml")" = "$stem.yaml"
check "current.yaml.prev -> the one it replaced" test "$(readlink "$STATE/results/current.yaml.prev")" = "${D}4Z.yaml"
check "<result>.dataset -> its dataset" test "$(readlink "$STATE/results/$stem.dataset")" = "../datasets/$(basename "$ds")"
check "datasets kept: the new one (current) and the one behind .prev ($(names datasets))" \
	test "$(names datasets)" = "${D}4Z $(basename "$ds")"
stop_service
check "SIGTERM: exit 0" test "$exit_rc" -eq 0

checks_done
