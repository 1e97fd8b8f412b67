"""A throwaway one-node Slurm cluster on loopback, for tests of `crest-rl sweep
--backend slurm` with the real `sbatch`. Tested with Debian 12's slurm-wlm 22.05.8
and munge 0.5.15 (scripts/setup-slurm installs them); needs root, as slurmd does.

Three daemons, each started in the foreground in a session of its own (setsid):
`munged` (its own key, socket, pid, log and seed files), `slurmctld` and `slurmd`,
with a slurm.conf that points AuthInfo at that munged's socket. Everything lives
under one directory; nothing under /etc, /run or /var is read or written (the
packages' own /etc/munge/munge.key and system services are never used).

Python API:
    h = start(dir="/tmp/x/cluster", cpus=2)   # returns once the node is idle
    env = dict(os.environ, **h.env)           # SLURM_CONF for sbatch, squeue, ...
    ...
    stop(h)                                   # stop(h, grace=0): SIGKILL at once

CLI (for a Rust test):
    python slurm_cluster.py start --dir D [--cpus 2] --pidfile H.json
    python slurm_cluster.py stop  --pidfile H.json [--grace 5]
`start` prints the handle as one JSON line on stdout and writes it to --pidfile:
{"dir", "conf", "node", "partition", "pids": {"munged", "slurmctld", "slurmd"},
"ports": {"slurmctld", "slurmd"}, "logs": {...}, "env": {"SLURM_CONF"}}. Exit
status: 0 ok; 1 the cluster did not come up (the ends of its logs on stderr), a
binary is missing (run scripts/setup-slurm), or, for stop, some process of it
outlived SIGKILL by 30 s; 2 bad arguments.
Times on a 2-core machine: start about 1 s (node idle), stop under 1 s.

Why it is done this way (Slurm 22.05):
  * No cgroups: proctrack/linuxproc (a job's processes are found through their
    parent PIDs), task/none, no accounting, no MPI plugin, so it runs in a
    container without systemd or a writable cgroup tree.
  * SlurmctldHost must be this machine's host name (slurmctld refuses to run as a
    controller otherwise); its address and the node's are 127.0.0.1, and
    CommunicationParameters=NoInAddrAny binds slurmd to that address only
    (slurmctld 22.05 still listens on 0.0.0.0, but nothing connects from outside:
    every address in slurm.conf is 127.0.0.1). The ports are chosen free, so
    clusters can share a machine.
  * slurmd forks slurmstepd (one per job) twice over, so it is reparented to init
    and is in a session of its own, as are the job's processes. They all carry
    SLURM_CONF=<this cluster's slurm.conf> in their environment (slurmstepd from
    slurmd's, the job's from sbatch's --export=ALL), and stop() finds them by it:
    it signals the three daemons, the members of their sessions, their
    descendants, and the processes whose environment names this slurm.conf, and
    nothing else.
  * stop(): `scancel` of the cluster's jobs first (a slurmstepd whose slurmctld is
    gone ignores SIGTERM and waits for it), then SIGTERM to the daemons and what is
    left of the jobs, then after `grace` seconds SIGKILL to whatever is left.
"""

import argparse
import dataclasses
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "squeue", "scancel", "sinfo")
NODE = "crest-node"
PARTITION = "crest"
# Unix socket paths must stay under 108 bytes.
MAX_DIR_LEN = 80
SETUP_HINT = "run scripts/setup-slurm (Debian: apt-get install slurm-wlm munge)"


@dataclasses.dataclass
class ClusterHandle:
    dir: str
    conf: str
    node: str
    partition: str
    pids: dict  # daemon name -> PID (each the leader of its own session)
    start_times: dict  # daemon name -> /proc start time, so a reused PID is never signalled
    ports: dict
    logs: dict
    env: dict  # what a client (sbatch, squeue, scancel) must add to its environment

    def to_json(self):
        return json.dumps(dataclasses.asdict(self))

    @staticmethod
    def from_json(text):
        return ClusterHandle(**json.loads(text))


def which(name):
    """The path of a Slurm or MUNGE executable (PATH, then /usr/sbin), or None."""
    return shutil.which(name) or shutil.which(name, path="/usr/sbin:/sbin:/usr/bin")


def missing():
    return [n for n in DAEMONS + CLIENTS if which(n) is None]


