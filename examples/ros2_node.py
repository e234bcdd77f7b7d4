"""A ROS 2 (rclpy) node that wraps a tmpc controller.

    tmpc specs/kitchen.tmp -o controller.py
    python3 examples/ros2_node.py --ros-args -p controller:=controller.py

Topics (JSON in std_msgs/String, so the node needs no custom message package):
- subscribes `tmpc/observation`: the agents' part of the game state, e.g.
  `{"chef[0]": [3, 4], "chef[1]": [7, 1]}` (cells as 2-lists, agent variables as values);
- publishes `tmpc/action`: `{"name": "move", "args": {"to": "p12"}, "path": [[x, y, th], ...]}`
  for the motion stack to execute, `{"name": null, "done": true}` once the goal holds;
- publishes `tmpc/status`: "ok", "goal", or "outside: ..." when the observation puts the
  game outside the region the policy is proven to win from; the node then stops issuing
  actions (the robot should hold still) until it is reset with the `tmpc/reset` topic
  (std_msgs/Empty), which restarts the controller from the spec's start state.

Not run in CI (rclpy is not on PyPI): tests only check that this file parses; run it in a
ROS 2 workspace (Humble or later) with the generated module on the path given.
"""

from __future__ import annotations

import importlib.util
import json
import sys
import types
from typing import Any

import rclpy
from rclpy.node import Node
from std_msgs.msg import Empty, String


def load_controller(path: str) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location("controller", path)
    if spec is None or spec.loader is None:
        raise RuntimeError(f"{path}: not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules["controller"] = module
    spec.loader.exec_module(module)
    return module


def decode_observation(text: str, grids: dict[str, tuple[int, int]]) -> dict[str, Any]:
    """JSON -> an observation: cells become (col, row) tuples."""
    raw = json.loads(text)
    return {k: tuple(v) if k in grids else v for k, v in raw.items()}


class TmpcControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("tmpc_controller")
        path = self.declare_parameter("controller", "controller.py").value
        self.module = load_controller(str(path))
        self.controller = self.module.Controller()
        self.halted = False
        self.actions = self.create_publisher(String, "tmpc/action", 10)
        self.status = self.create_publisher(String, "tmpc/status", 10)
        self.create_subscription(String, "tmpc/observation", self.on_observation, 10)
        self.create_subscription(Empty, "tmpc/reset", self.on_reset, 10)
        self.get_logger().info(f"controller for {self.module.SPEC_NAME} ({self.module.GENERATOR})")

    def publish_status(self, text: str) -> None:
        self.status.publish(String(data=text))

    def on_reset(self, _: Empty) -> None:
        self.controller = self.module.Controller()
        self.halted = False
        self.publish_status("ok")

    def on_observation(self, msg: String) -> None:
        if self.halted:
            return
        try:
            observation = decode_observation(msg.data, self.module.AGENT_GRIDS)
            action = self.controller.step(observation)
        except self.module.OutsideWinningRegion as e:
            self.halted = True  # never guess: hold still and ask for help
            self.get_logger().error(f"outside the winning region: {e.state}")
            self.publish_status(f"outside: {json.dumps(e.state, default=list)}")
            return
        except (ValueError, json.JSONDecodeError) as e:  # InvalidState is a ValueError
            self.get_logger().warning(f"ignored a malformed observation: {e}")
            return
        if action is None:
            self.actions.publish(String(data=json.dumps({"name": None, "done": True})))
            self.publish_status("goal")
            return
        payload = {"name": action.name, "args": dict(action.args),
                   "path": [list(c) for c in action.path]}
        self.actions.publish(String(data=json.dumps(payload)))
        self.publish_status("ok")


def main() -> None:
    rclpy.init()
    node = TmpcControllerNode()
    try:
        rclpy.spin(node)
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
