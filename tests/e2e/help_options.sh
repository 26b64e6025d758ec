#!/usr/bin/env bash
# Issue 17 item 7: every option lasercald's parsers accept is in
# `lasercald --help` and in lasercald(8), so neither can fall behind the code
# (as tests/e2e/man_config_keys.sh does for the configuration keys). The
# options come from the sources: getopt_long tables ({ "name", ..._argument,
# NULL, 'x' }: --name, and -x when x is a letter), getopt strings ("c:o:qh"),
# and strcmp(argv[i], "-x") chains, whose alternatives on one line are one
# option. --help must show each option in one of its spellings, the page every
# spelling. The checker is also shown to fail: on a page with an option removed
# and on a source with a new option. ~1 s.
set -u
source "$(dirname "$0")/cli_common.bash"
cd "$ROOT" || exit 1
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
PAGE=man/lasercald.8
SOURCES=(src/main.c src/cli/*.c src/service/service.c)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# options SOURCE...: one option a line, its spellings separated by spaces
options() {
	perl -0777 -ne '
		our %seen;
		sub add { my $k = join " ", sort @_; print "$k\n" unless $seen{$k}++; }
		my %letters;   # the short options of this file'\''s getopt strings ("c:o:qh")
		while (/getopt_long\([^,]+,[^,]+,\s*"([^"]*)"/g) { $letters{$_} = 1 for grep { $_ ne ":" } split //, $1; }
		my %short;     # { "threads", required_argument, NULL, '\''j'\'' }: -j when j is a getopt letter
		while (/\{\s*"([a-z][a-z0-9-]*)"\s*,\s*(?:no|required|optional)_argument\s*,\s*NULL\s*,\s*([^}]*?)\s*\}/g) {
			my ($long, $val) = ($1, $2);
			if ($val =~ /^'\''([A-Za-z])'\''$/ && $letters{$1}) { add("--$long", "-$1"); $short{$1} = 1; }
			else { add("--$long"); }
		}
		add("-$_") for grep { !$short{$_} } sort keys %letters;
		# the command words: { "--solve", lc_cmd_solve }
		add($1) while /\{\s*"(--?[a-z][a-z-]*)"\s*,\s*lc_cmd_\w+\s*\}/g;
		# strcmp(argv[i], "-x") || strcmp(argv[i], "--xx") on one line: one option
		for my $line (split /\n/) {
			my @alts = grep { $_ ne "--" } $line =~ /strcmp\(\s*argv\[i\]\s*,\s*"(-[^"]+)"\s*\)/g;
			add(@alts) if @alts;
		}
	' "$@"
}

# missing HELP PAGE SOURCE...: "SPELLINGS: not in --help" / "SPELLING: not in PAGE"
missing() {
	local help=$1 page=$2; shift 2
	options "$@" | perl -e '
		my ($help, $page) = @ARGV;
		local $/; open my $h, "<", $help or die; my $H = <$h>; open my $p, "<", $page or die; my $P = <$p>;
		$/ = "\n";
		while (my $line = <STDIN>) {
			chomp $line; my @sp = split / /, $line;
			my $in_help = grep { $H =~ /(?<![\w-])\Q$_\E(?![\w-])/ } @sp;
			print "$line: not in --help\n" unless $in_help;
			for my $o (@sp) {
				(my $g = $o) =~ s/-/\\-/g;    # the page spells - as \-
				print "$o: not in $page\n" unless $P =~ /(?<!\\-)\Q$g\E(?![\w\\])/;
			}
		}' "$help" "$page"
}

"$LASERCALD" --help >"$tmp/help.txt" 2>&1
check "lasercald --help: exit 0" test $? -eq 0
check "$PAGE formats without warnings" bash -c "groff -man -Tutf8 -ww -z $PAGE 2>&1 | (! grep -q .)"
options "${SOURCES[@]}" >"$tmp/options"
echo "     $(wc -l <"$tmp/options") options in ${SOURCES[*]}"
check "more than 25 options found" test "$(wc -l <"$tmp/options")" -gt 25
for o in --hand-sigma --pixel-sigma --robust --paper-start --redetect --no-report --threads --background \
	--saturation --dataset --resume --state-dir --socket --optimise --check-config; do
	check "the extractor finds $o" grep -qE -- "(^| )$o( |\$)" "$tmp/options"
done
missing "$tmp/help.txt" "$PAGE" "${SOURCES[@]}" >"$tmp/missing"
cat "$tmp/missing"
check "every option is in --help and in $PAGE" test ! -s "$tmp/missing"

# The checker fails when it should.
perl -0777 -pe 's/^\.BI \\-\\-saturation " DN"\n//m; s/\.RB \[ \\-\\-saturation\n\.IR DN \]\n//m' "$PAGE" >"$tmp/page.8"
check "the self-test page lost --saturation" bash -c "! grep -q 'saturation' '$tmp/page.8'"
missing "$tmp/help.txt" "$tmp/page.8" "${SOURCES[@]}" >"$tmp/m1"
check "a removed option is reported" grep -qx -- "--saturation: not in $tmp/page.8" "$tmp/m1"
sed -e 's/{ "robust", no_argument, NULL, .B. },/&\n\t\t{ "zoom-level", required_argument, NULL, '"'"'z'"'"' },/' \
	-e 's/"o:qhj:"/"o:qhj:z:"/' src/cli/solve.c >"$tmp/solve.c"
check "the self-test source has a new option -z, --zoom-level" bash -c "grep -q zoom-level '$tmp/solve.c' && grep -q 'o:qhj:z:' '$tmp/solve.c'"
missing "$tmp/help.txt" "$PAGE" "$tmp/solve.c" >"$tmp/m2"
check "a new option is reported (--help)" grep -qx -- "--zoom-level -z: not in --help" "$tmp/m2"
check "... (the page, both spellings)" bash -c "grep -qx -- '--zoom-level: not in $PAGE' '$tmp/m2' && grep -qx -- '-z: not in $PAGE' '$tmp/m2'"
check "... and nothing else" test "$(wc -l <"$tmp/m2")" -eq 3

finish
