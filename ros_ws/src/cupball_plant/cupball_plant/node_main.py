"""Host cupball nodes in this process: init, wait for links, spin until every duty is done.

Used by each node's ``main()`` (one node per process) and by ``cupball_bringup.host`` (any
set of nodes in one process). Exit status: 0 done, 1 a node failed, 3 a step timed out,
130 interrupted.
"""
from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.task import Future

from .ros_io import make_executor, wait_for_links


class StepTimeout(RuntimeError):
    """A lockstep step did not complete in time (raised by the clock driver)."""


def host(node_classes, args=None, link_timeout_s: float = 20.0) -> int:
    context = rclpy.Context()
    rclpy.init(args=args if args is not None else sys.argv, context=context)
    signal.signal(signal.SIGTERM, lambda *_: context.try_shutdown())
    nodes = []
    code = 0
    executor = None
    try:
        executor = make_executor(context)
        nodes = [cls(context=context) for cls in node_classes]
        for node in nodes:
            executor.add_node(node)
        for node in nodes:
            pubs, subs = node.link_endpoints()
            wait_for_links(node, executor, pubs, subs, timeout_s=link_timeout_s)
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
        while context.ok() and not finished.done():  # the executor spins in C++ until then
            executor.spin_until_future_complete(finished, timeout_sec=0.5)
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
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except Exception as exc:  # a node that fails says which and why, then the process exits 1
        name = nodes[-1].get_name() if nodes else ",".join(c.__name__ for c in node_classes)
        print(f"error: node {name}: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        code = 1
    finally:
        for node in nodes:
            if hasattr(node, "close"):
                node.close()
        # Tear down in order: detach the nodes and stop the executor before destroying the
        # nodes (destroying nodes under a live EventsExecutor hung a process at exit).
        if executor is not None:
            for node in nodes:
                executor.remove_node(node)
            executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    return code


def main_for(node_class, args=None) -> int:
    return host([node_class], args)
