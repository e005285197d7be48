"""Reference ATE figures from evo itself, for tests/evo_agreement.rs.

usage: evo_reference.py GT EST se3|sim3 MAX_DT
prints a JSON object with rmse, mean, median, std, min, max, pairs and scale.
"""
import json
import sys

from evo.core import metrics, sync
from evo.tools import file_interface


def main():
    gt_path, est_path, mode, max_dt = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    ref = file_interface.read_tum_trajectory_file(gt_path)
    est = file_interface.read_tum_trajectory_file(est_path)
    ref, est = sync.associate_trajectories(ref, est, max_diff=max_dt)
    rotation, translation, scale = est.align(ref, correct_scale=(mode == "sim3"))
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    stats = ape.get_all_statistics()
    out = {k: float(stats[k]) for k in ("rmse", "mean", "median", "std", "min", "max")}
    out["pairs"] = int(est.num_poses)
    out["scale"] = float(scale)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
