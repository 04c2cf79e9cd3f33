# SPDX-License-Identifier: Apache-2.0
"""Start the package's nodes as separate processes, as ``ros2 run`` would, and talk to them.

The package is found the ROS way, through the ament index on AMENT_PREFIX_PATH, and its
executables are run from ``<prefix>/lib/friction_servo_ros/``, where ``ros2 run`` looks. In a
colcon workspace the install's setup script has put the package's prefix in front of the ROS
install on AMENT_PREFIX_PATH; in the pip ``.venv`` the package is in this Python's prefix,
which is put in front of whatever AMENT_PREFIX_PATH holds. Nothing is replaced.

Every test process gets its own ROS_DOMAIN_ID and discovery stays on localhost. Each node runs
in its own process group and is stopped through it: SIGINT, then SIGKILL after a grace period.
"""
from __future__ import annotations

import atexit
from contextlib import ExitStack, contextmanager
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from ament_index_python.packages import get_package_prefix
from domain_coordinator import domain_id

from shared_memory import remove_zombies

PACKAGE = "friction_servo_ros"
RESEND = 2.0                    # s without an answer before an idempotent request is sent again


def ament_prefix_path(environ=os.environ, python_prefix: str = sys.prefix) -> str:
    """Return AMENT_PREFIX_PATH with ``python_prefix`` in front where the package is there.

    ``python_prefix`` goes in front when the package is installed there and the path does not
    name it yet; the entries the path had are kept, in their order.
    """
    entries = [p for p in environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    marker = (
        Path(python_prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    )
    if marker.is_file() and python_prefix not in entries:
        entries.insert(0, python_prefix)
    return os.pathsep.join(entries)


CONFIG = Path(__file__).resolve().parents[1] / "config"
# Domains come from domain_coordinator, the ROS tool launch_testing uses for this: each is held
# (a port bound) while in use, so the two pytest workers, the composed runs and another test run
# on the machine never share one. Two workers once drew the same domain from the pid and the
# time. Its domains are 1-100: above 101 the DDS ports are among those Linux hands out as
# ephemeral, and composed runs in domains 110-199 heard one another (stale commands from
# another run, runs that were not the core's).
RESERVED = ExitStack()                  # for the life of this process
DOMAIN_ID = str(RESERVED.enter_context(domain_id()))
os.environ.update({"ROS_DOMAIN_ID": DOMAIN_ID, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                   "AMENT_PREFIX_PATH": ament_prefix_path()})
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
PREFIX = Path(get_package_prefix(PACKAGE))
GRACE = 10.0


def executable(name: str) -> Path:
    """Return the file ``ros2 run friction_servo_ros <name>`` executes."""
    path = PREFIX / "lib" / PACKAGE / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable {path}: is the package installed?")
    return path


def command(name: str, *args, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run one of the package's executables to its end, as ``ros2 run`` would."""
    return subprocess.run([str(executable(name)), *map(str, args)], capture_output=True,
                          text=True, env=ENV, timeout=timeout)


class NodeProcess:
    STARTED: list["NodeProcess"] = []   # in this test process, for conftest's check after a test

    def __init__(self, name: str, *ros_args: str, log_dir: Path, file_size_limit: int = 0,
                 args=(), command=None, domain: int | None = None, env: dict | None = None):
        """Start ``name``'s executable with ``ros_args`` in its own process group.

        ``args`` come before ``--ros-args``. ``file_size_limit`` > 0: no file the process
        writes may grow beyond it (bytes), which to the process is a full disk (writes fail
        with EFBIG; Python ignores SIGXFSZ). ``command`` runs instead of the executable
        ``name`` (the launch test's launch process). ``domain``: a ROS_DOMAIN_ID of its own
        instead of the test run's. ``env``: more environment (a benchmark's transports).
        """
        self.name = name
        if name == "plant_node" and domain is None and Observer.OPEN:
            # A wall-clock plant discovers the test's observers before its run starts: one
            # discovered during the run may hold the plant's commands for 333 ms (Fast DDS's
            # shared-memory health check, eProsima/Fast-DDS#6535), and the law faults.
            ros_args = ("-p", f"wait_for_nodes:=[{','.join(sorted(Observer.OPEN))}]", *ros_args)
        command = command or [str(executable(name)), *args, "--ros-args", *ros_args]
        self.log = log_dir / f"{name}-{time.monotonic_ns()}.log"
        self._file = open(self.log, "w")

        def limit():
            import resource
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit, file_size_limit))

        self.process = subprocess.Popen(
            command,
            stdout=self._file,
            stderr=subprocess.STDOUT,
            env={**ENV, **({} if domain is None else {"ROS_DOMAIN_ID": str(domain)}),
                 **(env or {})},
            start_new_session=True,
            preexec_fn=limit if file_size_limit else None,
        )
        NodeProcess.STARTED.append(self)

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def running(self) -> bool:
        return self.process.poll() is None

    def kill(self) -> int:
        """SIGKILL to the process group, as a crash would end it; the exit status.

        What the crash left in /dev/shm goes with it: later runs would meet its dead ports.
        """
        os.killpg(self.process.pid, signal.SIGKILL)
        code = self.process.wait()
        remove_zombies()
        return code

    def stop(self) -> int | None:
        """SIGINT to the process group, SIGKILL after the grace period; the exit status."""
        if self.running():
            try:
                os.killpg(self.process.pid, signal.SIGINT)
                self.process.wait(timeout=GRACE)
            except subprocess.TimeoutExpired:
                self.kill()
            except ProcessLookupError:
                pass
        self._file.close()
        return self.process.returncode

    def output(self) -> str:
        if not self._file.closed:
            self._file.flush()
        return self.log.read_text()


def key_values(status) -> dict[str, str]:
    """Return a diagnostic_msgs/DiagnosticStatus's key-values as a dict."""
    return {kv.key: kv.value for kv in status.values}


class Observer:
    """A test-side rclpy node: records topics, calls parameter services, publishes bad input.

    Use it as a context manager (or a fixture that closes it). Its spinning thread is inside
    rclpy's C++ most of the time: an observer left open when the interpreter exits aborts the
    whole test process ("terminate called without an active exception"), so whatever is still
    open then is closed at exit.
    """

    OPEN: set[str] = set()      # the names of the observers open in this process

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node(f"observer_{os.getpid()}", context=self.context)
        Observer.OPEN.add(self.node.get_name())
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
        atexit.register(self.close)

    def __enter__(self) -> "Observer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _spin(self):
        while self._spinning:
            self.executor.spin_once(timeout_sec=0.05)

    def record(self, msg_type, topic: str):
        """Keep every message on ``topic``.

        The spinning thread only stores the raw CDR, so it keeps up with a fast loop (a
        publisher drops what a reader is too far behind for); ``received`` deserialises.
        """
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

    def call(self, srv_type, service: str, request, timeout: float = 10.0,
             idempotent: bool = False):
        """Return the answer of ``service`` to ``request``.

        A server can drop its answer when it sends it before its response writer has matched
        the new client's reader (Fast DDS waits for that match only briefly; one CI run lost a
        describe_parameters answer so). A request that may be repeated is therefore sent again
        every ``RESEND`` seconds until an answer comes, as a user would repeat ``ros2 param``.
        """
        client = self.node.create_client(srv_type, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"service {service} not available")
            futures = [client.call_async(request)]
            deadline = time.monotonic() + timeout
            while True:
                remaining = deadline - time.monotonic()
                try:
                    self.wait_for(lambda: any(future.done() for future in futures),
                                  min(RESEND, remaining) if idempotent else remaining, service)
                    break
                except TimeoutError:
                    if not idempotent or time.monotonic() >= deadline:
                        raise TimeoutError(
                            f"waited {timeout} s for an answer from {service}") from None
                    futures.append(client.call_async(request))
            return next(future for future in futures if future.done()).result()
        finally:
            self.node.destroy_client(client)

    def change_state(self, transition: int, node: str = "/controller") -> bool:
        """Make one lifecycle transition through the service ``ros2 lifecycle set`` calls.

        ``transition`` is a lifecycle_msgs Transition id; returns whether it succeeded.
        """
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState
        request = ChangeState.Request(transition=Transition(id=transition))
        return self.call(ChangeState, f"{node}/change_state", request).success

    def set_parameters(self, node: str, **values):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in values.items()])
        return self.call(SetParameters, f"/{node}/set_parameters", request,
                         idempotent=True).results

    def get_parameters(self, node: str, *names: str):
        """Return the ParameterValue messages ``ros2 param get`` shows."""
        from rcl_interfaces.srv import GetParameters
        return self.call(GetParameters, f"/{node}/get_parameters",
                         GetParameters.Request(names=list(names)), idempotent=True).values

    def describe_parameters(self, node: str, *names: str):
        from rcl_interfaces.srv import DescribeParameters
        return self.call(DescribeParameters, f"/{node}/describe_parameters",
                         DescribeParameters.Request(names=list(names)),
                         idempotent=True).descriptors

    def diagnostics(self, node_name: str) -> dict:
        """Return the latest /diagnostics key-values of a node (record /diagnostics first)."""
        for msg in reversed(self.received("/diagnostics")):
            for status in msg.status:
                if status.name == node_name:
                    return key_values(status)
        return {}

    def close(self):
        if not self._spinning:
            return
        atexit.unregister(self.close)
        Observer.OPEN.discard(self.node.get_name())
        self._spinning = False
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def figures(text: str, node: str) -> dict:
    """Return the key=value figures a node prints when it shuts down."""
    line = next(line for line in text.splitlines()[::-1] if line.startswith(f"{node}: "))
    return dict(item.split("=") for item in line[len(node) + 2:].split(", "))


