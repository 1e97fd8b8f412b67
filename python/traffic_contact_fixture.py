"""Writes crates/sim/tests/fixtures/metadrive_traffic_contacts.json: how often MetaDrive 0.4.3's
traffic cars touch each other, for crates/sim/tests/collisions.rs (issue 16 section 5). Run with
the venv's Python from the repository root:

    .venv/bin/python python/traffic_contact_fixture.py [OUT.json]

Config: MetaDriveEnv defaults with respawn traffic at density 0.3 (cars drive from the start,
whatever the ego does), seeds 0-19, `STEPS` steps each; the ego brakes at its spawn and its
crashes do not end the episode. Per seed: [seed, car-steps (traffic cars in the world, summed
over steps), contact car-steps (of those, the ones whose `crash_vehicle` flag is set while
more than 6 m from the ego, i.e. touching another traffic car)].
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from export_scenario import braking_respawn_env, write_fixture  # noqa: E402

SEEDS = range(0, 20)
STEPS = 300


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "crates/sim/tests/fixtures/metadrive_traffic_contacts.json"
    os.dup2(2, 1)  # MetaDrive prints; keep them off our stdout
    from importlib.metadata import version

    env = braking_respawn_env(SEEDS)
    rows = []
    try:
        for seed in SEEDS:
            env.reset(seed=seed)
            traffic, ego = env.engine.traffic_manager, env.agent
            car_steps = contacts = 0
            for _ in range(STEPS):
                env.step([0.0, -1.0])
                for v in traffic._traffic_vehicles:
                    car_steps += 1
                    far = ((v.position[0] - ego.position[0]) ** 2 + (v.position[1] - ego.position[1]) ** 2) ** 0.5 > 6
                    contacts += int(v.crash_vehicle and far)
            rows.append([seed, car_steps, contacts])
            print(seed, car_steps, contacts, file=sys.stderr)
    finally:
        env.close()
    out = {"metadrive_version": version("metadrive-simulator"), "traffic_mode": "respawn", "traffic_density": 0.3,
           "steps": STEPS, "seeds": rows}
    write_fixture(out_path, out, compact=False)


if __name__ == "__main__":
    main()
