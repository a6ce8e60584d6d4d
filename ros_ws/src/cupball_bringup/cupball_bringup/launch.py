"""Launch the cupball graph from Python: each node in its own process, or all in one.

``run_graph`` starts the plant, sensor, estimator, controller, clock driver and recorder,
waits for discovery, runs one scenario in lockstep, writes the recording and shuts every
process down. If a node dies or a step times out it names the node, stops the others (the
recorder closes a readable partial recording) and raises ``GraphError``.

Every run gets its own ``ROS_DOMAIN_ID`` (1-101, held by a lock file for the run's duration)
and DDS discovery restricted to localhost (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), and a
run ID: its nodes live in the namespace ``/cupball_<run ID>`` (topics stay ``/cupball/...``),
and a node that sees a publisher of another run on its topics fails the run, naming it
(``cupball_ros.ros_io.LoopNode``). Liveness: the clock driver watches the loop nodes (every
step); this launcher watches every node process's heartbeat lines and fails the run, naming
the process, when one is silent for longer than the step timeout (a stopped or hung clock or
recorder). Node logs of a failed run stay in ``$TMPDIR/cupball-runs/run-*`` (the newest
``KEPT_RUN_LOGS``; older ones are removed).
"""
from __future__ import annotations

import ctypes
import fcntl
import math
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from cupball_core import registry
from cupball_core.cli import MAX_SEED
from cupball_core.config import DEFAULT_CONFIG, Config, load_parameter_file, nest
from cupball_core.outputs import prepare_output_dir
from cupball_core.problem import solve_scenario
from cupball_core.scenario import Scenario
from cupball_ros.host import HEARTBEAT_ENV, LAUNCHER_PID_ENV, LINK_TIMEOUT_S
from cupball_ros.dds import apply_domain
from cupball_ros.shm import remove_stale_segments

from .parameters import check_parameters, ros_arg_parameters

NODES = {
    "plant": "cupball_plant.plant_node:PlantNode",
    "sensor": "cupball_sensor.sensor_node:SensorNode",
    "estimator": "estimator.estimator_node:EstimatorNode",
    "clock": "cupball_bringup.clock_node:ClockNode",
    "recorder": "cupball_bringup.recorder_node:RecorderNode",
}
#: The node that hosts a registry controller (a policy); a ``module:Class`` naming a ROS node
#: class is hosted as it is.
CONTROLLER_NODES = {"ofc": "ofc_controller.controller_node:OFCControllerNode"}
POLICY_NODE = "cupball_ros.controller_node:PolicyControllerNode"
DOMAIN_LOCKS = Path(tempfile.gettempdir()) / "cupball-domains"
MAX_DOMAIN_ID = 101  # higher ids collide with the ephemeral port range (reference note)
#: Node logs of runs, one ``run-*`` folder each (kept when the run failed).
RUN_LOGS = Path(tempfile.gettempdir()) / "cupball-runs"
KEPT_RUN_LOGS = 20
#: Start-up allowance for a node process's first heartbeat (s): interpreter start and imports
#: take 1-5 s on a 2-core machine, and over 20 s at a load average of 15 (measured); a node
#: that cannot find its peers gives up and reports after LINK_TIMEOUT_S itself. A process
#: stopped (SIGSTOP) before its first heartbeat is named after the step timeout.
FIRST_HEARTBEAT_S = 60.0 + LINK_TIMEOUT_S


class GraphError(RuntimeError):
    """A graph run failed; ``bag_dir`` holds whatever was recorded."""

    def __init__(self, message: str, bag_dir: Path | None = None) -> None:
        super().__init__(message)
        self.bag_dir = bag_dir


@dataclass
class RunResult:
    bag_dir: Path
    seconds: float
    n_steps: int
    runs: int
    domain_id: int
    lockstep_s: float | None = None
    logs: dict[str, str] = field(default_factory=dict)
    log_dir: Path | None = None   # kept node logs (keep_logs=True), else None
    run_id: str = ""
    #: The recorder's counters: ``recorder.messages`` written, ``recorder.repeats`` (a step
    #: received again, written once), ``recorder.reordered`` (a step older than one already
    #: received on the same topic).
    recorder: dict[str, int] = field(default_factory=dict)


def controller_class(name: str) -> str:
    """The node class (``module:Class``) that runs controller ``name``: a registry name or a
    ``module:Class`` policy in the generic controller node, or a ``module:Class`` node class.
    Imports it here, so a controller that cannot be loaded fails before any node starts."""
    if name in CONTROLLER_NODES:
        return CONTROLLER_NODES[name]
    cls = registry.resolve("controller", name)
    from rclpy.node import Node

    return name if isinstance(cls, type) and issubclass(cls, Node) else POLICY_NODE


