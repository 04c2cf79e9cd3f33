"""Start the package's nodes as separate processes, as ``ros2 run`` would, and talk to them.

Every test run gets its own ROS_DOMAIN_ID and discovery stays on localhost. Each node runs in
its own process group and is stopped through it: SIGINT, then SIGKILL after a grace period.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

PREFIX = Path(sys.prefix)
PACKAGE = "friction_servo_ros"
CONFIG = Path(__file__).resolve().parents[1] / "config"
DOMAIN_ID = str(10 + (os.getpid() + int(time.time())) % 90)
ENV = {**os.environ, "ROS_DOMAIN_ID": DOMAIN_ID, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
       "AMENT_PREFIX_PATH": str(PREFIX), "PYTHONUNBUFFERED": "1"}
os.environ.update({k: ENV[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
GRACE = 10.0


def executable(name: str) -> Path:
    """The file ``ros2 run friction_servo_ros <name>`` executes."""
    from ament_index_python.packages import get_package_prefix
    os.environ["AMENT_PREFIX_PATH"] = str(PREFIX)
    return Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / name


class NodeProcess:
    def __init__(self, name: str, *ros_args: str, log_dir: Path, file_size_limit: int = 0,
                 args=()):
        """``args`` come before ``--ros-args``. ``file_size_limit`` > 0: no file the process
        writes may grow beyond it (bytes), which to the process is a full disk (writes fail
        with EFBIG; Python ignores SIGXFSZ)."""
        self.name = name
        self.log = log_dir / f"{name}-{time.monotonic_ns()}.log"
        self._file = open(self.log, "w")

        def limit():
            import resource
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit, file_size_limit))
        self.process = subprocess.Popen([str(executable(name)), *args, "--ros-args", *ros_args],
                                        stdout=self._file, stderr=subprocess.STDOUT, env=ENV,
                                        start_new_session=True,
                                        preexec_fn=limit if file_size_limit else None)

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def stop(self) -> int | None:
        """SIGINT to the process group, SIGKILL after the grace period; the exit status."""
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGINT)
                self.process.wait(timeout=GRACE)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
            except ProcessLookupError:
                pass
        self._file.close()
        return self.process.returncode

    def output(self) -> str:
        if not self._file.closed:
            self._file.flush()
        return self.log.read_text()


class Observer:
    """A test-side rclpy node: records topics, calls parameter services, publishes bad input."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node(f"observer_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.messages: dict[str, list] = {}     # raw CDR, as taken
        self.parsed: dict[str, list] = {}       # the messages, as far as received() got
        self.types: dict[str, type] = {}
        self.subscriptions: dict[str, object] = {}
        self._spinning = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self._spinning:
            self.executor.spin_once(timeout_sec=0.05)

    def record(self, msg_type, topic: str):
        """Keep every message on ``topic``. The spinning thread only stores the raw CDR, so it
        keeps up with a fast loop (a publisher drops what a reader is too far behind for);
        ``received`` deserialises."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE)
        self.messages[topic], self.parsed[topic], self.types[topic] = [], [], msg_type

        def keep(data):
            with self.lock:
                self.messages[topic].append(data)
        self.subscriptions[topic] = self.node.create_subscription(msg_type, topic, keep, qos,
                                                                  raw=True)

    def wait_matched(self, topic: str, timeout: float = 30.0) -> None:
        """Until the recording of ``topic`` is matched with a publisher (discovery is done)."""
        self.wait_for(lambda: self.subscriptions[topic].get_publisher_count() > 0, timeout,
                      f"a publisher on {topic}")

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.messages[topic])

    def received(self, topic: str) -> list:
        from rclpy.serialization import deserialize_message
        parsed = self.parsed[topic]
        with self.lock:
            new = self.messages[topic][len(parsed):]
        parsed.extend(deserialize_message(data, self.types[topic]) for data in new)
        return list(parsed)

    def forget(self, topic: str) -> None:
        with self.lock:
            self.messages[topic].clear()
            self.parsed[topic].clear()

    def wait_for(self, condition, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            result = condition()
            if result:
                return result
            time.sleep(0.02)
        raise TimeoutError(f"waited {timeout} s for {what}")

    def call(self, srv_type, service: str, request, timeout: float = 10.0):
        client = self.node.create_client(srv_type, service)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {service} not available")
        future = client.call_async(request)
        self.wait_for(future.done, timeout, f"an answer from {service}")
        self.node.destroy_client(client)
        return future.result()

    def set_parameters(self, node: str, **values):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in values.items()])
        return self.call(SetParameters, f"/{node}/set_parameters", request).results

    def describe_parameters(self, node: str, *names: str):
        from rcl_interfaces.srv import DescribeParameters
        return self.call(DescribeParameters, f"/{node}/describe_parameters",
                         DescribeParameters.Request(names=list(names))).descriptors

    def diagnostics(self, node_name: str) -> dict:
        """The latest /diagnostics key-values of a node (requires record of /diagnostics)."""
        for msg in reversed(self.received("/diagnostics")):
            for status in msg.status:
                if status.name == node_name:
                    return {kv.key: kv.value for kv in status.values}
        return {}

    def close(self):
        self._spinning = False
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def figures(text: str, node: str) -> dict:
    """The key=value figures a node prints when it shuts down."""
    line = next(line for line in text.splitlines()[::-1] if line.startswith(f"{node}: "))
    return dict(item.split("=") for item in line[len(node) + 2:].split(", "))


def loop_args(params_file: Path | None = None, *extra: str) -> list[str]:
    return (["--params-file", str(params_file)] if params_file else []) + list(extra)


class Loop:
    """The three nodes of one closed-loop run; the plant ends the run after ``duration`` s."""

    def __init__(self, log_dir: Path, params_file=None, duration: float = 1.0, plant=(),
                 controller=(), trajectory=(), ready=None):
        """``ready()`` runs after the controller and trajectory start, before the plant does."""
        common = loop_args(params_file)
        self.controller = NodeProcess("controller_node", *common, *controller, log_dir=log_dir)
        self.trajectory = NodeProcess("trajectory_node", *common, *trajectory, log_dir=log_dir)
        if ready:
            ready()
        self.plant = NodeProcess("plant_node", *common, "-p", f"duration:={duration}", *plant,
                                 log_dir=log_dir)

    def wait(self, timeout: float) -> int:
        return self.plant.wait(timeout)

    def stop(self):
        return [p.stop() for p in (self.plant, self.controller, self.trajectory)]
