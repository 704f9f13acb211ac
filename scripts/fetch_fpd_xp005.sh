#!/usr/bin/env bash
# Fetch the real fpd-xp005 frames (experiment XP005 "focal range determination" of the public
# repository firepick1/fpd-vision, MIT licence, (c) 2014 firepick1) into DEST, laid out as
#
#   DEST/img/rep{N}/img{n}/XP005_Z{Z}X0Y0@{N}#{n}.jpg   (plus files.csv, gridx.csv in img1)
#   DEST/LICENSE            the upstream licence
#   DEST/SOURCE-README.md   the upstream description (XP005-focal-range/README.md)
#
# which is what blurlib.io.datasets.load_fpd_xp005 reads. Upstream the frames live in
# XP005-focal-range/img/rep{1,2,3}/img{1,2,3}/; the figures and the separate neopixel-lit
# series in XP005-focal-range/img/ are not copied. Only a sparse, blob-filtered clone of that
# one folder is downloaded (about 120 MB of JPEGs for the three repetitions, plus the
# folder's figures).
#
# Usage: scripts/fetch_fpd_xp005.sh DEST        (make data-real uses DEST=data/fpd-xp005)
# Needs git >= 2.25 and internet access. DEST may already hold the repository's sample (or
# an earlier fetch): files that are already there must be byte-identical to upstream's and
# are kept; the missing ones are added. A file that differs stops the script, unchanged.
# The frames keep their own licence: what this adds to data/fpd-xp005 stays untracked.
set -euo pipefail

REPO_URL="${FPD_VISION_URL:-https://github.com/firepick1/fpd-vision}"
FOLDER="XP005-focal-range"

die() { echo "fetch_fpd_xp005: error: $*" >&2; exit 1; }

[ $# -eq 1 ] || die "usage: $0 DEST"
DEST="$1"
[ -n "$DEST" ] || die "DEST is empty"
if [ -e "$DEST" ] && [ ! -d "$DEST" ]; then
  die "DEST '$DEST' exists and is not a folder"
fi
command -v git >/dev/null 2>&1 || die "git not found; install git >= 2.25 (sparse-checkout)"

DEST_PARENT="$(dirname -- "$DEST")"
mkdir -p -- "$DEST_PARENT"
# the temporary clone lives outside the repository (system temp dir) and is always removed
TMP="$(mktemp -d "${TMPDIR:-/tmp}/fetch_fpd_xp005.XXXXXX")"
cleanup() { rm -rf -- "$TMP"; }
trap cleanup EXIT INT TERM

echo "fetch_fpd_xp005: sparse clone of $REPO_URL ($FOLDER) ..."
git clone --quiet --depth 1 --filter=blob:none --sparse "$REPO_URL" "$TMP/fpd-vision" \
  || die "git clone of $REPO_URL failed (no internet access, or the repository moved?)"
git -C "$TMP/fpd-vision" sparse-checkout set "$FOLDER" \
  || die "git sparse-checkout set $FOLDER failed (git >= 2.25 needed)"

SRC="$TMP/fpd-vision/$FOLDER"
[ -d "$SRC" ] || die "the clone has no folder $FOLDER; the upstream layout changed"

# Find the folder that holds rep1, rep2, ...: expected $SRC/img; otherwise search for it.
IMG=""
if [ -d "$SRC/img/rep1" ]; then
  IMG="$SRC/img"
else
  rep1="$(find "$SRC" -maxdepth 4 -type d -name 'rep1' -print -quit)"
  if [ -n "$rep1" ]; then
    IMG="$(dirname -- "$rep1")"
    echo "fetch_fpd_xp005: note: repetition folders found in ${IMG#"$TMP/fpd-vision/"}, not $FOLDER/img" >&2
  fi
fi
if [ -z "$IMG" ]; then
  echo "fetch_fpd_xp005: folders under $FOLDER (depth 2):" >&2
  (cd "$SRC" && find . -maxdepth 2 -type d | sort | sed 's/^/  /') >&2
  die "no rep1 folder (img/rep1/img1/XP005_Z*.jpg expected) in $FOLDER; lay DEST out by hand as img/rep{N}/img{n}/"
fi

# Check every repetition has img1..img3 with XP005 frames before touching DEST.
reps=()
for r in "$IMG"/rep*; do
  [ -d "$r" ] || continue
  for n in 1 2 3; do
    count="$(find "$r/img$n" -maxdepth 1 -name 'XP005_Z*.jpg' 2>/dev/null | wc -l)"
    [ "$count" -gt 0 ] || die "$(basename -- "$r")/img$n holds no XP005_Z*.jpg frames; upstream layout changed"
  done
  reps+=("$(basename -- "$r")")
done
[ ${#reps[@]} -gt 0 ] || die "no rep* folders in ${IMG#"$TMP/fpd-vision/"}"

STAGE="$TMP/stage"
mkdir -p "$STAGE/img"
for r in "${reps[@]}"; do
  mv -- "$IMG/$r" "$STAGE/img/$r"
done
if [ -f "$TMP/fpd-vision/LICENSE" ]; then
  cp -- "$TMP/fpd-vision/LICENSE" "$STAGE/LICENSE"
else
  echo "fetch_fpd_xp005: warning: no LICENSE at the repository root; the data is MIT, (c) 2014 firepick1" >&2
fi
if [ -f "$SRC/README.md" ]; then
  cp -- "$SRC/README.md" "$STAGE/SOURCE-README.md"
fi
{
  echo "fpd-xp005: frames of experiment XP005 of $REPO_URL (folder $FOLDER), unchanged."
  echo "Licence: MIT, Copyright (c) 2014 firepick1 (see LICENSE)."
  echo "Fetched by blurlib scripts/fetch_fpd_xp005.sh on $(date -u +%Y-%m-%dT%H:%M:%SZ),"
  echo "commit $(git -C "$TMP/fpd-vision" rev-parse HEAD)."
  echo "Repetitions: ${reps[*]}. Not to be committed to the blurlib repository."
} > "$STAGE/FETCHED.txt"

# Merge the staged tree into DEST: every file already in DEST must equal upstream's (the
# repository's sample is upstream's bytes); check them all before adding anything.
(cd "$STAGE" && find . -type f ! -name FETCHED.txt) | sort > "$TMP/files.txt"
while IFS= read -r f; do
  if [ -e "$DEST/$f" ] && ! cmp -s -- "$STAGE/$f" "$DEST/$f"; then
    die "$DEST/${f#./} differs from upstream's file; nothing was changed (move it away to re-fetch)"
  fi
done < "$TMP/files.txt"
added=0
while IFS= read -r f; do
  if [ ! -e "$DEST/$f" ]; then
    mkdir -p -- "$(dirname -- "$DEST/$f")"
    mv -- "$STAGE/$f" "$DEST/$f.part" && mv -- "$DEST/$f.part" "$DEST/$f"
    added=$((added + 1))
  fi
done < "$TMP/files.txt"
mv -- "$STAGE/FETCHED.txt" "$DEST/FETCHED.txt"
total="$(find "$DEST/img" -name 'XP005_Z*.jpg' | wc -l)"
echo "fetch_fpd_xp005: $DEST now holds ${reps[*]}: $total frames ($added files added)"
