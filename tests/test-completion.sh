#!/bin/bash
# test-completion.sh: the bash completion of completion/gsc, driven as bash
# drives it (COMP_WORDS, COMP_CWORD), against the built commands, and the
# man pages made by help2man.  Skipped (77) without bash-completion.
# Usage: test-completion.sh BUILD_DIR SOURCE_DIR
set -u
B=${1:?build dir}
S=${2:?source dir}
BC=/usr/share/bash-completion/bash_completion
[ -r "$BC" ] || { echo "bash-completion not installed: skipped"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/gsc-comp-XXXXXX")
trap 'rm -rf "$T"' EXIT
. "$S/tests/cli-lib.sh"
export PATH="$B/cli:$PATH"
. "$BC"
. "$S/completion/gsc"
"$B/cli/gsc-gen" --dataset "$T/set" --count 1 >/dev/null 2>&1
cd "$T" || exit 1
gsc-index build --quiet set >/dev/null 2>&1

# complete WORD...: the completions of the last word of the line.
complete_line() {
	COMP_WORDS=("$@")
	COMP_CWORD=$((${#COMP_WORDS[@]} - 1))
	COMP_LINE="$*"
	COMP_POINT=${#COMP_LINE}
	COMPREPLY=()
	_gsc "${COMP_WORDS[0]}" "${COMP_WORDS[COMP_CWORD]}" "${COMP_WORDS[COMP_CWORD - 1]}"
	printf '%s\n' "${COMPREPLY[@]}" >"$T/out"
}

complete_line gsc-index ""
has "build" "$T/out"; has "matrix" "$T/out"; has "eval" "$T/out"
complete_line gsc-index ma
[ "$(cat "$T/out")" = "matrix" ] && ok || bad "gsc-index ma -> $(cat "$T/out")"
complete_line gsc-query --to
has "--top" "$T/out"
complete_line gsc-match --desc
has "--descriptor" "$T/out"
complete_line gsc-match --descriptor ""
has "gsc+sc" "$T/out"; has "cmap" "$T/out"
complete_line gsc-query --rerank d
[ "$(cat "$T/out")" = "diffusion" ] && ok || bad "--rerank d -> $(cat "$T/out")"
complete_line gsc-query --name ha
has "hand-1.png" "$T/out"
complete_line gsc-index remove st
has "star-1.png" "$T/out"
complete_line gsc-gen h
has "hand" "$T/out"
complete_line gsc-match set/hand
has "set/hand-1.png" "$T/out"
complete_line gsc-index matrix --np
has "--npy" "$T/out"

# Man pages: made from --help, with the name line and the environment.
for m in gsc-match gsc-index gsc-query gsc-gen gsc-serve; do
	f="$B/man/$m.1"
	if [ -s "$f" ]; then ok; else bad "$f missing"; continue; fi
	has ".SH NAME" "$f"
	has "GSC_DB" "$f"
	has "\-\-version" "$f"
done
has "\-\-npy" "$B/man/gsc-index.1"
finish
