#!/usr/bin/env bash
# Issue 15 against a spoiler independent of the project's generators
# (tests/e2e/spoil_independent.py edits a clean lasercal-synth dataset.yaml):
# the default `lasercald --solve DIR` on many seeds, per scenario: exit codes,
# wrong samples rejected, good ones lost, positioning error (--truth) against
# the clean dataset's and against the oracle's (the spoilt dataset without
# its wrong samples: what a perfect rejection leaves), and the issue's targets met.
#   tools/bench/robust_independent.sh [SEEDS] [CELLS] [NOISES]
#   SEEDS default "1 2 3 4 5", CELLS "paper-sim paper-real",
#   NOISES "0.3,0.02,0.005 1,0.1,0.01"; BUILD=build; LC_SCEN to pick scenarios;
#   LC_KEEP=DIR keeps the datasets there; LC_SYNTH_ARGS: more lasercal-synth
#   options for the clean datasets (e.g. "--points 20 --groups 2").
# One line per run in $out/runs.txt, the table on stdout.
set -u
BUILD=${BUILD:-build}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SPOIL="$ROOT/tests/e2e/spoil_independent.py"
LASERCALD=$(cd "$BUILD" && pwd)/lasercald
SYNTH=$(cd "$BUILD" && pwd)/lasercal-synth
seeds=${1:-"1 2 3 4 5"}
cells=${2:-"paper-sim paper-real"}
noises=${3:-"0.3,0.02,0.005 1,0.1,0.01"}
scen=${LC_SCEN:-"w2 w5 w10 m10 w10m10 wdir outl hope"}
out=${LC_KEEP:-$(mktemp -d)}
mkdir -p "$out"
runs="$out/runs.txt"
: >"$runs"

args_of() { # scenario -> spoiler options
	case $1 in
	w2) echo "--wrong 0.02" ;;
	w5) echo "--wrong 0.05" ;;
	w10) echo "--wrong 0.10" ;;
	m10) echo "--missing 0.10 --missing-starts 3" ;;
	w10m10) echo "--wrong 0.10 --missing 0.10 --missing-starts 3" ;;
	wdir) echo "--wrong 0.10 --missing 0.10 --missing-starts 2 --drop-direction" ;;
	outl) echo "--wrong 0.05 --outliers 0.10" ;;
	hope) echo "--wrong 0.40" ;;
	esac
}
posmean() { # log -> mean over planes of the mean positioning error
	awk '/^  plane [0-9]+: mean/ { s += $4; n++ } END { if (n) printf "%.5f", s / n; else print "nan" }' "$1"
}
rejected() { # result -> sorted rejected indexes
	sed -n '/^  rejected:/,/^  [a-z_]*:/p' "$1" 2>/dev/null | sed -n 's/.*{sample: \([0-9]*\),.*/\1/p' | LC_ALL=C sort
}

