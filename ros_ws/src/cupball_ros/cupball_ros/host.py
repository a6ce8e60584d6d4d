"""Host cupball nodes in this process: init, wait for links, spin until every duty is done.

Used by each node's ``main()`` (one node per process) and by ``cupball_ros.host`` (any
set of nodes in one process); it ends the process. Exit status: 0 done, 1 a node failed,
3 the run failed (a step timed out, a publisher of another run was seen), 130 interrupted or
stopped (SIGTERM, or the parent process died). With ``CUPBALL_HEARTBEAT_S`` set (the launcher
does) the process prints a ``heartbeat`` line to stdout that often (s), also while it waits
for peers and for its last messages to be acknowledged, so the launcher can tell a stopped or
hung process from a slow one.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys
import time
from pathlib import Path
from typing import NoReturn

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from cupball_core.registry import load_class

from .ros_io import make_executor, wait_for_links


# A finished process keeps its readers alive this long, a few writer heartbeats (50 ms,
# cupball_ros/fastdds_profile.xml), so they acknowledge the last messages they received;
# otherwise a peer waiting for those acknowledgements (``LoopNode.flush``) waits for nothing.
ACK_LINGER_S = 0.2
# How long a node waits for its peers at start-up before it fails, naming the missing topics.
LINK_TIMEOUT_S = 20.0


#: Set by the launcher to the heartbeat period (s).
HEARTBEAT_ENV = "CUPBALL_HEARTBEAT_S"


class StepTimeout(RuntimeError):
    """The run cannot go on: a node set ``error`` (a step timed out, a foreign publisher)."""


def say(line: str) -> None:
    """Print a line to stdout (the launcher reads it); a launcher that is gone (broken pipe)
    is not an error here: PR_SET_PDEATHSIG stops this process."""
    try:
        print(line, flush=True)
    except (BrokenPipeError, ValueError):  # ValueError: stdout already closed
        pass


def heartbeat(nodes) -> str:
    """The heartbeat line: ``heartbeat`` and each node's ``status()`` words."""
    words = [w for n in nodes for w in (n.status() if hasattr(n, "status") else [])]
    return " ".join(["heartbeat", *words])


def start_heartbeat(nodes) -> None:
    """Print a heartbeat line every ``$CUPBALL_HEARTBEAT_S`` s of steady time (no-op unset)."""
    period = float(os.environ.get(HEARTBEAT_ENV) or 0)
    if period > 0 and nodes:
        from rclpy.clock import Clock, ClockType

        nodes[0].create_timer(period, lambda: say(heartbeat(nodes)),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))


def executor_for(node_classes, context):
    """The executor of a process: a wait set when every node class asks for one (``WAIT_SET``:
    the recorder hosted alone), else the EventsExecutor."""
    return make_executor(context, events=not all(getattr(c, "WAIT_SET", False) for c in node_classes))


