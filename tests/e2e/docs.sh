#!/usr/bin/env bash
# Every file the documentation cites exists, so the README, the man pages and
# doc/ never point at a missing file again. Checked in README.md, doc/*.md and
# man/*: every repository path (src/..., include/..., drivers/..., tests/...,
# tools/..., config/..., doc/..., man/..., mk/...; globs, {a,b} and <name>
# placeholders expanded), every relative Markdown link, and every #anchor of a
# link into a Markdown file (GitHub's heading slugs). The checker is also
# shown to fail on a page citing a missing file, link and anchor.
set -u
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# check_docs ROOT FILE...: prints "FILE: cites missing PATH" per miss; exit 1 on any.
check_docs() {
	perl -e '
		use strict; use warnings;
		my $root = shift @ARGV;
		my $bad = 0;
		my %slugs;
		sub slugs {
			my ($f) = @_;
			return $slugs{$f} if $slugs{$f};
			my %s;
			local $/ = "\n";
			if (open my $h, "<", $f) {
				my $fence = 0;
				while (<$h>) {
					$fence = !$fence if /^```/;
					next if $fence || !/^#+\s+(.*?)\s*$/;
					my $t = lc $1;
					$t =~ s/[^a-z0-9 _-]//g;
					$t =~ tr/ /-/;
					$s{$t} = 1;
				}
			}
			return $slugs{$f} = \%s;
		}
		# A <placeholder> matches anything; one naming a file still to be
		# made (tests/fuzz/regressions/<name>/) needs its directory only.
		sub exists_glob {
			my ($p) = @_;
			(my $g = $p) =~ s/<[^>]*>/*/g;
			return 1 if grep { -e } glob("$root/$g");
			return $p =~ m{^(.*/)[^/]*<} && -d "$root/$1";
		}
		for my $file (@ARGV) {
			open my $h, "<", $file or die "$file: $!";
			local $/; my $text = <$h>; close $h;
			(my $dir = $file) =~ s{[^/]*$}{};
			if ($file =~ m{(^|/)man/}) {           # groff: fonts and escapes
				$text =~ s/\\f[BIRP]//g;
				$text =~ s/\\-/-/g;
				$text =~ s/\\&//g;
			}
			my %seen;
			while ($text =~ m{(?<![\w/.\$\)-])((?:src|include|drivers|tests|tools|config|doc|man|mk)/[\w./{},*<>+-]*)}g) {
				my $p = $1;
				$p =~ s/[.,:;]+$//;
				next if $seen{$p}++;
				if (!exists_glob($p)) { print "$file: cites missing $p\n"; $bad = 1; }
			}
			while ($text =~ m{\]\(([^)\s]+)\)}g) {
				my $l = $1;
				next if $l =~ m{^[a-z]+:}i;        # http:, mailto:
				my ($path, $anchor) = split /#/, $l, 2;
				my $target = $path eq "" ? $file : "$dir$path";
				if (!-e $target) { print "$file: links to missing $l\n"; $bad = 1; next; }
				if (defined $anchor && $target =~ /\.md$/ && !slugs($target)->{$anchor}) {
					print "$file: links to missing anchor $l\n"; $bad = 1;
				}
			}
		}
		exit $bad;
	' "$@"
}

fails=0
if check_docs "$ROOT" README.md doc/*.md man/*; then
	echo "ok   - every path and link in README.md, doc/*.md and man/* exists"
else
	echo "FAIL - the documentation cites missing files (above)"
	fails=$((fails + 1))
fi
for f in doc/README.md doc/formats.md doc/protocol.md doc/architecture.md doc/reliability.md; do
	if [ -e "$f" ]; then echo "ok   - $f exists"; else echo "FAIL - $f missing"; fails=$((fails + 1)); fi
done
if grep -rn 'DESIGN\.md' README.md doc man src include drivers tools tests config 2>/dev/null |
	grep -v '^tests/e2e/docs.sh:'; then
	echo "FAIL - the files above cite DESIGN.md, which is not in the repository"
	fails=$((fails + 1))
else
	echo "ok   - nothing cites DESIGN.md"
fi

# The checker itself fails on a missing path, a missing link and a missing anchor.
mkdir -p "$tmp/doc"
for bad in 'see `src/no_such_file.c`' 'see [x](nothere.md)' 'see [x](t.md#no-such-heading)' \
	'.B tests/e2e/no_such.sh'; do
	printf '# t\n\n%s\n' "$bad" >"$tmp/doc/t.md"
	if check_docs "$ROOT" "$tmp/doc/t.md" >"$tmp/out" 2>&1; then
		echo "FAIL - the checker accepted: $bad"
		fails=$((fails + 1))
	else
		echo "ok   - the checker refuses: $bad ($(head -n 1 "$tmp/out" | sed 's|.*: ||'))"
	fi
done
printf '# t\n\nsee `src/main.c`, `drivers/camera/{sim,files}.c`, `tests/fuzz/fuzz_<name>.c`, [a](t.md#t)\n' \
	>"$tmp/doc/t.md"
if check_docs "$ROOT" "$tmp/doc/t.md"; then
	echo "ok   - the checker accepts existing paths, braces, placeholders and anchors"
else
	echo "FAIL - the checker refused a page citing existing files"
	fails=$((fails + 1))
fi
[ $fails -eq 0 ]
