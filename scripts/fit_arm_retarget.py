"""Retarget OpenSim arm coordinates onto the canonical skeleton (issue 10, item 4).

Run from the repository root (reads ../shared/datasets/hamner2013-running):

    python scripts/fit_arm_retarget.py [--data DIR] [--out data/calibration]

The same shoulder and elbow coordinates put the hands in different places on
two skeletons.  Hamner & Delp's arms are Holzbaur et al.'s (2005) upper
extremity: shoulder centres 0.17 m from the thorax midline (0.094 H for the
1.80 m generic model), an elbow 0.29 m below them with a carrying offset.  The
canonical skeleton has Winter's biacromial shoulders (0.1295 H) and a
straight arm, so Hamner's coordinates put its hands 0.037-0.040 H further
from the trunk than the Holzbaur arm does.

This script poses the Holzbaur arm (joint centres and axes of the gait2392
full-body model, scaled by height / 1.80 m) with each Hamner trial's
``arm_flex``, ``arm_add``, ``arm_rot`` and ``elbow_flex``, takes the mid-hand's
distance from the thorax midplane as the real one, and fits one constant
offset of the canonical shoulder's adduction and internal rotation (the same
on both sides, mirrored) that makes the canonical hands match, by least
squares over every frame of the 32 trials.  ``biomotion.io._opensim`` adds
the offsets (:data:`ARM_RETARGET_DEG`); this script writes them, the fit's
residual and the real range of the hands' distance to ``arms.json``.

Holzbaur KR, Murray WM, Delp SL (2005). A model of the upper extremity for
simulating musculoskeletal surgery and analyzing neuromuscular control. Ann
Biomed Eng 33(6):829-840.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import biomotion
from biomotion import ARM_RETARGET_DEG, atomic_write, read_mot_table

ROOT = Path(__file__).resolve().parents[1]
#: Holzbaur arm of the gait2392 full-body model (m, generic 1.80 m model): shoulder centre
#: in the thorax frame, elbow centre in the humerus, wrist in the forearm, mid-hand below it.
SHOULDER = (0.003155, 0.3715, 0.17)
ELBOW = (0.013144, -0.286273, -0.009595)
WRIST = (-0.008797, -0.235841, 0.01361)
MID_HAND = (0.0, -0.07, 0.0)
MODEL_HEIGHT_M = 1.80
SEG = biomotion.SEGMENTS.index
VAR = biomotion.VARIABLES.index


def holzbaur_hand(coords: pd.DataFrame, height: float, side: str) -> np.ndarray:
    """Mid-hand distance from the thorax midplane (m) by the Holzbaur arm, per frame."""
    s = height / MODEL_HEIGHT_M
    m = 1.0 if side == "r" else -1.0  # the left arm mirrors z (axes -x, -y)
    flex, add, rot, elbow = (np.radians(coords[f"{c}_{side}"].to_numpy(float))
                             for c in ("arm_flex", "arm_add", "arm_rot", "elbow_flex"))
    arm = Rotation.from_euler("ZXY", np.column_stack([flex, m * add, m * rot]))
    mirror = np.array([1.0, 1.0, m])
    elbow_c = np.array(SHOULDER) * s * mirror + arm.apply(np.array(ELBOW) * s * mirror)
    fore = arm * Rotation.from_euler("Z", elbow[:, None])
    hand = elbow_c + fore.apply(np.array(WRIST) * s * mirror) + fore.apply(np.array(MID_HAND) * s)
    return np.abs(hand[:, 2])


def canonical_hand(values: np.ndarray, skeleton, side: str) -> np.ndarray:
    """Mid-hand distance from the thorax (T8) midplane (m) on the canonical skeleton."""
    rot, pos = skeleton.global_transforms(values)
    name = "RightHand" if side == "r" else "LeftHand"
    mid = pos[:, SEG(name)] + np.einsum("nij,j->ni", rot[:, SEG(name)],
                                        0.5 * skeleton.end_sites[name])
    rel = np.einsum("nji,nj->ni", rot[:, SEG("T8")], mid - pos[:, SEG("T8")])
    return np.abs(rel[:, 2])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path,
                        default=ROOT.parent / "shared" / "datasets" / "hamner2013-running")
    parser.add_argument("--out", type=Path,
                        default=ROOT / "data" / "calibration")
    parser.add_argument("--every", type=int, default=2, help="use every k-th frame")
    args = parser.parse_args(argv)
    subjects = pd.read_csv(args.data / "subjects.csv").set_index("subject")
    trials = []
    for path in sorted((args.data / "ik").glob("subject*_run*_ik_coords.mot")):
        subject = re.match(r"(subject\d+)_run", path.stem).group(1)
        height = float(subjects.loc[subject, "height_m"])
        coords = read_mot_table(path).iloc[::args.every]
        motion = biomotion.read_mot(path)
        values = motion.values[::args.every].copy()
        # undo the offsets read_mot applies, to fit them afresh
        for side, sign in (("Right", 1.0), ("Left", -1.0)):
            for axis, key in (("x", "adduction"), ("y", "internal_rotation")):
                values[:, VAR(f"{side}UpperArm.{axis}")] -= sign * ARM_RETARGET_DEG[key]
        trials.append((values, biomotion.Skeleton.from_height(height), height,
                       {s: holzbaur_hand(coords, height, s) for s in "rl"}))

    def residuals(offset):
        out = []
        for values, skeleton, height, real in trials:
            v = values.copy()
            for side, sign in (("Right", 1.0), ("Left", -1.0)):
                v[:, VAR(f"{side}UpperArm.x")] += sign * offset[0]
                v[:, VAR(f"{side}UpperArm.y")] += sign * offset[1]
            for s in "rl":
                out.append((canonical_hand(v, skeleton, s) - real[s]) / height)
        return np.concatenate(out)

    before = residuals([0.0, 0.0])
    fit = least_squares(residuals, [0.0, 0.0])
    after = residuals(fit.x)
    real = np.concatenate([np.concatenate([r["r"], r["l"]]) / h for _, _, h, r in trials])
    card = {
        "name": "arm retargeting: Hamner & Delp (2013) arm coordinates onto the canonical "
                "skeleton",
        "source": "Holzbaur KR, Murray WM, Delp SL (2005) Ann Biomed Eng 33(6):829-840 (arm "
                  "geometry, gait2392 full-body model); Hamner SR, Delp SL (2013) J Biomech "
                  "46(4):780-787 (coordinates)",
        "method": __doc__.split("\n\n")[3].replace("\n", " "),
        "offsets_deg": {"adduction": round(float(fit.x[0]), 2),
                        "internal_rotation": round(float(fit.x[1]), 2)},
        "rms_distance_H": {"before": round(float(np.sqrt(np.mean(before ** 2))), 4),
                           "after": round(float(np.sqrt(np.mean(after ** 2))), 4)},
        "hand_lateral_range_H": [round(float(real.min()), 4), round(float(real.max()), 4)],
        "n_trials": len(trials), "every_kth_frame": args.every,
    }
    with atomic_write(args.out / "arms.json") as fh:
        json.dump(card, fh, indent=1)
    print(json.dumps(card, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