def commands_sent(controller: dict) -> int:
    """Count the commands a controller published, from its figures.

    One per cycle, and one per state the plant offered again (the same command again, no cycle).
    """
    return int(controller["cycles"]) + int(controller.get("repeated_commands", 0))


def loop_args(params_file: Path | None = None, *extra: str) -> list[str]:
    return (["--params-file", str(params_file)] if params_file else []) + list(extra)


def servo_loop(log_dir: Path, *ros_args: str, bag: Path | None = None,
               domain: int | None = None) -> NodeProcess:
    """Start ``servo_loop``, recording into ``bag`` if given, in ``domain`` if given."""
    return NodeProcess("servo_loop", *ros_args, log_dir=log_dir,
                       args=("--record", str(bag)) if bag else (), domain=domain)


# A lockstep run compared bit for bit with the core: the plant waits this long for each command.
# Under load (the suite's other worker, a fresh clone compiling) a controller has gone longer
# than the default command_timeout (0.5 s) without answering, and the plant coasted a period as
# it does for a dead controller: the run came out 1e-10 off the core. A test's own
# ``command_timeout`` given after these arguments wins.
EXACT_COMMAND_TIMEOUT = 60.0        # s
EXACT = ("-p", f"command_timeout:={EXACT_COMMAND_TIMEOUT}")

