"""Exports MetaDrive scenarios to JSON and replays action sequences in them, for
`crest-rl fidelity` (crates/cli/src/cmd/fidelity.rs runs it for the crest-fidelity crate) with the venv's Python:

    .venv/bin/python python/runtime/export_scenario.py REQUEST.json OUT.json

REQUEST: {"env": "MetaDrive-Tut-Hard-v0", "overrides": [[key, value], ...],
          "seeds": [1000, ...], "rollouts": {"1000": [[[steer, throttle], ...], ...]},
          "record": false}
(`env` and `overrides` as crest_worker.py takes them; `rollouts` and `record` optional.)

OUT: {"metadrive_version": str, "scenarios": [SCENARIO, ...]}, one per seed:
  seed, blocks ("IRXX"), block_list [{id, config, sockets: [[from, to], ...]}] (positive
  socket roads), lane_width, lane_num,
  roads [{from, to, lanes: [LANE, ...]}] (lanes in MetaDrive's order, 0 = leftmost),
  LANE = {type: "straight", start, end} | {type: "circular", center, radius, start_phase,
          angle, clockwise}, plus width, line_types [left, right] (crest names: none,
          broken_white, broken_yellow, solid_white, solid_yellow, side), profile
          (constant | extend | shrink), speed_limit (km/h),
  sidewalks: the lanes with a "side" right line, as [from, to, lane index] (the sidewalk is
          MetaDrive's 2 m band beyond the edge; geometry follows from the lane),
  route [node, ...] (checkpoints), route_length (navigation.total_length),
  ego {lane: [from, to, i], longitude, lateral, position, heading, class, params},
  traffic [{lane, longitude, lateral, position, heading, class, params, block,
            trigger_road: [from, to]}]   (trigger mode: parked until the ego reaches it)
  rollouts [[STEP, ...], ...], STEP = {x, y, heading, speed_kmh, vx, vy, reward,
            terminated, truncated, events: {crash_vehicle, out_of_road, arrive_dest, ...}}
            (step 0 = the state after reset; a rollout stops at the first done).
  With `"record": true` in the request every STEP also has (for `crest-rl fidelity`'s state
  replay): obs (the env's observation, 7 decimals), ego {x, y, heading, vx, vy, speed_kmh,
  yaw_rate, steering, throttle_brake, action (last_current_action[1]), last_position,
  last_heading, lane, ref_road, route_completion, dist_left, dist_right, max_speed_kmh},
  traffic (one entry per vehicle of step 0's export order: [x, y, heading, vx, vy, yaw_rate]
  or null when not in the world), unknown (vehicles not in that order); steps after 0 add step_reward and cost, and
  step 0 adds traffic_init (that order's vehicles as in `traffic`, from the rollout's reset).
Every stdout print of MetaDrive goes to stderr; the result is only written to OUT.
"""

import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from crest_worker import METADRIVE_IDS, drop_clone_keys, jsonable, nested_config  # noqa: E402

EVENTS = ("crash_vehicle", "crash_object", "crash_building", "crash_sidewalk", "out_of_road", "arrive_dest", "max_step")
CLASSES = {"DefaultVehicle": "default", "SVehicle": "s", "MVehicle": "m", "LVehicle": "l", "XLVehicle": "xl"}


def fl(x):
    return [float(x[0]), float(x[1])]


def line_name(t, color):
    from metadrive.constants import PGLineType

    yellow = color is not None and float(color[2]) < 0.5  # PGLineColor.YELLOW = (1, .78, 0)
    if t == PGLineType.NONE:
        return "none"
    if t == PGLineType.BROKEN:
        return "broken_yellow" if yellow else "broken_white"
    if t == PGLineType.CONTINUOUS:
        return "solid_yellow" if yellow else "solid_white"
    if t in (PGLineType.SIDE, PGLineType.GUARDRAIL):
        return "side"
    return "none"


