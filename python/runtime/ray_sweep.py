"""Ray driver of `crest-rl sweep`: runs each run of a sweep as one Ray task on an
existing Ray cluster.

The Rust CLI writes OUT/sweep.toml and a plan file, then runs

    python ray_sweep.py --address ADDR --exe /path/to/crest-rl --out OUT --plan PLAN.json
                        [--storage shared|archive] [--max-retries 3]

PLAN.json: {"tasks": [{"index": 0, "name": "td3-Pendulum-v1-seed0", "num_cpus": 1}, ...]}
(num_cpus defaults to 1; names are plain file names, unique, as are the indices).

--address: a Ray address, host:port of the head's GCS, or `auto` (RAY_ADDRESS, or the
  cluster last started on this machine). The environment must carry whatever the
  cluster needs, e.g. RAY_AUTH_TOKEN_PATH (Ray 2.61 uses token auth by default).
--exe: crest-rl's path, the same on every node (checked on this machine only).
--storage shared (default): OUT is on a disk every node sees at the same path. A task
  runs `EXE sweep --task INDEX OUT` with stdout+stderr appended to OUT/logs/NAME.log
  (one header line per attempt). That command trains into OUT/work/NAME, resumes it
  from its last checkpoint, renames it to OUT/runs/NAME when done, and is a no-op when
  OUT/runs/NAME exists; so a retried task goes on where the lost one stopped.
--storage archive: no shared disk. A task gets the text of OUT/sweep.toml, writes it to
  a fresh temp dir T on its node, runs `EXE sweep --task INDEX T`, and returns its log
  and T/runs/NAME as tar.gz bytes through the object store (a retry starts over). The
  driver extracts it into OUT/work/.incoming-NAME and renames that to OUT/runs/NAME, so
  OUT/runs never holds a half-written run; it writes the log to OUT/logs/NAME.log.
--max-retries N: Ray retries a task up to N times, after a lost node or worker and
  after a failed run (a non-zero exit, or no OUT/runs/NAME after a zero one).

A run whose OUT/runs/NAME already exists is not submitted. Each finished run prints one
line, `[k/N] NAME finished in X s on node IP (NODE_ID)`, X being the successful
attempt's own time. A failed run's whole error is appended to OUT/logs/NAME.log, and
so is the reason when the cluster cannot be reached (no run starts then). Exit status: 0 all runs finished; 1 some failed (their names on
stderr, one `failed: NAME: why` line each) or the cluster could not be reached; 2 bad
arguments or no `ray` package (one line on stderr).

Each task needs 1 Ray worker process plus crest-rl; the crest-rl child is killed when its
Ray worker dies (PR_SET_PDEATHSIG), so a lost worker leaves no orphan training into
OUT/work/NAME beside its retry. Only the standard library and `ray` are used; no
runtime_env is needed (the task functions travel pickled by value).
"""

import argparse
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time

NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9._+=-]*$")
LOG_TAIL_LINES = 40