# Composed runs side by side: a lockstep run waits on its own messages more than it computes,
# so three at a time keep this machine's two cores busy. Each has a domain of its own, held
# while it runs (the trajectory follows /clock).
AT_ONCE = 3
RUN_TIMEOUT = 300.0


def composed_runs(runs: dict, log_dir: Path, at_once: int = AT_ONCE) -> dict:
    """Run each of ``runs`` ({name: --ros-args}) in ``servo_loop --record``, side by side.

    Each is compared with the core, so its plant waits for every command (``EXACT``).
    Returns {name: (exit status, output, bag directory)}; a run still going after
    ``RUN_TIMEOUT`` s is stopped, with the status "timed out".
    """
    pending, running, done = list(runs.items()), {}, {}
    while pending or running:
        while pending and len(running) < at_once:
            name, ros_args = pending.pop(0)
            domain = ExitStack()
            bag = log_dir / f"{name}.bag"
            process = servo_loop(log_dir, *EXACT, *ros_args, bag=bag,
                                 domain=domain.enter_context(domain_id()))
            running[name] = (process, domain, bag, time.monotonic())
        for name, (process, domain, bag, started) in list(running.items()):
            timed_out = time.monotonic() - started > RUN_TIMEOUT
            if process.running() and not timed_out:
                continue
            status = process.stop()
            domain.close()
            done[name] = (status if not timed_out else "timed out", process.output(), bag)
            del running[name]
        time.sleep(0.05)
    return done


@contextmanager
def plant_in_process(*params: str):
    """Yield a wall-clock plant node in this process, ticked by hand: nothing spins it.

    ``params``: more ``-p name:=value`` arguments.
    """
    from friction_servo_ros.nodes.plant_node import PlantNode
    with node_in_process(PlantNode, "-p", "wall_clock.timer:=executor",
                         "-p", "wall_clock.gc:=automatic", *params) as node:
        yield node


@contextmanager
def node_in_process(node_class, *params: str):
    """Yield a wall-clock node of ``node_class`` in this process; nothing spins it.

    At the normal scheduler, with more ``-p name:=value`` arguments ``params``.
    """
    import rclpy
    rclpy.init(args=["node", "--ros-args", "-p", "lockstep:=false",
                     "-p", "wall_clock.priority:=0", *params])
    try:
        node = node_class()
        yield node
        node.destroy_node()
    finally:
        rclpy.shutdown()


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