def _free_ports(n):
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _conf(d, host, cpus, ctld_port, slurmd_port):
    p = lambda name: os.path.join(d, name)  # noqa: E731
    return "\n".join([
        "# A throwaway one-node cluster written by python/testing/slurm_cluster.py",
        "ClusterName=crest",
        "SlurmctldHost=%s(127.0.0.1)" % host,
        "SlurmctldPort=%d" % ctld_port,
        "SlurmdPort=%d" % slurmd_port,
        "CommunicationParameters=NoInAddrAny",
        "SlurmUser=root",
        "SlurmdUser=root",
        "AuthType=auth/munge",
        "CredType=cred/munge",
        "AuthInfo=socket=%s" % p("munge.sock"),
        "StateSaveLocation=%s" % p("state"),
        "SlurmdSpoolDir=%s" % p("spool"),
        "SlurmctldPidFile=%s" % p("slurmctld.pid"),
        "SlurmdPidFile=%s" % p("slurmd.pid"),
        "SlurmctldLogFile=%s" % p("slurmctld.log"),
        "SlurmdLogFile=%s" % p("slurmd.log"),
        "SlurmctldDebug=info",
        "SlurmdDebug=info",
        "PlugStackConfig=%s" % p("plugstack.conf"),
        "MailProg=/bin/true",
        "ProctrackType=proctrack/linuxproc",
        "TaskPlugin=task/none",
        "JobAcctGatherType=jobacct_gather/none",
        "AccountingStorageType=accounting_storage/none",
        "JobCompType=jobcomp/none",
        "MpiDefault=none",
        "SwitchType=switch/none",
        "SchedulerType=sched/backfill",
        "SelectType=select/cons_tres",
        "SelectTypeParameters=CR_CPU",
        # scancel: SIGTERM, then SIGKILL after KillWait seconds.
        "KillWait=10",
        "ReturnToService=2",
        "NodeName=%s NodeAddr=127.0.0.1 NodeHostname=%s CPUs=%d State=UNKNOWN" % (NODE, host, cpus),
        "PartitionName=%s Nodes=%s Default=YES MaxTime=INFINITE State=UP" % (PARTITION, NODE),
        "",
    ])


def _procs():
    """{pid: (ppid, sid, state, start_time)} of every process, from /proc."""
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open("/proc/%s/stat" % pid) as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(pid)] = (int(fields[1]), int(fields[3]), fields[0], fields[19])
    return out


def _start_time(pid):
    return _procs().get(pid, (0, 0, "", ""))[3]


def _environ_names(pid, marker):
    try:
        with open("/proc/%d/environ" % pid, "rb") as f:
            return marker in f.read().split(b"\0")
    except OSError:
        return False


def _members(h):
    """Live processes of the cluster, as {(pid, start_time)}: the daemons (same PID
    and start time as recorded), the members of their sessions, their descendants,
    and every process whose environment holds SLURM_CONF=<this cluster's conf>
    (slurmstepd and the jobs); never this process."""
    procs = _procs()
    live = {pid: v for pid, v in procs.items() if v[2] != "Z" and pid != os.getpid()}
    roots = {pid for name, pid in h.pids.items() if pid in live and live[pid][3] == h.start_times.get(name)}
    found = set(roots)
    found |= {pid for pid, v in live.items() if v[1] in roots}
    frontier = list(found)
    while frontier:
        parent = frontier.pop()
        for pid, v in live.items():
            if v[0] == parent and pid not in found:
                found.add(pid)
                frontier.append(pid)
    marker = ("SLURM_CONF=" + h.conf).encode()
    found |= {pid for pid in live if pid not in found and _environ_names(pid, marker)}
    return {(pid, live[pid][3]) for pid in found}


