"""A throwaway multi-node Ray cluster on ONE machine, on loopback, for tests of
`crest-rl sweep` with the Ray backend (python/runtime/ray_sweep.py). Tested with ray 2.61.0.

Every node is a `ray start --block` process started in a session of its own
(setsid). Stopping a node signals that process group plus the leader's descendants
(Ray gives each of its worker processes a process group of its own) and nothing
else -- never `ray stop`, which kills every Ray process of the machine.

Python API:
    address, head = start_head(num_cpus=1, temp_dir="/tmp/rh")
    worker = start_worker(address, num_cpus=1, token_path=head.token_path)
    env = dict(os.environ, **head.env)    # for the driver: token, RAY_ADDRESS, ...
    ...
    stop(worker); stop(head)              # stop(node, grace=0): SIGKILL, a "crash"

CLI (for a Rust test; each command returns once the node is up, or is gone):
    python ray_cluster.py head   --num-cpus 1 [--temp-dir D] [--ip 127.0.0.2] [--home-token]
                                 --pidfile H.json
    python ray_cluster.py worker --address A --num-cpus 1 [--temp-dir D] [--ip 127.0.0.3]
                                 --token-path P --pidfile W.json
    python ray_cluster.py stop   --pidfile W.json [--grace 5]     (--grace 0: SIGKILL now)
`head` and `worker` print the handle as one JSON line on stdout and write it to
--pidfile: {"role", "pgid", "address", "ip", "temp_dir", "log", "token_path",
"env"}. Run the driver with the head's "env" added to its environment. Exit
status: 0 ok; 1 the node did not come up (the end of its log on stderr) or, for
stop, some process of it outlived SIGKILL by 30 s; 2 bad arguments.
Times on a 2-core machine: head 4-6 s, worker about 4 s, stop 1-2 s.

Why it is done this way (Ray 2.61):
  * Ray rewrites 127.0.0.1 / localhost given as --node-ip-address or --address
    into the machine's routable address (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 stops
    that, but then forbids worker nodes). So the head takes 127.0.0.2 (loopback,
    but not "localhost" to Ray), and a worker that names no --ip gets 127.0.0.1:
    the source address Linux uses towards 127.0.0.2. All of it stays on `lo`
    (raylet and GCS listen on 0.0.0.0, but nothing connects from outside).
  * Even with --disable-usage-stats the head's dashboard process (started also with
    --include-dashboard=false, to run just its UsageStatsHead module) asks the
    cloud metadata services (169.254.169.254, metadata.google.internal) which cloud
    it is on, and posts a "usage stats disabled" note to usage-stats.ray.io. QUIET_ENV
    points RAY_USAGE_STATS_REPORT_URL and the HTTP proxy variables (used by
    `requests`, not by Ray's gRPC) at a closed loopback port: no packet leaves.
  * Token authentication is on by default: the head writes a fresh token to
    TEMP_DIR/auth_token (mode 0600); nodes and driver get RAY_AUTH_TOKEN_PATH
    pointing at it (~/.ray/auth_token is never read nor written). With --home-token
    the head uses $HOME/.ray/auth_token instead, as a cluster set up by hand does.
  * Fixed default ports (dashboard 8265, agent 52365, worker ports 10002-19999) are
    replaced by free or OS-chosen ones, so nodes and clusters can share a machine.
  * Each node has its own short --temp-dir (Unix socket paths must stay under 107
    bytes; Ray adds about 62). `ray.init(address="auto")` looks in /tmp/ray, so it
    would not find these: the handle's env carries RAY_ADDRESS instead.
  * stop(): SIGTERM to the `ray start` leader only (it drains the node, then stops
    its children, in 1-2 s); SIGTERM to the whole group makes the GCS hang in its
    own shutdown for ~30 s. After `grace` seconds everything left gets SIGKILL.
"""

import argparse
import dataclasses
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

HEAD_IP = "127.0.0.2"
READY_LINE = "Ray runtime started"
# Keeps every node on the machine (see "Why" above): even with usage stats off, the
# head's dashboard process asks the cloud metadata services (169.254.169.254,
# metadata.google.internal) what cloud it is on and posts a "usage stats disabled"
# note to usage-stats.ray.io; both go through `requests`, which these send to a
# closed loopback port instead. Ray's own gRPC ignores the proxy variables
# (RAY_grpc_enable_http_proxy defaults to 0).
_NOWHERE = "http://127.0.0.1:9"
QUIET_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_USAGE_STATS_REPORT_URL": _NOWHERE + "/",
    "http_proxy": _NOWHERE, "https_proxy": _NOWHERE, "all_proxy": _NOWHERE,
    "HTTP_PROXY": _NOWHERE, "HTTPS_PROXY": _NOWHERE, "ALL_PROXY": _NOWHERE,
    "no_proxy": "localhost,127.0.0.0/8", "NO_PROXY": "localhost,127.0.0.0/8",
}
MAX_TEMP_DIR_LEN = 44


