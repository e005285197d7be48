#!/usr/bin/env bash
# Downloads and unpacks the TUM RGB-D sequences used in the dissertation's Table 5.1 (and the
# two whose ground truth ships in configs/trajectories), for users with internet access.
#
#   datasets-scripts/download_tum.sh [DEST]        (default DEST: ./datasets/tum)
#
# Then: cnnslam info --dataset DEST/rgbd_dataset_freiburg3_long_office_household
# The fr1/fr2/fr3 intrinsics are chosen from the folder name; fr1 and fr2 images are undistorted
# by the reader. Never overwrites: a sequence folder that already exists is skipped.
set -euo pipefail
dest="${1:-datasets/tum}"
base="https://cvg.cit.tum.de/rgbd/dataset"
sequences=(
  "freiburg3/rgbd_dataset_freiburg3_long_office_household"            # Table 5.1 TUM seq1
  "freiburg3/rgbd_dataset_freiburg3_nostructure_texture_near_withloop" # Table 5.1 TUM seq2
  "freiburg3/rgbd_dataset_freiburg3_structure_texture_far"            # Table 5.1 TUM seq3
  "freiburg1/rgbd_dataset_freiburg1_xyz"
  "freiburg2/rgbd_dataset_freiburg2_desk"
)
command -v curl >/dev/null || { echo "error: curl is needed" >&2; exit 1; }
mkdir -p "$dest"
for s in "${sequences[@]}"; do
  name="${s##*/}"
  if [ -e "$dest/$name" ]; then
    echo "skip $name (exists)"
    continue
  fi
  echo "download $name"
  curl -fL --retry 3 -o "$dest/$name.tgz.part" "$base/$s.tgz"
  mv "$dest/$name.tgz.part" "$dest/$name.tgz"
  tar -xzf "$dest/$name.tgz" -C "$dest"
  rm "$dest/$name.tgz"
  [ -f "$dest/$name/rgb.txt" ] || { echo "error: $dest/$name has no rgb.txt after unpacking" >&2; exit 1; }
done
echo "done: $dest"