def lane_json(lane):
    from metadrive.component.lane.circular_lane import CircularLane
    from metadrive.component.lane.extension_lane import ExtendingLane, ExtensionDirection
    from metadrive.component.lane.straight_lane import StraightLane

    colors = getattr(lane, "line_colors", None) or [None, None]
    out = {
        "width": float(lane.width),
        "line_types": [line_name(lane.line_types[i], colors[i]) for i in range(2)],
        "speed_limit": float(lane.speed_limit) if lane.speed_limit is not None else None,
        "length": float(lane.length),
        "profile": "constant",
    }
    if isinstance(lane, CircularLane):
        out.update(type="circular", center=fl(lane.center), radius=float(lane.radius),
                   start_phase=float(lane.start_phase), angle=float(lane.angle), clockwise=bool(lane.is_clockwise()))
    elif isinstance(lane, StraightLane):
        out.update(type="straight", start=fl(lane.start), end=fl(lane.end))
        if isinstance(lane, ExtendingLane):
            out["profile"] = "extend" if lane.extension_direction == ExtensionDirection.EXTEND else "shrink"
    else:
        raise RuntimeError("unsupported lane class %s" % type(lane).__name__)
    return out


def params_json(v):
    c = v.config
    return {
        "max_engine_force": float(c["max_engine_force"]),
        "max_brake_force": float(c["max_brake_force"]),
        "wheel_friction": float(c["wheel_friction"]),
        "max_steering": float(c["max_steering"]),
        "length": float(v.LENGTH),
        "width": float(v.WIDTH),
        "mass": float(v.MASS) if hasattr(v, "MASS") else None,
    }


def vehicle_json(v):
    lane = v.lane
    long, lat = lane.local_coordinates(v.position)
    return {
        "lane": list(v.lane_index[:2]) + [int(v.lane_index[2])],
        "longitude": float(long),
        "lateral": float(lat),
        "position": fl(v.position),
        "heading": float(v.heading_theta),
        "class": CLASSES.get(type(v).__name__, type(v).__name__),
        "params": params_json(v),
    }


def traffic_order(env):
    """The traffic vehicles in export order: the trigger groups first block first, then the
    active ones (respawn mode, or already triggered), as [(vehicle, block, trigger_road)]."""
    m = env.current_map
    tm = env.engine.traffic_manager
    out = []
    # block_triggered_vehicles is stored last block first; report first block first.
    groups = list(reversed(tm.block_triggered_vehicles))
    for bi, blk in enumerate(m.blocks[1:], start=1):
        trig = blk.pre_block_socket.positive_road
        for grp in groups:
            if grp.trigger_road == trig:
                objs = tm.get_objects(grp.vehicles)
                for name in grp.vehicles:
                    out.append((objs[name], bi, [trig.start_node, trig.end_node]))
    for v in getattr(tm, "_traffic_vehicles", []):
        out.append((v, 0, None))
    return out


def scenario_json(env, seed):
    m = env.current_map
    g = m.road_network.graph
    roads, sidewalks = [], []
    for a in g:
        for b in g[a]:
            lanes = g[a][b]
            roads.append({"from": a, "to": b, "lanes": [lane_json(l) for l in lanes]})
            for i, l in enumerate(lanes):
                if line_name(l.line_types[1], None) == "side":
                    sidewalks.append([a, b, i])
    blocks = []
    for b in m.blocks:
        cfg = {k: jsonable(v) for k, v in (b.get_config() or {}).items()}
        blocks.append({
            "id": b.ID,
            "config": {k: v for k, v in cfg.items() if v is not None},
            "sockets": [[s.positive_road.start_node, s.positive_road.end_node] for s in b.get_socket_list()],
        })
    nav = env.agent.navigation
    traffic = []
    for v, bi, trig in traffic_order(env):
        t = vehicle_json(v)
        t.update(block=bi, trigger_road=trig)
        traffic.append(t)
    mc = env.config["map_config"]
    return {
        "seed": seed,
        "blocks": "".join(b.ID for b in m.blocks),
        "block_list": blocks,
        "lane_width": float(mc["lane_width"]),
        "lane_num": int(mc["lane_num"]),
        "roads": roads,
        "sidewalks": sidewalks,
        "route": list(nav.checkpoints),
        "route_length": float(nav.total_length),
        "ego": vehicle_json(env.agent),
        "traffic": traffic,
    }


def state_json(env, reward=0.0, terminated=False, truncated=False, info=None):
    a = env.agent
    info = info or {}
    return {
        "x": float(a.position[0]),
        "y": float(a.position[1]),
        "heading": float(a.heading_theta),
        "speed_kmh": float(a.speed_km_h),
        "vx": float(a.velocity[0]),
        "vy": float(a.velocity[1]),
        "reward": float(reward),
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "events": {k: bool(info.get(k, False)) for k in EVENTS},
    }


def f7(x):
    return round(float(x), 7)