class BadArgs(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise BadArgs(message)


def parse_args(argv):
    p = _Parser(prog="ray_sweep.py", description="Run a crest-rl sweep on a Ray cluster.")
    p.add_argument("--address", required=True)
    p.add_argument("--exe", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--plan", required=True)
    p.add_argument("--storage", choices=["shared", "archive"], default="shared")
    p.add_argument("--max-retries", type=int, default=3)
    a = p.parse_args(argv)
    if a.max_retries < 0:
        raise BadArgs("--max-retries must be >= 0")
    a.exe = os.path.abspath(a.exe)
    if not (os.path.isfile(a.exe) and os.access(a.exe, os.X_OK)):
        raise BadArgs("--exe %s is not an executable file" % a.exe)
    a.out = os.path.abspath(a.out)
    if not os.path.isfile(os.path.join(a.out, "sweep.toml")):
        raise BadArgs("--out %s has no sweep.toml" % a.out)
    a.tasks = load_plan(a.plan)
    return a


def load_plan(path):
    try:
        with open(path) as f:
            plan = json.load(f)
    except (OSError, ValueError) as e:
        raise BadArgs("--plan %s: %s" % (path, e))
    tasks = plan.get("tasks") if isinstance(plan, dict) else None
    if not isinstance(tasks, list):
        raise BadArgs("--plan %s: no \"tasks\" list" % path)
    names, indices, out = set(), set(), []
    for i, t in enumerate(tasks):
        where = "--plan %s: tasks[%d]" % (path, i)
        if not isinstance(t, dict):
            raise BadArgs("%s is not an object" % where)
        index, name, cpus = t.get("index"), t.get("name"), t.get("num_cpus", 1)
        if not isinstance(index, int) or isinstance(index, bool) or index < 0:
            raise BadArgs("%s: index must be an integer >= 0" % where)
        if not isinstance(name, str) or not NAME_RE.match(name):
            raise BadArgs("%s: name %r is not a plain file name" % (where, name))
        if isinstance(cpus, bool) or not isinstance(cpus, (int, float)) or cpus < 0:
            raise BadArgs("%s: num_cpus must be a number >= 0" % where)
        if name in names or index in indices:
            raise BadArgs("%s: duplicate name or index" % where)
        names.add(name)
        indices.add(index)
        out.append({"index": index, "name": name, "num_cpus": cpus})
    return out


# ---------------------------------------------------------------- task side


def _node():
    import ray

    return ray.util.get_node_ip_address(), ray.get_runtime_context().get_node_id()


# Starts crest-rl through a tiny Python stub that asks Linux to SIGKILL it when its
# parent, the Ray worker, dies (PR_SET_PDEATHSIG survives exec), then execs it. A stub
# rather than preexec_fn: the Ray worker has threads, and preexec_fn is unsafe there.
_PDEATHSIG_STUB = (
    "import ctypes, os, sys\n"
    "ppid = int(sys.argv[1])\n"
    "ctypes.CDLL(None, use_errno=True).prctl(1, 9)\n"
    "if os.getppid() != ppid: sys.exit(137)\n"
    "os.execv(sys.argv[2], sys.argv[2:])\n"
)


def _run(cmd, log_file):
    if sys.platform.startswith("linux"):
        cmd = [sys.executable, "-c", _PDEATHSIG_STUB, str(os.getpid())] + cmd
    return subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=log_file,
                          stderr=subprocess.STDOUT, close_fds=True).returncode


def _tail(path, n=LOG_TAIL_LINES):
    try:
        with open(path, "rb") as f:
            lines = f.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return ""
    return "\n".join(lines[-n:])


def task_shared(exe, index, name, out):
    """One run on a shared OUT. Raises on failure (Ray retries it)."""
    ip, node_id = _node()
    if not os.path.isdir(out):
        raise RuntimeError("OUT %s is not visible on node %s" % (out, ip))
    logs = os.path.join(out, "logs")
    os.makedirs(logs, exist_ok=True)
    log = os.path.join(logs, name + ".log")
    start = time.time()
    with open(log, "ab") as f:
        f.write(("=== ray_sweep: attempt on node %s (%s) pid %d at %s ===\n" % (
            ip, node_id, os.getpid(), time.strftime("%Y-%m-%dT%H:%M:%S%z"))).encode())
        f.flush()
        rc = _run([exe, "sweep", "--task", str(index), out], f)
    if rc != 0:
        raise RuntimeError("exit status %d on node %s; see %s" % (rc, ip, log))
    if not os.path.isdir(os.path.join(out, "runs", name)):
        raise RuntimeError("exit status 0 but no runs/%s on node %s" % (name, ip))
    return {"ip": ip, "node_id": node_id, "seconds": time.time() - start}


def _remove_stale_temp_dirs():
    """Removes the temp dirs of archive tasks whose Ray worker died (a lost node
    cannot clean up after itself): crest-ray-task-PID-* with no process PID."""
    root = tempfile.gettempdir()
    for entry in os.listdir(root):
        m = re.match(r"^crest-ray-task-(\d+)-", entry)
        if not m:
            continue
        try:
            os.kill(int(m.group(1)), 0)
        except ProcessLookupError:
            shutil.rmtree(os.path.join(root, entry), ignore_errors=True)
        except OSError:
            pass


def task_archive(exe, index, name, sweep_toml):
    """One run in a temp dir of its node; returns the run dir as tar.gz bytes."""
    ip, node_id = _node()
    start = time.time()
    _remove_stale_temp_dirs()
    tmp = tempfile.mkdtemp(prefix="crest-ray-task-%d-" % os.getpid())
    try:
        with open(os.path.join(tmp, "sweep.toml"), "w") as f:
            f.write(sweep_toml)
        log = os.path.join(tmp, "ray_sweep.log")  # beside runs/, not in the archive
        with open(log, "ab") as f:
            f.write(("=== ray_sweep: attempt on node %s (%s) pid %d at %s ===\n" % (
                ip, node_id, os.getpid(), time.strftime("%Y-%m-%dT%H:%M:%S%z"))).encode())
            f.flush()
            rc = _run([exe, "sweep", "--task", str(index), tmp], f)
        # The run's own training output (written by `sweep --task` into T/logs/NAME.log).
        train_log = os.path.join(tmp, "logs", name + ".log")
        if os.path.isfile(train_log):
            with open(train_log, "rb") as src, open(log, "ab") as f:
                shutil.copyfileobj(src, f)
        run = os.path.join(tmp, "runs", name)
        if rc != 0 or not os.path.isdir(run):
            why = "exit status %d" % rc if rc != 0 else "exit status 0 but no runs/%s" % name
            tail = _tail(log)
            last = tail.splitlines()[-1] if tail else ""
            raise RuntimeError("%s on node %s: %s\n--- end of its log ---\n%s" % (
                why, ip, last, tail))
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w:gz") as tar:
            tar.add(run, arcname=name)
        with open(log, "rb") as f:
            log_text = f.read().decode("utf-8", "replace")
        return {"ip": ip, "node_id": node_id, "seconds": time.time() - start,
                "tar": buf.getvalue(), "log": log_text}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# -------------------------------------------------------------- driver side


def install_archive(out, name, data):
    """Extracts a run's tar.gz into OUT/work/.incoming-NAME, then renames it into
    OUT/runs/NAME (same file system, so atomic)."""
    work = os.path.join(out, "work")
    runs = os.path.join(out, "runs")
    os.makedirs(work, exist_ok=True)
    os.makedirs(runs, exist_ok=True)
    incoming = os.path.join(work, ".incoming-" + name)
    shutil.rmtree(incoming, ignore_errors=True)
    os.makedirs(incoming)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        for m in tar.getmembers():
            if m.name != name and not m.name.startswith(name + "/"):
                raise RuntimeError("archive member %r is outside %s/" % (m.name, name))
        try:
            tar.extractall(incoming, filter="data")
        except TypeError:  # Python without extraction filters (< 3.11.4)
            tar.extractall(incoming)
    os.rename(os.path.join(incoming, name), os.path.join(runs, name))
    os.rmdir(incoming)


def write_log(out, name, text):
    logs = os.path.join(out, "logs")
    os.makedirs(logs, exist_ok=True)
    with open(os.path.join(logs, name + ".log"), "a") as f:
        f.write(text if text.endswith("\n") else text + "\n")


def first_line(e):
    text = str(e).strip()
    # RayTaskError's text starts with the task's name and traceback; keep the cause.
    cause = getattr(e, "cause", None)
    if cause is not None:
        text = str(cause).strip() or text
    return text.splitlines()[0] if text else type(e).__name__


def gcs_unreachable(address, timeout=10.0):
    """A quick TCP probe of a host:port address (ray.init would retry for minutes).
    Returns why it failed, or None (also for `auto` and other forms, left to Ray)."""
    import socket

    if address.startswith("ray://"):
        return None
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        return None
    host = host.strip("[]")
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection((host, int(port)), timeout=2.0).close()
            return None
        except OSError as e:
            if time.monotonic() > deadline:
                return "no GCS answers at %s (%s)" % (address, e)
        time.sleep(0.5)


def main(argv):
    try:
        a = parse_args(argv)
    except BadArgs as e:
        print("ray_sweep: %s" % e, file=sys.stderr)
        return 2
    try:
        import ray
    except ImportError as e:
        print("ray_sweep: cannot import ray (%s); pip install ray" % e, file=sys.stderr)
        return 2

    # A SIGTERM (the Rust CLI being stopped) ends the job: Ray then kills its workers,
    # and with them the crest-rl children.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))

    runs = os.path.join(a.out, "runs")
    todo, n = [], len(a.tasks)
    k = 0
    for t in a.tasks:
        if os.path.isdir(os.path.join(runs, t["name"])):
            k += 1
            print("[%d/%d] %s already finished" % (k, n, t["name"]), flush=True)
        else:
            todo.append(t)
    if not todo:
        return 0

    why = gcs_unreachable(a.address)
    if not why:
        try:
            ray.init(address=a.address, logging_level="WARNING", log_to_driver=False,
                     configure_logging=True)
        except Exception as e:
            why = first_line(e)
    if why:
        why = "cannot connect to Ray at %s: %s" % (a.address, why)
        for t in todo:
            write_log(a.out, t["name"], "=== ray_sweep: not started: %s ===" % why)
        print("ray_sweep: %s" % why, file=sys.stderr)
        return 1

    if a.storage == "shared":
        remote = ray.remote(task_shared)
    else:
        remote = ray.remote(task_archive)
        with open(os.path.join(a.out, "sweep.toml")) as f:
            sweep_toml = f.read()
        toml_ref = ray.put(sweep_toml)

    pending = {}
    for t in todo:
        opts = remote.options(num_cpus=t["num_cpus"], max_retries=a.max_retries,
                              retry_exceptions=True, name="crest-sweep:" + t["name"])
        if a.storage == "shared":
            ref = opts.remote(a.exe, t["index"], t["name"], a.out)
        else:
            ref = opts.remote(a.exe, t["index"], t["name"], toml_ref)
        pending[ref] = t

    failed = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            t = pending.pop(ref)
            name = t["name"]
            try:
                res = ray.get(ref)
                if a.storage == "archive":
                    write_log(a.out, name, res["log"])
                    install_archive(a.out, name, res["tar"])
            except Exception as e:
                why = first_line(e)
                failed.append((name, why))
                # The whole error (Ray's traceback, an archive task's log tail) beside the
                # run's own output, which a shared-storage task has appended already.
                write_log(a.out, name, "=== ray_sweep: failed: %s ===\n%s" % (why, e))
                k += 1
                print("[%d/%d] %s FAILED: %s" % (k, n, name, why), flush=True)
                continue
            k += 1
            print("[%d/%d] %s finished in %.1f s on node %s (%s)" % (
                k, n, name, res["seconds"], res["ip"], res["node_id"][:12]), flush=True)
    ray.shutdown()
    if failed:
        for name, why in failed:
            print("failed: %s: %s" % (name, why), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
