"""Writes crates/sim/tests/fixtures/metadrive_respawns.json: MetaDrive 0.4.3's respawn-mode
respawns, in the order they draw, for crates/sim/tests/seed_exact.rs (issue 16). Run with the
venv's Python from the repository root:

    .venv/bin/python python/respawn_fixture.py [OUT.json]

Config: MetaDriveEnv defaults with respawn traffic at density 0.3, seeds 0-9, `STEPS` steps
each; the ego brakes at its spawn and its crashes do not end the episode. A respawned car is a
new vehicle appended to the traffic manager's list, so the new names after a step, in list
order, are that step's respawns in draw order. Per seed: [step, spawn lane "from,to,index",
spawn longitude [m], class key] per respawn.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from export_scenario import CLASSES, braking_respawn_env, write_fixture  # noqa: E402

SEEDS = range(0, 10)
STEPS = 300


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "crates/sim/tests/fixtures/metadrive_respawns.json"
    os.dup2(2, 1)  # MetaDrive prints; keep them off our stdout
    env = braking_respawn_env(SEEDS)
    out = []
    try:
        for seed in SEEDS:
            env.reset(seed=seed)
            traffic = env.engine.traffic_manager
            seen = set(v.name for v in traffic._traffic_vehicles)
            events = []
            for step in range(1, STEPS + 1):
                env.step([0.0, -1.0])
                for v in traffic._traffic_vehicles:
                    if v.name not in seen:
                        seen.add(v.name)
                        lane = v.config["spawn_lane_index"]
                        events.append([step, "%s,%s,%d" % (lane[0], lane[1], lane[2]), float(v.config["spawn_longitude"]),
                                       CLASSES.get(type(v).__name__, type(v).__name__)])
            out.append({"seed": seed, "respawns": events})
            print(seed, len(events), file=sys.stderr)
    finally:
        env.close()
    write_fixture(out_path, out)


if __name__ == "__main__":
    main()
