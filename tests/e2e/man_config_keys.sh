#!/usr/bin/env bash
# Every configuration key the parser accepts is documented in
# man/lasercald.yaml.5, so the page cannot silently fall behind the code.
# The keys come from the sources: the key tables (NAME_keys[] = {...}) passed
# to lc_config_check_keys, the lc_config_opt_*(d, map, PATH, "key", ...)
# calls, and the strcmp(key, "...") chains (staubli). A key is documented
# when its section of the page has a tagged paragraph for it (.TP then
# .B KEY); a driver's keys must be in its own section (.SS "camera: driver
# v4l2", "robot: driver staubli", ...), src/formats/config.c's anywhere. The checker
# is also shown to fail: on a page with a key removed and on a source with
# an undocumented key. The page must format without groff warnings.
set -u
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
PAGE=man/lasercald.yaml.5
SOURCES=(src/formats/config.c drivers/*/*.c)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}

# keys SOURCE: the keys it accepts, one a line
keys() {
	perl -0777 -ne '
		my %k;
		while (/\w+_keys\[\]\s*=\s*\{(.*?)\}/sg) { my $t = $1; $k{$1} = 1 while $t =~ /"(\w+)"/g; }
		$k{$1} = 1 while /lc_config_opt_\w+\(\s*\w+\s*,\s*\w+\s*,\s*[^,]+,\s*"(\w+)"/g;
		$k{$1} = 1 while /strcmp\(\s*key\s*,\s*"(\w+)"\s*\)/g;
		print "$_\n" for sort keys %k;' "$1"
}

# section SOURCE: the .SS title a source's keys belong to ("" = the whole page)
section() {
	case $1 in
	*/drivers/camera/*.c | drivers/camera/*.c) echo "camera: driver $(basename "$1" .c)" ;;
	*/drivers/robot/*.c | drivers/robot/*.c) echo "robot: driver $(basename "$1" .c)" ;;
	*) echo "" ;;
	esac
}

# missing PAGE SOURCE...: print "SOURCE: KEY" for every undocumented key
missing() {
	local page=$1 src title key; shift
	for src in "$@"; do
		title=$(section "$src")
		for key in $(keys "$src"); do
			perl -0777 -e '
				my ($title, $key) = @ARGV[1, 2];
				open my $f, "<", $ARGV[0] or die "$ARGV[0]: $!\n";
				local $/; my $t = <$f>;
				if ($title ne "") {
					$t =~ /^\.SS "\Q$title\E"\n(.*?)(?=^\.S[SH] |\z)/ms or exit 1;
					$t = $1;
				}
				exit($t =~ /^\.TP\n\.B[RI]? "?\Q$key\E"?(?:[ \n])/m ? 0 : 1);' "$page" "$title" "$key" ||
				echo "$src: key '$key' not documented${title:+ in section \"$title\"}"
		done
	done
}

check "$PAGE formats without warnings" bash -c "groff -man -Tutf8 -ww -z $PAGE 2>&1 | (! grep -q .)"

n_total=0
for src in "${SOURCES[@]}"; do
	n=$(keys "$src" | wc -l)
	n_total=$((n_total + n))
	echo "     $src: $n keys"
	# the parser and every driver that checks its options have keys to find
	if [ "$src" = src/formats/config.c ] || grep -q '\.check_options *=' "$src"; then
		check "keys found in $src" test "$n" -ge 2
	fi
	title=$(section "$src")
	if [ -n "$title" ] && [ "$n" -gt 0 ]; then
		check "section \"$title\" exists" grep -q "^\.SS \"$title\"\$" "$PAGE"
	fi
done
check "more than 80 keys found in all ($n_total)" test "$n_total" -gt 80

missing "$PAGE" "${SOURCES[@]}" >"$tmp/missing"
cat "$tmp/missing"
check "every key the parser accepts is documented" test ! -s "$tmp/missing"

# The checker fails when it should: a page without the v4l2 driver's
# timeout, and a driver with a key the page lacks.
perl -0777 -pe 's/(^\.SS "camera: driver v4l2"\n.*?)^\.TP\n\.B timeout\n/$1/ms' "$PAGE" >"$tmp/page.5"
check "the self-test page lost a key" bash -c "! cmp -s '$PAGE' '$tmp/page.5'"
missing "$tmp/page.5" drivers/camera/v4l2.c >"$tmp/m1"
check "a removed key is reported" grep -qx "drivers/camera/v4l2.c: key 'timeout' not documented in section \"camera: driver v4l2\"" "$tmp/m1"
mkdir -p "$tmp/drivers/camera"
sed 's/"timeout", "controls"/"timeout", "zoom_level", "controls"/' drivers/camera/v4l2.c >"$tmp/drivers/camera/v4l2.c"
missing "$PAGE" "$tmp/drivers/camera/v4l2.c" >"$tmp/m2"
check "an undocumented new key is reported" grep -q "key 'zoom_level' not documented" "$tmp/m2"
check "... and nothing else" test "$(wc -l <"$tmp/m2")" -eq 1

[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