class DomainLease:
    """Hold a free ROS_DOMAIN_ID for this process (an flock'ed file per id)."""

    def __init__(self, preferred: int | None = None) -> None:
        DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
        start = preferred or (os.getpid() % MAX_DOMAIN_ID) + 1
        for offset in range(MAX_DOMAIN_ID):
            candidate = (start - 1 + offset) % MAX_DOMAIN_ID + 1
            fh = open(DOMAIN_LOCKS / f"{candidate}.lock", "w")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                continue
            self.domain_id, self._fh = candidate, fh
            return
        raise GraphError(f"no free ROS_DOMAIN_ID in 1..{MAX_DOMAIN_ID}")

    def release(self) -> None:
        self._fh.close()


def ros_environment(domain_id: int, heartbeat_s: float = 0.5) -> dict[str, str]:
    """Environment of every node process: the run domain's settings (``dds.apply_domain``),
    the launcher's PID and the heartbeat period (s)."""
    env = dict(os.environ)
    apply_domain(env, domain_id)
    env.update({LAUNCHER_PID_ENV: str(os.getpid()), HEARTBEAT_ENV: f"{heartbeat_s:.6g}"})
    env.setdefault("ROS_LOG_DIR", str(Path(tempfile.gettempdir()) / "cupball-ros-log"))
    return env


def write_parameters(path: Path, cfg: Config, run: dict) -> None:
    """The run's ROS parameter file: the configuration plus run, recorder and lockstep settings."""
    flat = {**cfg.to_flat(), **run}
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": nest(flat)}}, sort_keys=False))


def check_run_arguments(runs, seed, step_timeout_s) -> None:
    """Raise ValueError naming a bad batch size, seed or step timeout (before any node starts)."""
    if not (isinstance(runs, int) and not isinstance(runs, bool) and runs >= 1):
        raise ValueError(f"runs = {runs!r}: expected a positive integer")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed <= MAX_SEED):
        raise ValueError(f"seed = {seed!r}: expected an integer in 0..{MAX_SEED} (ROS int64)")
    if not (isinstance(step_timeout_s, (int, float)) and not isinstance(step_timeout_s, bool)
            and math.isfinite(step_timeout_s) and step_timeout_s > 0):
        raise ValueError(f"step timeout = {step_timeout_s!r} s: expected a finite positive number")


def solve_or_raise(sc: Scenario, source) -> None:
    """Solve the scenario's gains (cached for the nodes); a parameter set the solver cannot
    handle raises ValueError naming the configuration and the scenario."""
    try:
        with np.errstate(all="ignore"):  # the error below says it; no overflow warnings
            solve_scenario(sc)
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"configuration {source or DEFAULT_CONFIG}, model {sc.internal_model}, "
                         f"block {sc.block}: the gains cannot be computed: {exc} (check the "
                         "model, noise and solver parameters)") from exc


def new_log_dir() -> Path:
    """A fresh ``run-*`` folder under RUN_LOGS; prunes all but the newest KEPT_RUN_LOGS that
    are older than 10 minutes (so a running run's folder stays)."""
    RUN_LOGS.mkdir(parents=True, exist_ok=True)
    ages = {}
    for path in RUN_LOGS.glob("run-*"):
        try:
            ages[path] = time.time() - path.stat().st_mtime
        except OSError:  # removed meanwhile by another launcher's pruning
            continue
    for path in sorted(ages, key=ages.get)[KEPT_RUN_LOGS:]:
        if ages[path] > 600:
            shutil.rmtree(path, ignore_errors=True)
    return Path(tempfile.mkdtemp(prefix="run-", dir=RUN_LOGS))


