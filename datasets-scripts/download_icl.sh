#!/usr/bin/env bash
# Downloads and unpacks the ICL-NUIM sequences of the dissertation's Table 5.1 (office 0–2,
# living room 0–2) in their TUM-compatible release, with their ground truth, for users with
# internet access.
#
#   datasets-scripts/download_icl.sh [DEST]        (default DEST: ./datasets/icl)
#
# Then: cnnslam info --dataset DEST/living_room_traj0_frei_png
# The reader uses ICL's intrinsics (481.20, -480.0, 319.5, 239.5) and converts the negative-fy
# convention (see docs/datasets.md). Never overwrites: existing folders are skipped.
set -euo pipefail
dest="${1:-datasets/icl}"
base="https://www.doc.ic.ac.uk/~ahanda"
command -v curl >/dev/null || { echo "error: curl is needed" >&2; exit 1; }
mkdir -p "$dest"

fetch() { # url file: download to file via a .part file; fails loudly
  curl -fL --retry 3 -o "$2.part" "$1" && mv "$2.part" "$2"
}

for kind in living_room office_room; do
  for i in 0 1 2; do
    name="${kind}_traj${i}_frei_png"
    dir="$dest/$name"
    if [ -e "$dir" ]; then
      echo "skip $name (exists)"
      continue
    fi
    echo "download $name"
    fetch "$base/$name.tar.gz" "$dest/$name.tar.gz"
    mkdir -p "$dir"
    tar -xzf "$dest/$name.tar.gz" -C "$dir"
    rm "$dest/$name.tar.gz"
    # Some archives unpack into a subfolder: flatten it.
    if [ ! -f "$dir/associations.txt" ] && [ -f "$dir/$name/associations.txt" ]; then
      mv "$dir/$name"/* "$dir/" && rmdir "$dir/$name"
    fi
    [ -f "$dir/associations.txt" ] || { echo "error: $dir has no associations.txt" >&2; exit 1; }
    # Ground truth: shipped separately, under one of two names.
    if ! ls "$dir"/*.gt.freiburg >/dev/null 2>&1; then
      if [ "$kind" = living_room ]; then gt="livingRoom${i}.gt.freiburg"; else gt="traj${i}.gt.freiburg"; fi
      fetch "$base/VaFRIC/$gt" "$dir/$gt" || fetch "$base/$gt" "$dir/$gt" ||
        echo "warning: no ground truth found for $name; put its *.gt.freiburg into $dir" >&2
    fi
  done
done
echo "done: $dest"
