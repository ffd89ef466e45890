"""A procedure that moves the robot through teleop's joint goals, run by a Trigger service.

Seed 002's registration and the drives' friction identification are both such procedures:
on ``~/<service>`` they subscribe to what they measure, stream joint goals to teleop's
``~/joint_goal`` from a timer (teleop stays the one source of set points, with its velocity
limits), finish with a result, save it and ask its consumer to reload it. This base holds
what they share; a subclass gives :meth:`_begin`, :meth:`_subscribe`, :meth:`_tick` and
:meth:`_conclude`.

The service is a coroutine awaiting the procedure, so the node runs in the
SingleThreadedExecutor (``EXECUTOR``: the EventsExecutor runs no coroutines); what the
procedure needs runs in a callback group of its own, since the service's group is busy.
"""
from __future__ import annotations

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger


async def call_trigger(node: Node, client, timeout_s: float, group):
    """Call a Trigger service from a coroutine; None if it is absent or silent for ``timeout_s``.

    The timeout timer runs in ``group``: the caller's own group is busy awaiting.
    """
    if not client.service_is_ready():
        return None
    future = client.call_async(Trigger.Request())
    waiter = Future()
    future.add_done_callback(lambda _f: waiter.done() or waiter.set_result(True))
    timer = node.create_timer(timeout_s, lambda: waiter.done() or waiter.set_result(False),
                              callback_group=group)
    try:
        await waiter
    finally:
        node.destroy_timer(timer)
    return future.result() if future.done() else None


class JointGoalProcedure(Node):
    """Base of the nodes that run a joint-goal procedure on a Trigger service."""

    EXECUTOR = 'single'

    def _setup_procedure(self, service: str, joint_names, joint_goal_topic: str,
                         reload_service: str, goal_rate_hz: float) -> None:
        self.joint_names = list(joint_names)
        self.goal_pub = self.create_publisher(JointState, joint_goal_topic, 10)
        self.procedure_group = MutuallyExclusiveCallbackGroup()
        self.reload_service = reload_service
        self.reload_client = (self.create_client(Trigger, reload_service,
                                                 callback_group=self.procedure_group)
                              if reload_service else None)
        self.create_service(Trigger, f'~/{service}', self._on_service)
        self.goal_period_s = 1.0 / goal_rate_hz
        self.running = False
        self._state = 'idle'
        self._done: Future | None = None
        self._failure = ''

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish_goal(self, goal) -> None:
        msg = JointState(name=self.joint_names)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.position = [float(v) for v in goal]
        self.goal_pub.publish(msg)

    @staticmethod
    def _within(measured, goal, tolerance) -> bool:
        return bool(np.all(np.abs(np.asarray(measured) - goal) <= np.asarray(tolerance)))

    def _finish(self, failure: str = '') -> None:
        """End the procedure (``failure``: why it could not complete; '' : it did)."""
        self._failure = failure
        self._state = 'done'
        if self._done is not None and not self._done.done():
            self._done.set_result(True)

    # -- what a subclass gives -------------------------------------------------------------
    def _begin(self) -> None:
        """Reset the run's state and set ``_state`` to its first step."""
        raise NotImplementedError

    def _subscribe(self, group) -> list:
        """Create the subscriptions the procedure measures with (in ``group``)."""
        raise NotImplementedError

    def _tick(self) -> None:
        """One step of the procedure (on the goal timer)."""
        raise NotImplementedError

    async def _conclude(self) -> tuple[bool, str]:
        """Evaluate the run (``_failure`` says if it failed); save; return (success, message)."""
        raise NotImplementedError

    # -- the service -----------------------------------------------------------------------
    async def _on_service(self, _request, response):
        if self.running:
            response.success, response.message = False, 'already running'
            return response
        self.running = True
        self._failure = ''
        self._begin()
        self._done = Future()
        subs = self._subscribe(self.procedure_group)
        timer = self.create_timer(self.goal_period_s, self._tick,
                                  callback_group=self.procedure_group)
        try:
            await self._done
        finally:
            self.destroy_timer(timer)
            for sub in subs:
                self.destroy_subscription(sub)
            self._state = 'idle'
        try:
            response.success, response.message = await self._conclude()
        finally:
            self.running = False
        self.get_logger().info(f'{self.get_name()}: {response.message}')
        return response

    async def _reload(self, what: str) -> str:
        """Ask the consumer to reload the saved result; return a note for the message."""
        if self.reload_client is None:
            return ''
        answer = await call_trigger(self, self.reload_client, 5.0, self.procedure_group)
        if answer is None:
            return f'; {self.reload_service} did not answer ({what} at start)'
        return f'; {self.reload_service}: {answer.message}'