def run_graph(out: str | Path, internal_model: str = "full", block: int = 3, runs: int = 10,
              seed: int = 0, config: Config | str | Path | None = None,
              controller: str = registry.DEFAULTS["controller"], single_process: bool = False,
              step_timeout_s: float = 5.0, parameters: dict | None = None, domain_id: int | None = None,
              progress: Callable[[int, int], None] | None = None,
              plant: str = registry.DEFAULTS["plant"], ros_args: list[str] | None = None,
              keep_logs: bool = False, python_path: list[str] | None = None,
              announce: Callable[[int], None] | None = None) -> RunResult:
    """Run one scenario through the graph and record it into the new bag directory ``out``.

    ``controller`` and ``plant`` are registry names or ``module:Class`` paths. Components'
    own parameters (registry ``PARAMETERS``, ROS names ``<component>.<key>``, e.g.
    ``{"pd.kp": 60.0}`` or ``replay.recording``) come from the ``config`` file (a
    ``controller:`` section or ``/**``), then ``parameters``, then ``-p`` of ``ros_args``
    (extra ROS arguments given to every node, ``["-p", "pd.kp:=60.0"]``); a name that no
    node of the run declares is a ValueError naming it. ``python_path``: folders put on
    every node's PYTHONPATH (and this process's, for the import check). ``keep_logs``: keep
    the node logs (``RunResult.log_dir``). ``announce(domain_id)`` is called once the run's
    ROS domain is leased.
    """
    check_run_arguments(runs, seed, step_timeout_s)
    for folder in reversed(python_path or []):
        if str(folder) not in sys.path:
            sys.path.insert(0, str(folder))
    cfg, file_params = (config, {}) if isinstance(config, Config) else load_parameter_file(config)
    ros_args = list(ros_args or [])
    extra = check_parameters({**file_params, **(parameters or {}), **ros_arg_parameters(ros_args)},
                             controller, plant, "parameters of the run")
    sc = Scenario(cfg, internal_model, block, plant)
    classes = {**NODES, "controller": controller_class(controller)}
    out = prepare_output_dir(out)
    solve_or_raise(sc, None if isinstance(config, Config) else config)  # the nodes read the cache
    work = new_log_dir()
    run_id = secrets.token_hex(4)
    params = work / "params.yaml"
    groups = {"graph": list(classes.values())} if single_process else {k: [v] for k, v in classes.items()}
    logs = {name: work / f"{name}.log" for name in groups}
    procs: dict[str, subprocess.Popen] = {}
    log_files, readers = {}, []
    lease = DomainLease(domain_id)
    try:  # from here on everything is released in the finally clause, whatever fails
        write_parameters(params, cfg, {
            "run.internal_model": internal_model, "run.block": block, "run.plant": plant,
            "run.controller": controller, "run.runs": runs, "run.seed": seed,
            "recorder.output": str(out),
            "lockstep.step_timeout_s": float(step_timeout_s), **extra})
        env = ros_environment(lease.domain_id, heartbeat_period(step_timeout_s))
        if python_path:
            env["PYTHONPATH"] = os.pathsep.join([*map(str, python_path), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        if announce is not None:
            announce(lease.domain_id)
        log_files = {name: open(path, "w") for name, path in logs.items()}
        t0 = time.monotonic()
        watch = Watch(t0, progress)
        for name, cls in groups.items():
            procs[name] = subprocess.Popen(
                [sys.executable, "-m", "cupball_ros.host", *cls, "--ros-args", "--params-file",
                 str(params), "-p", "use_sim_time:=true", "-r", f"__ns:=/cupball_{run_id}", *ros_args],
                env=env, stdout=subprocess.PIPE, stderr=log_files[name], text=True,
                preexec_fn=_die_with(os.getpid()))
            readers.append(threading.Thread(target=_read_lines, args=(name, procs[name], watch),
                                            daemon=True))
            readers[-1].start()
        failure, hear_out = _supervise(procs, logs, watch, step_timeout_s)
    finally:  # also on Ctrl-C: the recorder then closes a readable partial recording
        _stop(procs)
        for reader in readers:
            reader.join(timeout=1.0)  # the processes have exited: their stdout is at EOF
        for fh in log_files.values():
            fh.close()
        for p in procs.values():
            if p.stdout:
                p.stdout.close()
        lease.release()
        remove_stale_segments()
    if failure:
        failure = "; ".join([failure, *(f"{name}: {c}" for name in hear_out if (c := _complaints(logs[name])))])
        raise GraphError(f"{failure} (run {run_id}, ROS_DOMAIN_ID {lease.domain_id}); partial "
                         f"recording kept in {out}; node logs in {work}", out)
    result = RunResult(out, time.monotonic() - t0, sc.n_steps, runs, lease.domain_id,
                       watch.lockstep_s, {k: v.read_text() for k, v in logs.items()},
                       log_dir=work if keep_logs else None, run_id=run_id, recorder=dict(watch.recorder))
    if not keep_logs:
        shutil.rmtree(work, ignore_errors=True)
    return result


def _die_with(launcher_pid: int):
    """``preexec_fn`` of a node process: SIGTERM when the launcher dies (PR_SET_PDEATHSIG,
    inherited across exec), requested in the child before it runs any Python, and an
    immediate exit if the launcher died even earlier. No window is left open."""
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up here, not after fork

    def preexec() -> None:
        prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        if os.getppid() != launcher_pid:
            os._exit(130)
    return preexec


def heartbeat_period(step_timeout_s: float) -> float:
    """Heartbeat period of the node processes (s): at least four beats per step timeout."""
    return max(0.01, min(0.5, step_timeout_s / 4))


@dataclass
class Watch:
    """What the launcher learns from the node processes' stdout lines."""

    started: float
    progress: Callable[[int, int], None] | None = None
    last_line: dict[str, float] = field(default_factory=dict)  # process -> monotonic time
    lockstep_s: float | None = None
    recorder: dict[str, int] = field(default_factory=dict)     # the recorder's counters


def _read_lines(name: str, proc: subprocess.Popen, watch: Watch) -> None:
    """Note every line's arrival (liveness) and parse progress, timing and recorder counters."""
    for line in proc.stdout:
        watch.last_line[name] = time.monotonic()
        word, _, rest = line.strip().partition(" ")
        if word == "lockstep_seconds":
            watch.lockstep_s = float(rest)
        elif word == "progress" and watch.progress is not None:
            k, n = rest.split("/")
            watch.progress(int(k), int(n))
        elif word in ("heartbeat", "recorder"):
            watch.recorder.update({k: int(v) for k, v in
                                   (kv.split("=") for kv in rest.split() if kv.startswith("recorder."))})


def _tail(path: Path, lines: int = 3) -> str:
    text = [l for l in path.read_text().splitlines() if l.strip() and "lark" not in l]
    errors = [l for l in text if l.startswith("error:")]
    return " | ".join((errors or text)[-lines:])


def _complaints(path: Path) -> str:
    """The ``error:`` and ``warning:`` lines of a node log, joined."""
    return " | ".join(l for l in path.read_text().splitlines() if l.startswith(("error:", "warning:")))


def _silent(procs: dict[str, subprocess.Popen], watch: Watch, step_timeout_s: float) -> str | None:
    """A message naming the running process silent for longest beyond the step timeout."""
    now, late = time.monotonic(), []
    for name, p in procs.items():
        last = watch.last_line.get(name)
        starting = last is None and _state(p.pid) not in ("T", "t")
        limit = FIRST_HEARTBEAT_S if starting else step_timeout_s
        quiet = now - (last if last is not None else watch.started)
        if p.poll() is None and quiet > limit:
            late.append((quiet, name, limit))
    if not late:
        return None
    # A stopped process soon blocks its peers' writers too (reliable delivery), so they fall
    # silent as well: name a stopped one first, else the one silent for longest.
    stopped = [n for n, p in procs.items() if p.poll() is None and _state(p.pid) in ("T", "t")]
    if stopped:
        return (f"node process '{stopped[0]}' gave no sign of life: it is stopped (SIGSTOP or a "
                f"debugger), and the run stalled ({max(late)[1]} silent for {max(late)[0]:.1f} s)")
    quiet, name, limit = max(late)
    return f"node process '{name}' gave no sign of life for {quiet:.1f} s (limit {limit:g} s): it is hung"


def _state(pid: int) -> str:
    """The process state letter of /proc/PID/stat (R, S, T stopped, Z, ...), '' if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return ""


def _supervise(procs: dict[str, subprocess.Popen], logs: dict[str, Path], watch: Watch,
               step_timeout_s: float, exit_grace_s: float = 10.0) -> tuple[str | None, list[str]]:
    """Wait for every process; return a message naming the first one that failed (None if
    none did) and the processes whose own last words (read once stopped) complete it.

    A process that dies, or prints no line (heartbeat) for longer than ``step_timeout_s``, is
    named. Once the clock driver (or the single graph process) is done, the others must exit
    within ``exit_grace_s``; one that does not is named and the run fails.
    """
    driver = "graph" if "graph" in procs else "clock"
    driver_done_at = None
    while True:
        codes = {name: p.poll() for name, p in procs.items()}
        for name, code in codes.items():
            if code not in (None, 0):
                how = f"was killed by signal {-code}" if code < 0 else f"exited with status {code}"
                detail = _tail(logs[name])
                return f"node process '{name}' {how}" + (f": {detail}" if detail else ""), []
        if all(code == 0 for code in codes.values()):
            return None, []
        silent = _silent(procs, watch, step_timeout_s)
        if silent:
            return silent, []
        if codes[driver] == 0:
            driver_done_at = driver_done_at or time.monotonic()
            if time.monotonic() - driver_done_at > exit_grace_s:
                late = [n for n, c in codes.items() if c is None]
                return f"node process(es) {late} did not exit {exit_grace_s} s after the last step", list(procs)
        time.sleep(0.02)


def _stop(procs: dict[str, subprocess.Popen], grace_s: float = 3.0) -> None:
    """SIGTERM the processes still running (the recorder then closes its file), then SIGKILL.
    SIGCONT lets a stopped process act on the SIGTERM."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            p.send_signal(signal.SIGCONT)
    deadline = time.monotonic() + grace_s
    for p in procs.values():
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
