"""Writes crates/sim/tests/fixtures/metadrive_seed_exact.json: what real MetaDrive 0.4.3 makes
of each seed in six configurations, for the seed-exact test (crates/sim/tests/seed_exact.rs,
issue 16 section 3). Run with the venv's Python from the repository root:

    .venv/bin/python python/seed_exact_fixtures.py [OUT.json [NAME ...]]

With NAMEs only those configurations are exported, replacing theirs in an existing OUT.

Per seed the fixture keeps (a few hundred bytes):
  hash          FNV-1a 64 of the scenario's exact description (below), as 16 hex digits;
  route_length  navigation.total_length [m];
  lane_width    the map's lane width [m];
  ego           [x, y, heading] after reset [m, m, rad];
  traffic       [count, sum of x, sum of y] of the traffic vehicles' positions after reset [m].
For the first two seeds of each configuration it also keeps the description itself and every
traffic vehicle's [x, y, heading], so that a mismatch can be read, not only detected.

The description is one line, fields joined by ";", exact values only: the block string, the
map's lane count, the number of roads and of lanes of the road network and of its decoration
lanes (ramp tapers, on MetaDrive's one `decoration` road), the ego's spawn lane (from, to,
index), the ego's engine and brake force (their float32 bits, 8 hex digits each),
the destination node, then one entry per traffic vehicle in spawn order (trigger groups first
block first): spawn lane, spawn longitude (a multiple of 10 m), class, engine and brake force;
then, only where the object manager placed something (accident_prob), one entry per static
object in spawn order: its kind (Cone, Warning, Barrier, or a broken-down car's class and
forces) and its lane. Such seeds also keep
  objects       [count, sum of x, sum of y] of the objects' positions after reset [m],
and their full entries every object's [x, y, heading].
"""

import json
import os
import struct
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from crest_worker import METADRIVE_IDS, nested_config  # noqa: E402
from export_scenario import CLASSES, traffic_order  # noqa: E402

# (name, env id, overrides as crest_worker takes them, seeds): issue 16 section 3.
CONFIGS = [
    ("default", "MetaDrive-v0", [["num_scenarios", "1000"]], range(0, 1000)),
    ("tut-hard", "MetaDrive-Tut-Hard-v0", [], range(1000, 1020)),
    ("tut-test", "MetaDrive-Tut-Test-v0", [], range(1000, 1050)),
    ("map-5", "MetaDrive-v0", [["num_scenarios", "100"], ["map", "5"]], range(0, 100)),
    ("traffic-density-0.3", "MetaDrive-v0", [["num_scenarios", "100"], ["traffic_density", "0.3"]], range(0, 100)),
    ("random-lane-width", "MetaDrive-v0", [["num_scenarios", "100"], ["random_lane_width", "true"]], range(0, 100)),
    # Beyond the list: the other draws a scenario makes.
    ("random-lane-num", "MetaDrive-v0", [["num_scenarios", "50"], ["random_lane_num", "true"], ["random_lane_width", "true"]], range(0, 50)),
    ("block-string", "MetaDrive-v0", [["num_scenarios", "50"], ["map", "\"CrXRTOS\""]], range(0, 50)),
    ("respawn", "MetaDrive-v0", [["num_scenarios", "50"], ["traffic_mode", "\"respawn\""]], range(0, 50)),
    ("hybrid", "MetaDrive-v0", [["num_scenarios", "50"], ["traffic_mode", "\"hybrid\""], ["traffic_density", "0.2"]], range(0, 50)),
    ("inverse-traffic", "MetaDrive-v0", [["num_scenarios", "50"], ["need_inverse_traffic", "true"], ["traffic_density", "0.3"]],
     range(0, 50)),
    # Issue 16 section 5: static objects (SafeMetaDrive trains with accident_prob 0.8).
    ("accident", "MetaDrive-v0", [["num_scenarios", "100"], ["accident_prob", "0.8"]], range(0, 100)),
    ("accident-lanes", "MetaDrive-v0", [["num_scenarios", "50"], ["accident_prob", "1.0"], ["random_lane_num", "true"],
                                        ["random_lane_width", "true"], ["traffic_density", "0.3"]], range(0, 50)),
    ("accident-hybrid", "MetaDrive-v0", [["num_scenarios", "50"], ["accident_prob", "0.5"], ["traffic_mode", "\"hybrid\""],
                                         ["traffic_density", "0.2"]], range(0, 50)),
]
FULL = 2


def fnv1a64(text):
    h = 0xCBF29CE484222325
    for b in text.encode():
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return "%016x" % h


def f32_hex(x):
    return struct.pack(">f", x).hex()


def forces(v):
    return f32_hex(v.config["max_engine_force"]) + "," + f32_hex(v.config["max_brake_force"])


