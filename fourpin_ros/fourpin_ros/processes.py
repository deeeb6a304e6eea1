"""
Start and stop fourpin node processes (for grasp_cell and the end-to-end tests).

Each node runs the executable that ``ros2 run <pkg> <exe>`` would run, in its own process
group so that a Ctrl-C in the terminal reaches only the parent, which then stops the
children in order: SIGINT (the nodes' clean shutdown), then SIGTERM, then SIGKILL.
:class:`ClientGraph` is the client side beside them (service calls, action goals, waits),
on the one spin loop :func:`spin_until`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import rclpy
from ament_index_python.packages import get_package_prefix
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor


class NodeDied(RuntimeError):
    """A node process exited while it was expected to run."""


def spin_until(executor, done, timeout: float, check=None) -> bool:
    """
    Spin ``executor`` until ``done()`` is true or ``timeout`` s passed; return whether it is.

    The one spin loop of the fourpin nodes' clients and tests (``ros2lite.graph``'s
    ``spin_until_done`` mirrors it for ros2lite, which depends on no fourpin package). One
    ``spin_once`` at a time (at most 0.05 s each): rclpy 7.1's ``spin_until_future_complete``
    gets slower with every call made from one client. ``check()`` runs between spins (e.g.
    to raise when a node process died, or to publish again).
    """
    end = time.monotonic() + timeout
    while not done():
        left = end - time.monotonic()
        if left <= 0:
            return False
        if check is not None:
            check()
        executor.spin_once(timeout_sec=min(left, 0.05))
    return True


def spin_until_done(executor, future, timeout: float, check=None) -> bool:
    """Spin ``executor`` until ``future`` is done (:func:`spin_until`); return whether it is."""
    return spin_until(executor, future.done, timeout, check)


def executable(pkg: str, exe: str) -> Path:
    """Return the path of ``exe`` of package ``pkg`` (as ``ros2 run`` finds it)."""
    path = Path(get_package_prefix(pkg)) / 'lib' / pkg / exe
    if not path.is_file():
        raise FileNotFoundError(f'executable {exe} of {pkg} not found at {path} '
                                '(run colcon build)')
    return path


@dataclass
class Child:
    """One node process and the file its output goes to."""

    name: str
    proc: subprocess.Popen
    log: Path

    def tail(self, lines: int = 20) -> str:
        """Return the last lines of the process's output."""
        try:
            return '\n'.join(self.log.read_text(errors='replace').splitlines()[-lines:])
        except OSError:
            return ''


