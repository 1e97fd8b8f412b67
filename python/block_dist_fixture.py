"""Writes crates/sim/tests/fixtures/metadrive_block_dist.json: the block types MetaDrive 0.4.3's
BIG samples from and their probabilities, for crates/sim/tests/maps.rs (issue 16 section 5:
can BIG draw the `y`/`Y` bottleneck blocks under any documented config?). Run with the venv's
Python from the repository root:

    .venv/bin/python python/block_dist_fixture.py [OUT.json]

It records, from MetaDrive's own objects:
  default_config   the class MetaDriveEnv's `block_dist_config` defaults to;
  versions         per distribution version, whether PGBlockDistConfig accepts it (BIG
                   always asks for the default, "v2"), and if so its blocks in order as
                   [class name, ID, probability];
  sampled          the block IDs BIG placed over `SEEDS` random maps of the default config
                   (map=3), with counts.
"""

import json
import os
import sys
from collections import Counter

SEEDS = range(0, 300)


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "crates/sim/tests/fixtures/metadrive_block_dist.json"
    os.dup2(2, 1)  # MetaDrive prints; keep them off our stdout
    from importlib.metadata import version

    from metadrive.component.algorithm.blocks_prob_dist import PGBlockDistConfig
    from metadrive.envs.metadrive_env import MetaDriveEnv
    from metadrive.utils.registry import get_metadrive_class

    default = MetaDriveEnv.default_config()["block_dist_config"]
    versions = {}
    for v in ["v1", "v2"]:
        try:
            names = PGBlockDistConfig.all_blocks(v)
            probs = PGBlockDistConfig.block_probability(v)
            versions[v] = {"accepted": True,
                           "blocks": [[n, get_metadrive_class(n).ID, float(p)] for n, p in zip(names, probs)]}
        except ValueError as e:
            versions[v] = {"accepted": False, "error": str(e)}
    env = MetaDriveEnv(dict(num_scenarios=len(SEEDS), start_seed=SEEDS[0], traffic_density=0.0, log_level=40))
    counts = Counter()
    try:
        for s in SEEDS:
            env.reset(seed=s)
            counts.update(b.ID for b in env.current_map.blocks[1:])
    finally:
        env.close()
    out = {"metadrive_version": version("metadrive-simulator"), "default_config": default.__name__, "versions": versions,
           "sampled": {"seeds": len(SEEDS), "counts": dict(sorted(counts.items()))}}
    with open(out_path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