def lane_key(index):
    return "%s,%s,%d" % (index[0], index[1], int(index[2]))


def describe(env):
    m = env.current_map
    g = m.road_network.graph
    real = [(a, b) for a in g for b in g[a] if a != "decoration"]
    lanes = sum(len(g[a][b]) for a, b in real)
    decorations = sum(len(g[a][b]) for a in g for b in g[a] if a == "decoration")
    ego = env.agent
    parts = [
        "blocks=" + "".join(b.ID for b in m.blocks),
        "lane_num=%d" % int(m.config["lane_num"]),
        "roads=%d" % len(real),
        "lanes=%d" % lanes,
        "decorations=%d" % decorations,
        "ego=" + lane_key(ego.config["spawn_lane_index"]),
        "ego_forces=" + forces(ego),
        "destination=" + str(ego.navigation.final_road.end_node),
    ]
    cars = []
    for v, _, _ in traffic_order(env):
        long = float(v.config["spawn_longitude"])
        assert long == round(long), long
        cars.append("%s@%d:%s:%s" % (lane_key(v.config["spawn_lane_index"]), round(long),
                                      CLASSES.get(type(v).__name__, type(v).__name__), forces(v)))
    parts.append("traffic=" + "|".join(cars))
    objects = static_objects(env)
    if objects:
        parts.append("objects=" + "|".join(object_entry(o) for o in objects))
    return ";".join(parts), [v for v, _, _ in traffic_order(env)]


def static_objects(env):
    manager = getattr(env.engine, "object_manager", None)
    return list(manager.spawned_objects.values()) if manager is not None else []


def object_entry(o):
    if hasattr(o, "navigation"):  # a broken-down car
        return "BrokenDown:%s:%s@%s" % (CLASSES.get(type(o).__name__, type(o).__name__), forces(o),
                                       lane_key(o.config["spawn_lane_index"]))
    return "%s@%s" % (type(o).__name__.replace("Traffic", ""), lane_key(o.lane.index))


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "crates/sim/tests/fixtures/metadrive_seed_exact.json"
    real_stdout = os.dup(1)
    os.dup2(2, 1)  # MetaDrive prints; keep them off our stdout
    from importlib.metadata import version

    from metadrive.envs.metadrive_env import MetaDriveEnv

    only = set(sys.argv[2:])
    unknown = only - {c[0] for c in CONFIGS}
    if unknown:
        sys.exit("seed_exact_fixtures: unknown configuration(s): %s" % ", ".join(sorted(unknown)))
    out = {"metadrive_version": version("metadrive-simulator"), "configs": []}
    if only and os.path.exists(out_path):
        with open(out_path) as f:
            out["configs"] = json.load(f)["configs"]
    for name, env_id, overrides, seeds in CONFIGS:
        if only and name not in only:
            continue
        cfg = nested_config(METADRIVE_IDS[env_id], overrides)
        cfg.pop("truncate_as_terminate", None)
        cfg.update(log_level=40, store_map=False)
        env = MetaDriveEnv(cfg)
        rows, full = [], []
        try:
            for seed in seeds:
                env.reset(seed=seed)
                text, cars = describe(env)
                ego = env.agent
                row = {
                    "seed": seed,
                    "hash": fnv1a64(text),
                    "route_length": float(ego.navigation.total_length),
                    "lane_width": float(env.current_map.config["lane_width"]),
                    "ego": [float(ego.position[0]), float(ego.position[1]), float(ego.heading_theta)],
                    "traffic": [len(cars), sum(float(v.position[0]) for v in cars), sum(float(v.position[1]) for v in cars)],
                }
                objects = static_objects(env)
                if objects:
                    row["objects"] = [len(objects), sum(float(o.position[0]) for o in objects),
                                      sum(float(o.position[1]) for o in objects)]
                rows.append(row)
                if len(full) < FULL or (objects and len(full) < FULL + 1 and not any(f.get("objects") for f in full)):
                    entry = {"seed": seed, "description": text,
                             "traffic": [[float(v.position[0]), float(v.position[1]), float(v.heading_theta)] for v in cars]}
                    if objects:
                        entry["objects"] = [[float(o.position[0]), float(o.position[1]), float(o.heading_theta)] for o in objects]
                    full.append(entry)
                print("%s %d %s" % (name, seed, text.split(";")[0]), file=sys.stderr)
        finally:
            env.close()
        entry = {"name": name, "env": env_id, "overrides": overrides, "seeds": rows, "full": full}
        out["configs"] = [c for c in out["configs"] if c["name"] != name] + [entry]
    order = [c[0] for c in CONFIGS]
    out["configs"].sort(key=lambda c: order.index(c["name"]))
    with open(out_path, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    os.close(real_stdout)


if __name__ == "__main__":
    main()