def host(node_classes, args=None, link_timeout_s: float = LINK_TIMEOUT_S) -> NoReturn:
    """Run instances of ``node_classes`` in this process until they are done, then exit."""
    context = rclpy.Context()
    rclpy.init(args=args if args is not None else sys.argv, context=context)
    # SIGTERM only raises a flag that the loops below check: shutting the context down from the
    # handler, which may run inside the executor's spin, blocked for seconds, and a handler must
    # take no lock (threading.Event.set does: it deadlocked when the signal came while the main
    # thread held the Event's lock).
    stopped = [False]
    signal.signal(signal.SIGTERM, lambda *_: stopped.__setitem__(0, True))
    _stop_with_parent()
    nodes = []
    code = 0
    try:
        executor = executor_for(node_classes, context)
        nodes = [cls(context=context) for cls in node_classes]
        for node in nodes:
            executor.add_node(node)
        start_heartbeat(nodes)
        for node in nodes:
            pubs, subs = node.link_endpoints()
            wait_for_links(node, executor, pubs, subs, timeout_s=link_timeout_s,
                           should_stop=lambda: stopped[0])
        for node in nodes:  # what came during the wait is handled only now (LoopNode)
            if hasattr(node, "mark_linked"):
                node.mark_linked()
        for node in nodes:
            if hasattr(node, "start"):
                node.start()
        finished = Future()

        def check() -> None:
            if not finished.done() and (any(n.error for n in nodes) or all(n.done for n in nodes)):
                finished.set_result(True)

        for node in nodes:
            node.listener = check
        check()
        while not stopped[0] and context.ok() and not finished.done():
            executor.spin_until_future_complete(finished, timeout_sec=0.2)  # spins in C++
        failed = [n for n in nodes if n.error]
        if failed:
            raise StepTimeout("; ".join(n.error for n in failed))
        if all(n.done for n in nodes):
            for node in nodes:  # deliver everything before exiting; pointless when stopped
                node.flush()
        else:
            code = 130
    except StepTimeout as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = 3
    except (KeyboardInterrupt, ExternalShutdownException, InterruptedError):
        code = 130
    except Exception as exc:  # a node that fails says which and why, then the process exits 1
        name = nodes[-1].get_name() if nodes else ",".join(c.__name__ for c in node_classes)
        print(f"error: node {name}: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        code = 1
    finally:
        for node in nodes:
            try:
                if hasattr(node, "close"):
                    node.close()
            except Exception as exc:
                print(f"error: node {node.get_name()}: closing: {type(exc).__name__}: {exc}",
                      file=sys.stderr, flush=True)
                code = 1
    if code == 0:
        time.sleep(ACK_LINGER_S)  # let this process's readers acknowledge the last messages
    _leave(code)


#: Set by the launcher to its own PID, so a node can tell that its launcher already died.
LAUNCHER_PID_ENV = "CUPBALL_LAUNCHER_PID"


def _stop_with_parent() -> None:
    """Ask Linux for SIGTERM when the launching process dies, so no node outlives its run.

    The request covers only the future; a launcher that died before it (while this process
    was still importing) is found by comparing the parent with the PID the launcher passed in
    ``CUPBALL_LAUNCHER_PID`` (reading ``getppid()`` twice cannot tell: both reads give 1)."""
    if sys.platform.startswith("linux"):
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        expected = os.environ.get(LAUNCHER_PID_ENV)
        if expected and os.getppid() != int(expected):
            print(f"error: the launcher (pid {expected}) is gone; not starting", file=sys.stderr, flush=True)
            _leave(130)


def _leave(code: int) -> NoReturn:
    """End the process without tearing ROS down.

    Destroying the last node destroys the Fast DDS participant, and that livelocks (100 % CPU,
    never returns) when a discovery callback about a remote endpoint that is going away races
    with it, as it does when all nodes of a finished run exit together: with the Jazzy wheels'
    Fast DDS 2.14 the main thread spins in ``DomainParticipant::set_listener`` holding the mutex
    the discovery thread waits for (README, "Known upstream issues"). By now everything that
    matters is done: subscribers have acknowledged this node's messages and files are closed.
    The kernel reclaims the rest; the launcher removes the shared-memory segments the
    participant leaves in /dev/shm.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # the launcher is gone (broken pipe): nothing to tell
            pass
    os._exit(code)


def main_for(node_class, args=None) -> NoReturn:
    """``main()`` of a one-node process (the packages' console scripts); ``--help`` describes
    the node and its use instead of starting it."""
    argv = sys.argv if args is None else args
    if {"-h", "--help"} & set(remove_ros_args(argv)[1:]):
        module = sys.modules[node_class.__module__]
        print(f"usage: {Path(argv[0]).name} --ros-args --params-file FILE [-p NAME:=VALUE ...]\n\n"
              f"{(module.__doc__ or node_class.__name__).strip()}\n\n"
              "Parameters: the configuration (cupball_core/cupball.yaml) and run.* (README, 'The graph').")
        sys.exit(0)
    host([node_class], argv)


def main(argv: list[str] | None = None) -> NoReturn:
    argv = sys.argv if argv is None else [sys.argv[0], *argv]
    paths = remove_ros_args(argv)[1:]
    if not paths or paths[0] in ("-h", "--help"):
        print("usage: cupball_host module:Class [module:Class ...] --ros-args --params-file FILE\n\n" + __doc__)
        sys.exit(0 if paths else 2)
    try:
        classes = [load_class(p) for p in paths]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    host(classes, argv)


if __name__ == "__main__":
    main()
