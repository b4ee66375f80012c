"""Copy the BMC-RIC running data (CC BY 4.0) into data/bmc-ric/ in the form the data layer reads.

    python scripts/bundle_bmc_ric.py [--data ../shared/datasets/bmc-ric-running] [--out data/bmc-ric]

Kept, byte-identical (so provenance.tsv's git blobs still verify): the 46 ``angles/*angs.txt``
tables, ``metadata.csv``, ``bmc_to_rbds_match.csv``, ``RBDSinfo.txt``, ``LICENSE.txt``.
Dropped (not read by biomotion.read_bmc_ric): ``RBDS001processed.txt``,
``metadata_trials_2024.txt``.  Writes ``README.md`` with the attribution the license requires.
The folder is built beside the target and renamed at the end.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEEP = ("metadata.csv", "bmc_to_rbds_match.csv", "RBDSinfo.txt", "LICENSE.txt")

README = """# BMC-RIC treadmill running (real data, CC BY 4.0)

46 runners (23 BMC + 23 RIC), one treadmill speed (~2.5 m/s), time-normalised (101-point)
right hip, knee and ankle 3-D angles of 13-75 strides per runner, with age, height and mass.
Read it with `biomotion.load_cohort("bmc-ric")` or `biomotion.read_bmc_ric("data/bmc-ric")`.

## Source and attribution
Files copied unchanged from the public repository regifukuchi/BMC-RIC-running-biomechanics
(commits 72bc4ce and 8970ddf; `provenance.tsv` lists each file's origin and git blob).
BMC runners are a subset of: Fukuchi RK, Fukuchi CA, Duarte M (2017). A public data set of
running biomechanics and the effects of running speed on lower extremity kinematics and
kinetics. PeerJ 5:e3298. doi:10.7717/peerj.3298.

## License
Creative Commons Attribution 4.0 International (`LICENSE.txt`).  Changes made here: none to
the kept files; `RBDS001processed.txt` and `metadata_trials_2024.txt` of the source folder were
left out (not used).  `bmc_to_rbds_match.csv` (each BMC runner matched to an RBDS subject by
identical age, height and mass; all men) is an inference by the data's curators for this
project, not a mapping published by the authors; RIC runners' sex is unknown.

Made by `python scripts/bundle_bmc_ric.py`.
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path,
                        default=ROOT.parent / "shared" / "datasets" / "bmc-ric-running")
    parser.add_argument("--out", type=Path, default=ROOT / "data" / "bmc-ric")
    args = parser.parse_args(argv)
    angles = sorted((args.data / "angles").glob("*angs.txt"))
    if len(angles) != 46:
        print(f"error: {args.data / 'angles'} has {len(angles)} *angs.txt files; expected 46",
              file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".bmc-ric.tmp-", dir=args.out.parent))
    try:
        tmp.chmod(0o755)
        (tmp / "angles").mkdir()
        for p in angles:
            shutil.copyfile(p, tmp / "angles" / p.name)
        for name in KEEP:
            shutil.copyfile(args.data / name, tmp / name)
        kept = {f"angles/{p.name}" for p in angles} | set(KEEP)
        lines = (args.data / "provenance.tsv").read_text().splitlines(keepends=True)
        (tmp / "provenance.tsv").write_text(
            "".join([lines[0]] + [ln for ln in lines[1:] if ln.split("\t")[0] in kept]))
        (tmp / "README.md").write_text(README)
        if args.out.exists():
            shutil.rmtree(args.out)
        os.replace(tmp, args.out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    print(f"wrote {args.out}: {len(angles)} angle tables + {', '.join(KEEP)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
