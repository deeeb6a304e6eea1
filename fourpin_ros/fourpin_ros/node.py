"""
The one ``main`` of a fourpin node, and the one way its services answer.

``run_node``: init, spin, clean shutdown (as in ros2/demos); ``serve``: success and a
message, never an exception.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node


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


def serve(node: Node, name: str, work: Callable[[], str], res: Any) -> Any:
    """
    Answer a service request with ``work()``: success true and its message.

    A ValueError (a bad request) answers success false with the reason; any other error
    answers success false too (logged with its traceback): the node keeps serving.
    """
    try:
        res.message = work()
        res.success = True
    except ValueError as e:
        res.success, res.message = False, str(e)
        node.get_logger().warn(f'{name}: {e}')
    except Exception as e:  # noqa: BLE001 - a bad request must not kill the node
        res.success, res.message = False, f'internal error: {type(e).__name__}: {e}'
        node.get_logger().error(f'{name}: {traceback.format_exc()}')
    return res