def yaw_rate(v):
    """The chassis' angular velocity about z [rad/s]."""
    return float(v.body.getAngularVelocity()[2])


def record_json(env, obs, ids):
    """What a recorded step adds (request `record`): MetaDrive's observation, the ego's full
    state and every traffic vehicle's pose, aligned with `ids` (the rollout's vehicle names in
    export order; `null` = not in the world, a name not in `ids` is counted in `unknown`)."""
    a = env.agent
    nav = a.navigation
    ref = nav.current_ref_lanes
    lh = a.last_heading_dir
    ego = {
        "x": float(a.position[0]), "y": float(a.position[1]), "heading": float(a.heading_theta),
        "vx": float(a.velocity[0]), "vy": float(a.velocity[1]), "speed_kmh": float(a.speed_km_h), "yaw_rate": yaw_rate(a),
        "steering": float(a.steering), "throttle_brake": float(a.throttle_brake),
        "action": [float(x) for x in a.last_current_action[1]],
        "last_position": fl(a.last_position), "last_heading": float(math.atan2(lh[1], lh[0])),
        "lane": list(a.lane_index[:2]) + [int(a.lane_index[2])] if a.lane_index is not None else None,
        "ref_road": list(ref[0].index[:2]) if ref and getattr(ref[0], "index", None) else None,
        "route_completion": float(nav.route_completion),
        "dist_left": float(a.dist_to_left_side), "dist_right": float(a.dist_to_right_side),
        "max_speed_kmh": float(a.max_speed_km_h),
    }
    slots = {name: k for k, name in enumerate(ids)}
    traffic = [None] * len(ids)
    unknown = 0
    for name, v in env.engine.traffic_manager.spawned_objects.items():
        if v is a or not hasattr(v, "heading_theta"):
            continue
        st = [float(v.position[0]), float(v.position[1]), float(v.heading_theta), float(v.velocity[0]), float(v.velocity[1]),
              yaw_rate(v)]
        if name in slots:
            traffic[slots[name]] = st
        else:
            unknown += 1
    return {"obs": [f7(x) for x in obs], "ego": ego, "traffic": traffic, "unknown": unknown}


def main():
    req_path, out_path = sys.argv[1], sys.argv[2]
    with open(req_path) as f:
        req = json.load(f)
    real_stdout = os.dup(1)
    os.dup2(2, 1)  # MetaDrive prints; keep them off our stdout
    import metadrive
    from metadrive.envs.metadrive_env import MetaDriveEnv

    env_id = req.get("env", "MetaDrive-Tut-Hard-v0")
    cfg = nested_config(METADRIVE_IDS[env_id], req.get("overrides", []))
    cfg.pop("truncate_as_terminate", None)
    drop_clone_keys(cfg)
    cfg.setdefault("log_level", 40)
    env = MetaDriveEnv(cfg)
    try:
        from importlib.metadata import version

        md_version = version("metadrive-simulator")
    except Exception:  # noqa: BLE001 - any failure: report the module's own attribute
        md_version = getattr(metadrive, "__version__", "?")
    out = {"metadrive_version": md_version, "env": env_id, "scenarios": []}
    try:
        for seed in req["seeds"]:
            env.reset(seed=int(seed))
            sc = scenario_json(env, int(seed))
            sc["rollouts"] = []
            record = bool(req.get("record", False))
            for actions in req.get("rollouts", {}).get(str(seed), []):
                obs, _ = env.reset(seed=int(seed))
                steps = [state_json(env)]
                if record:
                    order = traffic_order(env)
                    ids = [v.name for v, _, _ in order]
                    steps[0].update(record_json(env, obs, ids))
                    steps[0]["traffic_init"] = [dict(vehicle_json(v), block=bi) for v, bi, _ in order]
                for act in actions:
                    obs, r, term, trunc, info = env.step([float(act[0]), float(act[1])])
                    steps.append(state_json(env, r, term, trunc, info))
                    if record:
                        steps[-1].update(record_json(env, obs, ids))
                        steps[-1].update(step_reward=float(info.get("step_reward", 0.0)), cost=float(info.get("cost", 0.0)))
                    if term or trunc:
                        break
                sc["rollouts"].append(steps)
            out["scenarios"].append(sc)
    finally:
        env.close()
    with open(out_path, "w") as f:
        json.dump(out, f)
    os.close(real_stdout)


if __name__ == "__main__":
    main()