for cell in $cells; do
	for noise in $noises; do
		px=${noise%%,*}
		for seed in $seeds; do
			d="$out/$cell-$noise-$seed"
			mkdir -p "$d"
			"$SYNTH" --cell "$cell" --out "$d/clean" --seed "$seed" --noise "$noise" --force ${LC_SYNTH_ARGS:-} >/dev/null 2>&1 || { echo "synth failed: $d"; continue; }
			"$LASERCALD" --solve "$d/clean" -o "$d/clean.yaml" --no-report --truth "$d/clean/truth.yaml" >"$d/clean.log" 2>&1
			rc0=$?
			p0=$(posmean "$d/clean.log")
			nrej0=$(rejected "$d/clean.yaml" | wc -l)
			n0=$(grep -c '^  - plane:' "$d/clean/dataset.yaml")
			echo "$cell $noise $seed clean rc $rc0 pos $p0 ratio 1 wrong 0/0 good $nrej0/$n0 met $([ $rc0 -eq 0 ] && [ "$nrej0" -le $((n0 / 50)) ] && echo 1 || echo 0) kept none oracle nan" >>"$runs"
			for sc in $scen; do
				s="$d/$sc"
				rm -rf "$s"
				# shellcheck disable=SC2046
				rm -rf "$s.oracle"
				python3 "$SPOIL" "$d/clean" "$s" --seed "$seed" --noise "$px" $(args_of "$sc") --oracle "$s.oracle" >/dev/null || { echo "spoil failed: $s"; continue; }
				"$LASERCALD" --solve "$s" -o "$s.yaml" --no-report --truth "$s/truth.yaml" >"$s.log" 2>&1
				rc=$?
				p=$(posmean "$s.log")
				# the oracle: the same spoilt dataset without its wrong samples
				# (what a perfect rejection leaves), solved the same way
				po=nan
				if [ "$sc" != hope ]; then
					"$LASERCALD" --solve "$s.oracle" -o "$s.oracle.yaml" --no-report --truth "$s.oracle/truth.yaml" >"$s.oracle.log" 2>&1
					po=$(posmean "$s.oracle.log")
				fi
				n=$(grep -c '^  - plane:' "$s/dataset.yaml")
				w=$(awk '$1 == "wrong" { print $2 }' "$s/spoil.txt" | LC_ALL=C sort)
				r=$(rejected "$s.yaml")
				[ -e "$s.yaml" ] || r=$(rejected "$s.unconverged.yaml")
				nw=$(echo "$w" | grep -c .)
				found=$(comm -12 <(echo "$w") <(echo "$r") | grep -c .)
				lost=$(comm -13 <(echo "$w") <(echo "$r") | grep -c .)
				kept=$(comm -23 <(echo "$w") <(echo "$r") | tr '\n' ',')
				keptk=""
				for i in ${kept//,/ }; do keptk="$keptk$(awk -v i="$i" '$1 == "wrong" && $2 == i { print $3 }' "$s/spoil.txt"),"; done
				good=$((n - nw))
				ratio=$(awk -v a="$p" -v b="$p0" 'BEGIN { if (a == "nan" || b == "nan" || b == 0) print "nan"; else printf "%.3f", a / b }')
				oratio=$(awk -v a="$p" -v b="$po" 'BEGIN { if (a == "nan" || b == "nan" || b == 0) print "nan"; else printf "%.3f", a / b }')
				if [ "$sc" = hope ]; then
					met=$([ $rc -eq 1 ] && ! grep -q '^  converged: true' "$s.yaml" 2>/dev/null && echo 1 || echo 0)
				else
					met=$(awk -v rc="$rc" -v p="$p" -v p0="$p0" -v f="$found" -v nw="$nw" -v l="$lost" -v g="$good" \
						'BEGIN { print (rc == 0 && p != "nan" && p <= 1.25 * p0 + 0.01 && f == nw && l <= 0.02 * g) ? 1 : 0 }')
				fi
				echo "$cell $noise $seed $sc rc $rc pos $p ratio $ratio wrong $found/$nw good $lost/$good met $met kept ${keptk:-none} oracle $oratio" >>"$runs"
			done
		done
	done
done

# the table: per cell, noise, scenario
echo "| cell | noise px,mm,deg | scenario | exit 0 | wrong rejected | good rejected | pos. ratio mean / worst | targets met | wrong kept (kind) | vs oracle mean / worst |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
awk '
{ k = $1 " | " $2 " | " $4; if (!(k in seen)) { seen[k] = 1; order[++no] = k }
  runs[k]++; ok[k] += ($6 == 0); split($12, w, "/"); wf[k] += w[1]; wn[k] += w[2];
  split($14, g, "/"); gl[k] += g[1]; gn[k] += g[2]; met[k] += $16;
  if ($10 != "nan" && $4 != "hope") { rs[k] += $10; rn[k]++; if ($10 > rw[k]) rw[k] = $10 }
  if (NF >= 18 && $18 != "none" && $4 != "hope") kk[k] = kk[k] "seed " $3 ": " $18 " "
  if (NF >= 20 && $20 != "nan" && $4 != "hope") { os[k] += $20; on[k]++; if ($20 > ow[k]) ow[k] = $20 } }
END { for (i = 1; i <= no; i++) { k = order[i];
  printf "| %s | %d/%d | %d/%d | %d/%d | %s / %s | %d/%d | %s | %s / %s |\n", k, ok[k], runs[k], wf[k], wn[k], gl[k], gn[k],
    rn[k] ? sprintf("%.3f", rs[k] / rn[k]) : "-", rn[k] ? sprintf("%.3f", rw[k]) : "-", met[k], runs[k], kk[k] == "" ? "-" : kk[k],
    on[k] ? sprintf("%.3f", os[k] / on[k]) : "-", on[k] ? sprintf("%.3f", ow[k]) : "-" } }' "$runs"
echo "(runs: $runs)"
