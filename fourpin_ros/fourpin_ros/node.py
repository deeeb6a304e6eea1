"""
The one ``main`` of a fourpin node, its parameters, and the one way its services answer.

``run_node``: init, spin, clean shutdown (as in ros2/demos); ``declare_parameters``: the
node's ROS parameters with their defaults from ``share/<package>/config/<node>.yaml`` (a
``ros__parameters`` file, installed by colcon, so an installed workspace runs from anywhere;
``float_range`` describes a bounded one);
``serve`` (``serve_async`` for a coroutine): success and a message, never an exception;
``in_thread``: a coroutine callback's slow work on a worker thread, so that a
single-threaded executor serves the node's other callbacks meanwhile.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Awaitable, Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import rclpy
import yaml
from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.task import Future

T = TypeVar('T')


def run_node(make: Callable[[], Node], name: str, args: list[str] | None = None,
             executor: Callable[[], Executor] | None = None) -> None:
    """
    Build the node with ``make()`` and spin it.

    ``executor`` (an executor class or factory, called after ``rclpy.init``) spins it;
    default: single-threaded.

    Ctrl-C and an external shutdown end it cleanly; a bad parameter at start-up
    (ValueError, ParameterException) prints ``name: reason`` and exits with code 2. The
    node is always destroyed and the context shut down.
    """
    rclpy.init(args=args)
    node, spinner = None, None
    try:
        node = make()
        if executor is None:
            rclpy.spin(node)
        else:
            spinner = executor()
            spinner.add_node(node)
            spinner.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as e:
        print(f'{name}: {e}', file=sys.stderr)
        raise SystemExit(2) from e
    except Exception:
        if rclpy.ok():
            raise
        # else: a callback raced the Ctrl-C shutdown of the context; that is a clean exit
    finally:
        if spinner is not None:
            spinner.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def defaults_path(package: str, node_name: str) -> Path:
    """Return the installed parameter file ``share/<package>/config/<node_name>.yaml``."""
    return Path(get_package_share_directory(package)) / 'config' / f'{node_name}.yaml'


def declare_parameters(node: Node, package: str, executable: str,
                       descriptors: dict[str, ParameterDescriptor]) -> None:
    """
    Declare the node's parameters, each with its descriptor and its default from the file.

    ``executable`` names the file (a renamed node keeps its defaults). The defaults are
    the ``/**: ros__parameters`` of :func:`defaults_path` (the format of ``--params-file``,
    which still overrides them, as ``-p`` does). ValueError when the file and
    ``descriptors`` do not name the same parameters.
    """
    path = defaults_path(package, executable)
    try:
        values = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    except (OSError, KeyError, TypeError) as e:
        raise ValueError(f'{path}: no /**: ros__parameters defaults ({e})') from e
    if set(values) != set(descriptors):
        raise ValueError(f'{path}: parameters {sorted(values)} are not the node\'s '
                         f'{sorted(descriptors)}')
    for name, descriptor in descriptors.items():
        node.declare_parameter(name, values[name], descriptor)


def float_range(lo: float, hi: float, text: str,
                read_only: bool = False) -> ParameterDescriptor:
    """Describe a float parameter in [``lo``, ``hi``] (rclpy refuses a value outside)."""
    return ParameterDescriptor(description=text, read_only=read_only, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


def serve(node: Node, name: str, work: Callable[[], str], res: Any) -> Any:
    """
    Answer a service request with ``work()``: success true and its message.

    A ValueError (a bad request) answers success false with the reason; any other error
    answers success false too (logged with its traceback): the node keeps serving.
    """
    with _answer(node, name, res):
        res.message = work()
        res.success = True
    return res


async def serve_async(node: Node, name: str, work: Callable[[], Awaitable[str]],
                      res: Any) -> Any:
    """
    Answer as :func:`serve` with the coroutine ``work()`` (an async service callback).

    The executor runs other callbacks while ``work`` awaits.
    """
    with _answer(node, name, res):
        res.message = await work()
        res.success = True
    return res


@contextmanager
def _answer(node: Node, name: str, res: Any) -> Iterator[None]:
    """Turn an exception in the block into success false and a message on ``res``."""
    try:
        yield
    except ValueError as e:
        res.success, res.message = False, str(e)
        node.get_logger().warn(f'{name}: {e}')
    except Exception as e:  # noqa: BLE001 - a bad request must not kill the node
        res.success, res.message = False, f'internal error: {type(e).__name__}: {e}'
        node.get_logger().error(f'{name}: {traceback.format_exc()}')


async def in_thread(node: Node, worker: ThreadPoolExecutor, fn: Callable[[], T]) -> T:
    """
    Run ``fn()`` on ``worker`` and return its result (or raise its exception).

    Await it in a coroutine callback: the node's executor serves its other callbacks
    meanwhile (``fn`` must not touch what they touch: pybullet, the node's entities), and
    is woken when ``fn`` ends. rclpy's multi-threaded executor is the other way, but idle it
    costs about four times the CPU of a single-threaded one.
    """
    done = Future()

    def run() -> None:
        try:
            done.set_result(fn())
        except BaseException as e:  # noqa: BLE001 - raised again where it is awaited
            done.set_exception(e)
        if node.executor is not None:
            node.executor.wake()    # the waiting coroutine goes on at the next wake-up
    worker.submit(run)
    return await done
