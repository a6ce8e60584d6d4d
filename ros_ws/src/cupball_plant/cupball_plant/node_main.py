"""Host cupball nodes in this process: init, wait for links, spin until every duty is done.

Used by each node's ``main()`` (one node per process) and by ``cupball_bringup.host`` (any
set of nodes in one process); it ends the process. Exit status: 0 done, 1 a node failed,
3 a step timed out, 130 interrupted or stopped (SIGTERM, or the parent process died).
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from typing import NoReturn

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.task import Future

from .ros_io import make_executor, wait_for_links


# A finished process keeps its readers alive this long, a few writer heartbeats (50 ms,
# cupball_bringup/fastdds_profile.xml), so they acknowledge the last messages they received;
# otherwise a peer waiting for those acknowledgements (``LoopNode.flush``) waits for nothing.
ACK_LINGER_S = 0.2
# How long a node waits for its peers at start-up before it fails, naming the missing topics.
LINK_TIMEOUT_S = 20.0


class StepTimeout(RuntimeError):
    """A lockstep step did not complete in time (raised by the clock driver)."""


def host(node_classes, args=None, link_timeout_s: float = LINK_TIMEOUT_S) -> NoReturn:
    """Run instances of ``node_classes`` in this process until they are done, then exit."""
    context = rclpy.Context()
    rclpy.init(args=args if args is not None else sys.argv, context=context)
    # SIGTERM only raises a flag that the loops below check: shutting the context down from the
    # handler, which may run inside the executor's spin, blocked for seconds.
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    _stop_with_parent()
    nodes = []
    code = 0
    try:
        executor = make_executor(context)
        nodes = [cls(context=context) for cls in node_classes]
        for node in nodes:
            executor.add_node(node)
        for node in nodes:
            pubs, subs = node.link_endpoints()
            wait_for_links(node, executor, pubs, subs, timeout_s=link_timeout_s,
                           should_stop=stop.is_set)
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
        while not stop.is_set() and context.ok() and not finished.done():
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


def _stop_with_parent() -> None:
    """Ask Linux for SIGTERM when the launching process dies, so no node outlives its run."""
    if sys.platform.startswith("linux"):
        PR_SET_PDEATHSIG = 1
        parent = os.getppid()
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # the parent died before the request took effect
            os.kill(os.getpid(), signal.SIGTERM)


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
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main_for(node_class, args=None) -> NoReturn:
    host([node_class], args)
