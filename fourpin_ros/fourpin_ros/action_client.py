"""
An rclpy ActionClient that can be called from one thread while another spins it.

rclpy 7.1's ActionClient sends a goal (result, cancel) request first and registers the
future that its response completes only after: when a MultiThreadedExecutor takes the
response on another thread in between, the client drops it ("Ignoring unexpected goal
response") and the future never completes (seen: a goal of grasp_node's not taken for
60 s under load). :class:`ThreadSafeActionClient` sends and takes under one lock, as
rclpy's service Client does for its requests.
"""

from __future__ import annotations

import threading
from typing import Any

from rclpy.action import ActionClient


class ThreadSafeActionClient(ActionClient):
    """ActionClient whose requests and responses never race (module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """Take ActionClient's arguments."""
        super().__init__(*args, **kwargs)
        self._race = threading.Lock()

    def send_goal_async(self, *args: Any, **kwargs: Any) -> Any:
        """ActionClient.send_goal_async, its future registered before a response is taken."""
        with self._race:
            return super().send_goal_async(*args, **kwargs)

    def _get_result_async(self, *args: Any, **kwargs: Any) -> Any:
        with self._race:
            return super()._get_result_async(*args, **kwargs)

    def _cancel_goal_async(self, *args: Any, **kwargs: Any) -> Any:
        with self._race:
            return super()._cancel_goal_async(*args, **kwargs)

    async def execute(self, taken_data: Any) -> None:
        """Take responses under the lock (feedback callbacks must not call this client)."""
        with self._race:
            await super().execute(taken_data)
