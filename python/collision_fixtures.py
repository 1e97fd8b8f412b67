"""Writes crates/sim/tests/fixtures/metadrive_collisions.json: two MetaDrive 0.4.3 vehicles driven
into each other by fixed actions, for the clone's traffic-traffic contact model
(crates/sim/tests/collisions.rs, issue 16 section 5). Run with the venv's Python from the
repository root:

    .venv/bin/python python/collision_fixtures.py [OUT.json]

Each case spawns two vehicles of given classes on a straight map (`map="S"`, no traffic; the
ego brakes 0-5 m from the start, far from them), lets them settle for `SETTLE` steps, puts each
at a pose and velocity, and then applies a fixed action to each for `STEPS` env steps. Per
case the fixture keeps the classes, each car's engine/brake forces, the actions, and every
step's [x, y, heading, vx, vy, yaw_rate] per car (step 0 = the state after the first step
with the set velocities, from which the clone starts), plus the steps at which MetaDrive's
`crash_vehicle` flag was set on either car.
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from export_scenario import write_fixture  # noqa: E402

SETTLE = 10
STEPS = 40

# name, (class a, class b), (pose a, pose b) as [x, y, heading, speed], (action a, action b).
# The road runs along +x from x = 0; lanes 3.5 m wide at y = 0, 3.5, 7 (MetaDrive's frame).
CASES = [
    ("rear_end", ("m", "l"), ([60.0, 3.5, 0.0, 10.0], [72.0, 3.5, 0.0, 0.0]), ([0.0, 0.0], [0.0, 0.0])),
    ("rear_end_braking", ("s", "xl"), ([60.0, 0.0, 0.0, 12.0], [70.0, 0.0, 0.0, 3.0]), ([0.0, 0.3], [0.0, -1.0])),
    ("rear_end_fast", ("l", "s"), ([50.0, 7.0, 0.0, 15.0], [66.0, 7.0, 0.0, 2.0]), ([0.0, 0.5], [0.0, 0.0])),
    ("side_swipe", ("m", "m"), ([60.0, 3.5, 0.0, 8.0], [61.0, 0.3, 0.0, 8.0]), ([-0.3, 0.2], [0.0, 0.2])),
    ("t_bone", ("l", "m"), ([70.0, -6.0, math.pi / 2, 7.0], [64.0, 3.5, 0.0, 6.0]), ([0.0, 0.3], [0.0, 0.2])),
    ("oblique", ("xl", "s"), ([58.0, 7.0, -0.35, 9.0], [64.0, 3.5, 0.0, 5.0]), ([0.0, 0.2], [0.0, 0.0])),
    ("head_on", ("s", "m"), ([60.0, 3.5, 0.0, 6.0], [80.0, 3.5, math.pi, 6.0]), ([0.0, 0.0], [0.0, 0.0])),
    ("pass_by", ("m", "l"), ([60.0, 0.0, 0.0, 12.0], [64.0, 3.5, 0.0, 6.0]), ([0.0, 0.2], [0.0, 0.0])),
]


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "crates/sim/tests/fixtures/metadrive_collisions.json"
    os.dup2(2, 1)  # MetaDrive prints; keep them off our stdout
    from importlib.metadata import version

    from metadrive.component.vehicle.vehicle_type import LVehicle, MVehicle, SVehicle, XLVehicle
    from metadrive.envs.metadrive_env import MetaDriveEnv

    classes = {"s": SVehicle, "m": MVehicle, "l": LVehicle, "xl": XLVehicle}
    env = MetaDriveEnv(dict(map="S", traffic_density=0.0, num_scenarios=1, start_seed=0, log_level=40,
                            horizon=None, out_of_road_done=False, crash_vehicle_done=False))
    out = {"metadrive_version": version("metadrive-simulator"), "settle": SETTLE, "cases": []}
    try:
        for name, kinds, poses, actions in CASES:
            env.reset(seed=0)
            lane = env.current_map.road_network.get_lane((">", ">>", 0))
            cars = [env.engine.spawn_object(classes[k], vehicle_config={"spawn_lane_index": lane.index, "spawn_longitude": 2.0 + 10 * i},
                                            force_spawn=True)
                    for i, k in enumerate(kinds)]
            for c, p in zip(cars, poses):
                c.set_position(p[:2])
                c.set_heading_theta(p[2])
            for _ in range(SETTLE):
                for c in cars:
                    c.before_step([0.0, 0.0])
                env.step([0.0, -1.0])
                for c in cars:
                    c.after_step()
            for c, p in zip(cars, poses):
                c.set_position(p[:2])
                c.set_heading_theta(p[2])
                c.set_velocity([math.cos(p[2]), math.sin(p[2])], p[3])
                c.set_angular_velocity(0.0)
            states, crashes = [], []
            for step in range(STEPS + 1):
                for c, a in zip(cars, actions):
                    c.before_step(a)
                env.step([0.0, -1.0])
                for c in cars:
                    c.after_step()
                states.append([[float(c.position[0]), float(c.position[1]), float(c.heading_theta), float(c.velocity[0]),
                                float(c.velocity[1]), float(c.body.getAngularVelocity()[2])] for c in cars])
                if any(c.crash_vehicle for c in cars):
                    crashes.append(step)
            out["cases"].append({
                "name": name, "classes": list(kinds), "actions": [list(a) for a in actions],
                "forces": [[float(c.config["max_engine_force"]), float(c.config["max_brake_force"])] for c in cars],
                "states": states, "crash_steps": crashes,
            })
            print("%s: crash steps %s, final speeds %s" % (name, crashes[:3], [round(math.hypot(s[3], s[4]), 2) for s in states[-1]]),
                  file=sys.stderr)
            env.engine.clear_objects([c.id for c in cars], force_destroy=True)
    finally:
        env.close()
    write_fixture(out_path, out)


if __name__ == "__main__":
    main()