class Processes:
    """A set of node processes started together and stopped together."""

    def __init__(self, log_dir: Path, env: dict[str, str] | None = None) -> None:
        """Write each node's output to ``log_dir/<exe>.log``; run with ``env`` (default: ours)."""
        self.log_dir = Path(log_dir)
        self.env = env
        self.children: list[Child] = []

    def start(self, pkg: str, exe: str, ros_args: list[str] | None = None,
              name: str | None = None) -> Child:
        """
        Start ``exe`` of ``pkg`` with optional ``--ros-args`` (e.g. ``['-p', 'a:=1']``).

        ``name`` (default ``exe``) names it here and its log file.
        """
        self.log_dir.mkdir(parents=True, exist_ok=True)
        cmd = [str(executable(pkg, exe))]
        if ros_args:
            cmd += ['--ros-args', *ros_args]
        name = name or exe
        log = self.log_dir / f'{name}.log'
        with log.open('w') as out:
            proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, env=self.env,
                                    start_new_session=True)
        child = Child(name, proc, log)
        self.children.append(child)
        return child

    def kill(self, name: str) -> None:
        """
        Kill node ``name`` at once (SIGKILL, as a crash) and forget it.

        :meth:`check` then does not report it, and it can be started again.
        """
        for c in [c for c in self.children if c.name == name]:
            try:
                os.killpg(c.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            c.proc.wait(5.0)
            self.children.remove(c)

    def check(self) -> None:
        """Raise NodeDied naming the first node process that has exited, with its output."""
        for c in self.children:
            rc = c.proc.poll()
            if rc is not None:
                raise NodeDied(f'{c.name} exited with code {rc}; last output '
                               f'({c.log}):\n{c.tail()}')

    def stop(self, timeout: float = 5.0) -> dict[str, int | None]:
        """Stop every node (SIGINT, SIGTERM, SIGKILL in turn); return their exit codes."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0),
                          (signal.SIGKILL, 2.0)):
            alive = [c for c in self.children if c.proc.poll() is None]
            if not alive:
                break
            for c in alive:
                try:
                    os.killpg(c.proc.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for c in alive:
                try:
                    c.proc.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        return {c.name: c.proc.poll() for c in self.children}


class ClientGraph:
    """A client node and its executor beside the node processes under test or control."""

    def __init__(self, procs: Processes, node, executor, timeout: float = 60.0) -> None:
        """Bundle the process set, the client node, its executor and the default call timeout."""
        self.procs, self.node, self.executor = procs, node, executor
        self.timeout = timeout
        self._clients: dict[str, object] = {}   # service clients by name
        self._actions: dict[str, ActionClient] = {}   # action clients (a service may share a name)

    @classmethod
    def create(cls, procs: Processes, name: str, context: Context | None = None):
        """Return ``cls(procs, node, executor)``: a new node ``name`` on its own executor."""
        node = rclpy.create_node(name, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        return cls(procs, node, executor)

    def close(self) -> None:
        """Shut the executor down and destroy the node (the processes run on)."""
        self.executor.shutdown()
        self.node.destroy_node()

    @classmethod
    @contextmanager
    def private(cls, log_dir: Path, domain: int, name: str):
        """
        Yield ``cls(procs, node, executor)`` on DDS domain ``domain``, loopback only.

        The client node ``name`` runs in its own rclpy context; node processes started
        through ``graph.procs`` get the same domain. On exit, whatever happened, the
        processes are stopped and the context is shut down.
        """
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        procs = Processes(log_dir, env)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=domain)
        graph = cls.create(procs, name, ctx)
        try:
            yield graph
        finally:
            procs.stop()
            graph.close()
            rclpy.try_shutdown(context=ctx)

    def client(self, srv_type, name: str):
        """Return this graph's client of service ``name`` (created on first use)."""
        cli = self._clients.get(name)
        if cli is None:
            cli = self._clients[name] = self.node.create_client(srv_type, name)
        return cli

    def action_client(self, action_type, name: str):
        """Return this graph's client of action ``name`` (created on first use)."""
        cli = self._actions.get(name)
        if cli is None:
            cli = self._actions[name] = ActionClient(self.node, action_type, name)
        return cli

    def wait_ready(self, services=(), actions=(), timeout: float | None = None) -> None:
        """
        Spin until every service and action is available.

        ``services`` and ``actions``: (type, name) pairs. Raises NodeDied when a node process
        exited, TimeoutError naming the missing ones after ``timeout`` s (default: the graph's).
        """
        timeout = self.timeout if timeout is None else timeout
        services = [(self.client(t, n), n) for t, n in services]
        actions = [(self.action_client(t, n), f'{n} (action)') for t, n in actions]

        def missing() -> list[str]:
            return ([n for c, n in services if not c.service_is_ready()]
                    + [n for c, n in actions if not c.server_is_ready()])
        if not spin_until(self.executor, lambda: not missing(), timeout, self.procs.check):
            raise TimeoutError(f"not available after {timeout:g} s: {', '.join(missing())}")

    def call(self, srv_type, name: str, request, timeout: float | None = None):
        """
        Call service ``name`` and return its response.

        Raises NodeDied when a node process exited, TimeoutError when the service is not
        available or does not answer within ``timeout`` s (default: the graph's).
        """
        timeout = self.timeout if timeout is None else timeout
        cli = self.client(srv_type, name)
        if not self.spin_until(cli.service_is_ready, timeout):   # NodeDied at once
            self.procs.check()
            raise TimeoutError(f'{name} not available')
        future = cli.call_async(request)
        done = spin_until_done(self.executor, future, timeout, self.procs.check)
        self.procs.check()
        if not done:
            cli.remove_pending_request(future)
            raise TimeoutError(f'{name} did not answer within {timeout:g} s')
        return future.result()

    def send_goal(self, action_type, name: str, goal, timeout: float | None = None,
                  feedback=None, cancel_after: float | None = None):
        """
        Send ``goal`` to action ``name`` and return ``(status, result)``.

        ``status`` is the ``action_msgs`` GoalStatus code, ``result`` the result message;
        ``(None, None)`` when the goal was rejected.

        ``feedback(msg)`` gets every feedback message; with ``cancel_after`` s the goal is
        canceled that long after it was accepted. TimeoutError after ``timeout`` s.
        """
        timeout = self.timeout if timeout is None else timeout
        client = self.action_client(action_type, name)
        if not self.spin_until(client.server_is_ready, timeout):
            self.procs.check()
            raise TimeoutError(f'action {name} not available')
        sent = client.send_goal_async(
            goal, feedback_callback=None if feedback is None else
            (lambda msg: feedback(msg.feedback)))
        if not spin_until_done(self.executor, sent, timeout, self.procs.check):
            raise TimeoutError(f'action {name} did not answer the goal within {timeout:g} s')
        handle = sent.result()
        if not handle.accepted:
            return None, None
        if cancel_after is not None:
            self.spin_until(lambda: False, cancel_after)
            handle.cancel_goal_async()
        done = handle.get_result_async()
        if not spin_until_done(self.executor, done, timeout, self.procs.check):
            raise TimeoutError(f'action {name} gave no result within {timeout:g} s')
        res = done.result()
        return res.status, res.result

    def spin_until(self, done, timeout: float) -> bool:
        """Spin until ``done()`` is true; return whether it became true within ``timeout`` s."""
        return spin_until(self.executor, done, timeout, self.procs.check)