@dataclasses.dataclass
class NodeHandle:
    role: str  # "head" or "worker"
    pgid: int  # the `ray start --block` process; its group is the whole node
    address: str  # the cluster's GCS address, host:port
    ip: str  # this node's IP ("" = chosen by Ray)
    temp_dir: str
    log: str  # stdout+stderr of `ray start`
    token_path: str
    env: dict  # what a driver (or another node) must add to its environment

    def to_json(self):
        return json.dumps(dataclasses.asdict(self))

    @staticmethod
    def from_json(text):
        return NodeHandle(**json.loads(text))


def _ray_exe():
    exe = os.environ.get("RAY_EXE")
    if exe:
        return exe
    beside = os.path.join(os.path.dirname(sys.executable), "ray")
    if os.access(beside, os.X_OK):
        return beside
    found = shutil.which("ray")
    if not found:
        raise RuntimeError("no `ray` executable beside %s nor on PATH" % sys.executable)
    return found


def _free_ports(n):
    """n distinct TCP ports free on every interface (Ray binds most on 0.0.0.0)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _temp_dir(temp_dir, prefix):
    if temp_dir is None:
        temp_dir = tempfile.mkdtemp(prefix=prefix, dir="/tmp")
    temp_dir = os.path.abspath(temp_dir)
    if len(temp_dir) > MAX_TEMP_DIR_LEN:
        raise ValueError(
            "temp_dir %r is longer than %d characters: Ray's Unix socket paths "
            "under it would pass 107 bytes" % (temp_dir, MAX_TEMP_DIR_LEN)
        )
    os.makedirs(temp_dir, exist_ok=True)
    return temp_dir


def _procs():
    """{pid: (ppid, pgid, state, start_time)} of every process, from /proc."""
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open("/proc/%s/stat" % pid) as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(pid)] = (int(fields[1]), int(fields[2]), fields[0], fields[19])
    return out


def _members(pgid, known=()):
    """Live processes of the node, as {(pid, start_time)}: its process group, every
    descendant of the leader (Ray puts each worker process in a process group of
    its own), and those of `known` still alive (same pid and start time)."""
    procs = _procs()
    live = {pid: v for pid, v in procs.items() if v[2] != "Z"}
    found = {(pid, v[3]) for pid, v in live.items() if v[1] == pgid}
    frontier, seen = [pgid], {pgid}
    while frontier:
        parent = frontier.pop()
        for pid, v in procs.items():
            if v[0] == parent and pid not in seen:
                seen.add(pid)
                frontier.append(pid)
                if pid in live:
                    found.add((pid, v[3]))
    found |= {(pid, t) for pid, t in known if pid in live and live[pid][3] == t}
    return found


def _kill_all(members, sig):
    for pid, _ in members:
        try:
            os.kill(pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


def _launch(role, args, temp_dir, token_path, address, ip, timeout):
    log = os.path.join(temp_dir, "ray-start-%s.log" % role)
    env = dict(os.environ)
    env.update(QUIET_ENV)
    if token_path:
        env["RAY_AUTH_TOKEN_PATH"] = token_path
    else:
        env.pop("RAY_AUTH_TOKEN_PATH", None)
    for name in ("RAY_ADDRESS", "KUBERNETES_SERVICE_HOST"):
        env.pop(name, None)
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            [_ray_exe(), "start"] + args + ["--block"],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,  # setsid: the node is process group proc.pid
            close_fds=True,
        )
    handle = NodeHandle(
        role=role,
        pgid=proc.pid,
        address=address,
        ip=ip,
        temp_dir=temp_dir,
        log=log,
        token_path=token_path,
        env=dict(QUIET_ENV, RAY_ADDRESS=address, **({"RAY_AUTH_TOKEN_PATH": token_path} if token_path else {})),
    )
    deadline = time.monotonic() + timeout
    while True:
        with open(log, "rb") as f:
            text = f.read().decode("utf-8", "replace")
        if READY_LINE in text:
            return handle
        if proc.poll() is not None or time.monotonic() > deadline:
            why = "exited with %s" % proc.returncode if proc.poll() is not None else "timed out"
            stop(handle, grace=0)
            tail = "\n".join(text.splitlines()[-15:])
            raise RuntimeError("ray %s node %s; end of %s:\n%s" % (role, why, log, tail))
        time.sleep(0.2)


def _common_args(num_cpus, temp_dir, object_store_memory, agent_port, metrics_port):
    return [
        "--num-cpus", str(num_cpus),
        "--disable-usage-stats",
        "--temp-dir", temp_dir,
        "--object-store-memory", str(object_store_memory),
        "--dashboard-agent-listen-port", str(agent_port),
        "--metrics-export-port", str(metrics_port),
        "--min-worker-port", "0",
        "--max-worker-port", "0",
    ]


def start_head(num_cpus=1, temp_dir=None, ip=HEAD_IP, object_store_memory=80 * 1024 * 1024,
               timeout=60.0, home_token=False):
    """Starts a head node on `ip`; returns (address, handle). Address is ip:port.
    home_token: use the token Ray finds itself, $HOME/.ray/auth_token (made by
    `ray get-auth-token --generate`, as docs/sweeps.md says), instead of a fresh one."""
    temp_dir = _temp_dir(temp_dir, "rayh-")
    token_path = ""
    if not home_token:
        token_path = os.path.join(temp_dir, "auth_token")
        fd = os.open(token_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(32))
    gcs_port, dash_port, agent_port, metrics_port = _free_ports(4)
    address = "%s:%d" % (ip, gcs_port)
    args = ["--head", "--node-ip-address", ip, "--port", str(gcs_port),
            "--include-dashboard=false", "--dashboard-port", str(dash_port)]
    args += _common_args(num_cpus, temp_dir, object_store_memory, agent_port, metrics_port)
    handle = _launch("head", args, temp_dir, token_path, address, ip, timeout)
    return address, handle


def start_worker(address, num_cpus=1, temp_dir=None, ip=None, token_path=None,
                 object_store_memory=80 * 1024 * 1024, timeout=60.0):
    """Starts a node joining `address`. ip None: Ray's choice (127.0.0.1 here).
    token_path None: $RAY_AUTH_TOKEN_PATH."""
    token_path = token_path or os.environ.get("RAY_AUTH_TOKEN_PATH")
    if not token_path:
        raise ValueError("no token_path given and RAY_AUTH_TOKEN_PATH is not set")
    temp_dir = _temp_dir(temp_dir, "rayw-")
    agent_port, metrics_port = _free_ports(2)
    args = ["--address", address]
    if ip:
        args += ["--node-ip-address", ip]
    args += _common_args(num_cpus, temp_dir, object_store_memory, agent_port, metrics_port)
    return _launch("worker", args, temp_dir, token_path, address, ip or "", timeout)


def stop(handle, grace=5.0):
    """Stops that node and nothing else: SIGTERM to its `ray start` leader, then
    after `grace` seconds SIGKILL to what is left of its process group and of the
    leader's descendants (grace 0: SIGKILL at once, like a crashed machine).
    Returns True once none is left, False if some still are after 30 s more."""
    pgid = handle.pgid
    known = _members(pgid)
    if grace > 0 and known:
        try:
            os.kill(pgid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and _members(pgid, known):
            time.sleep(0.1)
    deadline = time.monotonic() + 30
    while True:
        left = _members(pgid, known)
        if not left:
            break
        if time.monotonic() > deadline:
            return False
        known |= left
        _kill_all(left, signal.SIGKILL)
        time.sleep(0.1)
    # Reap the leader if it is our child (API use); harmless otherwise.
    try:
        os.waitpid(pgid, os.WNOHANG)
    except ChildProcessError:
        pass
    return True


def _main(argv):
    p = argparse.ArgumentParser(description="Loopback Ray nodes for tests.")
    sub = p.add_subparsers(dest="cmd", required=True)
    h = sub.add_parser("head")
    h.add_argument("--num-cpus", type=int, default=1)
    h.add_argument("--temp-dir")
    h.add_argument("--ip", default=HEAD_IP)
    h.add_argument("--pidfile", required=True)
    h.add_argument("--home-token", action="store_true",
                   help="use $HOME/.ray/auth_token (ray get-auth-token --generate)")
    w = sub.add_parser("worker")
    w.add_argument("--address", required=True)
    w.add_argument("--num-cpus", type=int, default=1)
    w.add_argument("--temp-dir")
    w.add_argument("--ip")
    w.add_argument("--token-path")
    w.add_argument("--pidfile", required=True)
    s = sub.add_parser("stop")
    s.add_argument("--pidfile", required=True)
    s.add_argument("--grace", type=float, default=5.0)
    a = p.parse_args(argv)
    try:
        if a.cmd == "head":
            _, handle = start_head(a.num_cpus, a.temp_dir, a.ip, home_token=a.home_token)
        elif a.cmd == "worker":
            handle = start_worker(a.address, a.num_cpus, a.temp_dir, a.ip, a.token_path)
        else:
            with open(a.pidfile) as f:
                handle = NodeHandle.from_json(f.read())
            if not stop(handle, a.grace):
                print("process group %d still alive" % handle.pgid, file=sys.stderr)
                return 1
            os.unlink(a.pidfile)
            return 0
    except ValueError as e:
        print("ray_cluster: %s" % e, file=sys.stderr)
        return 2
    except RuntimeError as e:
        print("ray_cluster: %s" % e, file=sys.stderr)
        return 1
    with open(a.pidfile + ".tmp", "w") as f:
        f.write(handle.to_json() + "\n")
    os.replace(a.pidfile + ".tmp", a.pidfile)
    print(handle.to_json(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
