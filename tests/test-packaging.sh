#!/bin/sh
# test-packaging.sh: what a program built against the installed libraries
# sees.  The pkg-config files name neither cairo nor glib (the generator
# and its rendering live outside libgsc); a program compiled with
# 'pkg-config --cflags --libs gsc-index' (the uninstalled .pc files of the
# build tree) links and reports the version the commands report.
# Usage: test-packaging.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-pkg-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "${2:?source dir}/tests/cli-lib.sh"
command -v pkg-config >/dev/null && command -v cc >/dev/null ||
	{ echo "pkg-config or cc missing: skipped"; exit 77; }
export PKG_CONFIG_PATH="$B/meson-uninstalled"
for pc in gsc gsc-index; do
	flags=$(pkg-config --cflags --libs "$pc") || { bad "pkg-config $pc failed"; continue; }
	case $flags in
	*cairo* | *glib* | *pixman*) bad "pkg-config $pc names cairo or glib: $flags" ;;
	*) ok ;;
	esac
done
cat >"$T/v.c" <<'C'
#include <stdio.h>
#include <string.h>
#include <gsc.h>
#include <gsc-query.h>
int main(void)
{
	struct gsc_query_opts q;
	gsc_query_opts_init(&q);
	printf("%s\n", gsc_version());
	return strcmp(GSC_VERSION, gsc_version()) != 0 || q.top == 0;
}
C
# shellcheck disable=SC2046
if cc -o "$T/v" "$T/v.c" $(pkg-config --cflags --libs gsc-index gsc) 2>"$T/err"; then ok; else
	bad "a program does not build against gsc-index"; cat "$T/err" >&2; fi
LD_LIBRARY_PATH="$B/core:$B/index" "$T/v" >"$T/out" && ok || bad "the program failed"
"$B/cli/gsc-match" --version | grep -qF " $(cat "$T/out")" && ok ||
	bad "gsc_version() $(cat "$T/out") is not the commands' version"
finish