def _signal(members, sig):
    procs = _procs()
    for pid, t in members:
        if procs.get(pid, (0, 0, "", ""))[3] != t:
            continue  # gone, or the PID was reused
        try:
            os.kill(pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


def _tail(path, n=15):
    try:
        with open(path, "rb") as f:
            lines = f.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return "(no %s)" % path
    return "\n".join(lines[-n:])


def _run(args, env, timeout=10):
    return subprocess.run(args, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout)


def start(dir=None, cpus=None, timeout=60.0):
    """Starts munged, slurmctld and slurmd under `dir` (made if absent; a fresh
    temp dir if None) and returns the handle once the node is idle."""
    gone = missing()
    if gone:
        raise RuntimeError("%s not found: %s" % (", ".join(gone), SETUP_HINT))
    if os.geteuid() != 0:
        raise RuntimeError("slurmd needs root")
    d = os.path.abspath(dir) if dir else tempfile.mkdtemp(prefix="slurm-", dir="/tmp")
    if len(d) > MAX_DIR_LEN:
        raise ValueError("dir %r is longer than %d characters: munged's socket path would be too long" % (d, MAX_DIR_LEN))
    os.makedirs(d, exist_ok=True)
    for sub in ("state", "spool"):
        os.makedirs(os.path.join(d, sub), exist_ok=True)
    cpus = cpus or os.cpu_count() or 1
    host = socket.gethostname().split(".")[0]
    ctld_port, slurmd_port = _free_ports(2)
    conf = os.path.join(d, "slurm.conf")
    with open(conf, "w") as f:
        f.write(_conf(d, host, cpus, ctld_port, slurmd_port))
    open(os.path.join(d, "plugstack.conf"), "w").close()
    key = os.path.join(d, "munge.key")
    fd = os.open(key, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(os.urandom(1024))
    sock = os.path.join(d, "munge.sock")

    env = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "SBATCH_", "SQUEUE_"))}
    env["SLURM_CONF"] = conf
    logs = {n: os.path.join(d, "%s.out" % n) for n in DAEMONS}
    logs.update(slurmctld_log=os.path.join(d, "slurmctld.log"), slurmd_log=os.path.join(d, "slurmd.log"))
    cmds = {
        "munged": [which("munged"), "--foreground", "--socket=" + sock, "--key-file=" + key,
                   "--pid-file=" + os.path.join(d, "munged.pid"), "--log-file=" + os.path.join(d, "munged.log"),
                   "--seed-file=" + os.path.join(d, "munged.seed")],
        "slurmctld": [which("slurmctld"), "-D", "-i", "-f", conf],
        "slurmd": [which("slurmd"), "-D", "-N", NODE, "-f", conf],
    }
    h = ClusterHandle(dir=d, conf=conf, node=NODE, partition=PARTITION, pids={}, start_times={},
                      ports={"slurmctld": ctld_port, "slurmd": slurmd_port}, logs=logs, env={"SLURM_CONF": conf})
    procs = {}
    deadline = time.monotonic() + timeout

    def launch(name):
        with open(logs[name], "wb") as out:
            p = subprocess.Popen(cmds[name], stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                 env=env, cwd=d, start_new_session=True, close_fds=True)
        procs[name] = p
        h.pids[name] = p.pid
        h.start_times[name] = _start_time(p.pid)

    def fail(why):
        stop(h, grace=0)
        for p in procs.values():
            p.poll()
        tails = "\n".join("--- %s:\n%s" % (os.path.basename(l), _tail(l)) for l in logs.values() if os.path.exists(l))
        raise RuntimeError("the Slurm cluster under %s %s\n%s" % (d, why, tails))

    def wait_for(what, ok):
        while not ok():
            for name, p in procs.items():
                if p.poll() is not None:
                    fail("did not come up: %s exited with %s" % (name, p.returncode))
            if time.monotonic() > deadline:
                fail("did not come up in %.0f s: no %s" % (timeout, what))
            time.sleep(0.1)

    try:
        launch("munged")
        wait_for("munged socket", lambda: os.path.exists(sock))
        launch("slurmctld")
        launch("slurmd")

        def idle():
            r = _run([which("sinfo"), "-h", "-n", NODE, "-o", "%T"], env)
            return r.returncode == 0 and r.stdout.strip() == "idle"

        wait_for("idle node", idle)
    except BaseException:
        if procs and not all(p.poll() is not None for p in procs.values()):
            stop(h, grace=0)
        raise
    return h


def _steps(h):
    """The cluster's live slurmstepd processes (one per running job)."""
    out = []
    for pid, _ in _members(h):
        try:
            with open("/proc/%d/cmdline" % pid, "rb") as f:
                if f.read().startswith(b"slurmstepd"):
                    out.append(pid)
        except OSError:
            pass
    return out


def stop(h, grace=5.0):
    """Stops that cluster and nothing else. grace > 0: `scancel` of every job of
    its partition, then SIGTERM to its daemons and whatever of its jobs is left,
    each phase given `grace` seconds; then SIGKILL to what is left (grace 0: SIGKILL
    at once, like a crashed machine). Returns True once none is left, False if some
    still are after 30 s more."""
    if grace > 0 and _members(h):
        # A slurmstepd whose slurmctld is gone waits for it (it ignores SIGTERM): so
        # the jobs end first, reported to a live controller.
        env = dict(os.environ, **h.env)
        try:
            _run([which("scancel"), "--quiet", "--partition", h.partition], env)
        except (OSError, subprocess.SubprocessError):
            pass
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and _steps(h):
            time.sleep(0.1)
        known = _members(h)
        _signal(known, signal.SIGTERM)
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and _members(h):
            time.sleep(0.1)
    deadline = time.monotonic() + 30
    while True:
        left = _members(h)
        if not left:
            break
        if time.monotonic() > deadline:
            return False
        _signal(left, signal.SIGKILL)
        time.sleep(0.1)
    for pid in h.pids.values():  # reap them if they are our children (API use)
        try:
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            pass
    return True


def _main(argv):
    p = argparse.ArgumentParser(description="A loopback one-node Slurm cluster for tests.")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("start")
    s.add_argument("--dir")
    s.add_argument("--cpus", type=int)
    s.add_argument("--timeout", type=float, default=60.0)
    s.add_argument("--pidfile", required=True)
    t = sub.add_parser("stop")
    t.add_argument("--pidfile", required=True)
    t.add_argument("--grace", type=float, default=5.0)
    a = p.parse_args(argv)
    try:
        if a.cmd == "start":
            h = start(a.dir, a.cpus, a.timeout)
        else:
            with open(a.pidfile) as f:
                h = ClusterHandle.from_json(f.read())
            if not stop(h, a.grace):
                print("slurm_cluster: processes of %s still alive" % h.dir, file=sys.stderr)
                return 1
            os.unlink(a.pidfile)
            return 0
    except ValueError as e:
        print("slurm_cluster: %s" % e, file=sys.stderr)
        return 2
    except RuntimeError as e:
        print("slurm_cluster: %s" % e, file=sys.stderr)
        return 1
    with open(a.pidfile + ".tmp", "w") as f:
        f.write(h.to_json() + "\n")
    os.replace(a.pidfile + ".tmp", a.pidfile)
    print(h.to_json(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
