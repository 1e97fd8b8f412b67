"""Writes crates/env/tests/fixtures/metadrive_objects.json: real MetaDrive 0.4.3 driving into
its static objects (accident_prob, issue 16 section 5), for crates/env/tests/objects.rs.
Run with the venv's Python from the repository root:

    .venv/bin/python python/objects_fixtures.py [OUT.json]

Config: MetaDrive-v0 with accident_prob 1.0, no traffic, seeds 0-29 (`SEEDS`). Per seed a
lane keeper drives at 25 km/h along lane index k of the route's roads, k being the lane
index of the first accident lane, so that it meets that scene head-on. It is written here,
on MetaDrive's own state; its actions are stored, so the clone replays them open loop.

Per seed the fixture keeps:
  seed, lane      the seed and k;
  actions         every action applied, [steering, throttle] (4 decimals, as applied);
  end             [step, reason] of the first done: reason is the first of crash_object,
                  crash_vehicle, out_of_road, arrive_dest, max_step set in the step's info
                  (step 1 = the first env.step);
  lidar           for every 5th step whose lidar sees something: [step, x, y, heading, hits],
                  the ego's reported pose [m, m, rad] and the rays < 1 as [index, value]
                  (value = distance / 50 m, 5 decimals; every other ray reads 1).
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from crest_worker import METADRIVE_IDS  # noqa: E402
from export_scenario import write_fixture  # noqa: E402

SEEDS = range(0, 30)
MAX_STEPS = 400
SPEED_KMH = 25.0
REASONS = ["crash_object", "crash_vehicle", "out_of_road", "arrive_dest", "max_step"]


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def lane_keeper(ego, k):
    lanes = ego.navigation.current_ref_lanes
    lane = lanes[min(k, len(lanes) - 1)]
    s, r = lane.local_coordinates(ego.position)
    err = wrap(lane.heading_theta_at(s + 3.0) - ego.heading_theta)
    steer = max(-1.0, min(1.0, 2.0 * err + 0.25 * r))
    throttle = max(-1.0, min(1.0, 0.2 * (SPEED_KMH - ego.speed_km_h)))
    # Rounded to 4 decimals, so that the stored action is exactly the applied one.
    return [round(float(steer), 4), round(float(throttle), 4)]


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "crates/env/tests/fixtures/metadrive_objects.json"
    os.dup2(2, 1)  # MetaDrive prints; keep them off our stdout
    from importlib.metadata import version

    from metadrive.envs.metadrive_env import MetaDriveEnv

    cfg = dict(METADRIVE_IDS["MetaDrive-v0"], num_scenarios=len(SEEDS), start_seed=SEEDS[0], accident_prob=1.0,
               traffic_density=0.0, log_level=40)
    env = MetaDriveEnv(cfg)
    out = {"metadrive_version": version("metadrive-simulator"), "config": {"accident_prob": 1.0, "traffic_density": 0.0},
           "seeds": []}
    try:
        for seed in SEEDS:
            obs, _ = env.reset(seed=seed)
            ego = env.agent
            accident = env.engine.object_manager.accident_lanes
            k = int(accident[0].index[2]) if accident else 0
            actions, lidar, end = [], [], None
            for step in range(1, MAX_STEPS + 1):
                a = lane_keeper(ego, k)
                actions.append(a)
                obs, _, terminated, truncated, info = env.step(a)
                rays = obs[-240:]
                hits = [[i, round(float(v), 5)] for i, v in enumerate(rays) if v < 1.0]
                if hits and step % 5 == 0:
                    lidar.append([step, float(ego.position[0]), float(ego.position[1]), float(ego.heading_theta), hits])
                if terminated or truncated:
                    reason = next((r for r in REASONS if info.get(r)), "other")
                    end = [step, reason]
                    break
            if end is None:
                end = [MAX_STEPS, "running"]
            out["seeds"].append({"seed": seed, "lane": k, "actions": actions, "end": end, "lidar": lidar})
            print("seed %d lane %d end %s lidar records %d" % (seed, k, end, len(lidar)), file=sys.stderr)
    finally:
        env.close()
    write_fixture(out_path, out)


if __name__ == "__main__":
    main()
