# SPDX-License-Identifier: Apache-2.0
"""Fast DDS's files in /dev/shm: a stopped node's go with it, a killed one's with the harness.

A live node keeps its own.
"""
from pathlib import Path
import time

import pytest

from ros_harness import CONFIG, NodeProcess
from shared_memory import LOCK, SHM, held, segment_of

pytestmark = pytest.mark.ros


def own_files(pid: int) -> set[str]:
    """Return the Fast DDS files of process ``pid``: the locks it holds open, and their segments.

    Not what it maps: a reader maps the segments of the writers it hears, a dead one's too.
    """
    links = (link.readlink() for link in Path(f"/proc/{pid}/fd").iterdir() if link.is_symlink())
    locks = {p.name for p in links if p.parent == SHM and LOCK.match(p.name)}
    return locks | {segment_of(name) for name in locks}


def unheld(name: str) -> bool:
    """Return whether ``name`` is in /dev/shm and no live process holds it, or its lock.

    A port number freed is taken again by the next participant to start, in any domain.
    """
    locks = [name] if LOCK.match(name) else [f"{name}_el", f"{name}_sl"]
    try:
        return (SHM / name).exists() and not any(held(SHM / lock) for lock in locks
                                                 if (SHM / lock).exists())
    except FileNotFoundError:       # its owner removed it meanwhile
        return False


def wait_for_files(node: NodeProcess, timeout: float = 30.0) -> set[str]:
    """Return ``node``'s own files once its participant has its segment and a port."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        found = own_files(node.process.pid)
        if any("port" in n for n in found) and any("port" not in n for n in found):
            return found
        time.sleep(0.2)
    raise AssertionError(f"{node.name} opened no shared-memory segment and port in {timeout} s")


def test_a_killed_node_leaves_no_shared_memory_and_a_live_one_keeps_its_own(observer, tmp_path):
    """Check that the harness removes a killed node's shared memory and no live node's.

    SIGKILL ends a node without its own clean-up, as a crash does. The dead node's segment
    and ports must go (a node that met them took a minute to discover its peers); the live
    node's, in the same domain and hearing the dead one, must stay, and it stays in the graph.
    """
    killed = NodeProcess("trajectory_node", "-r", "__node:=killed", log_dir=tmp_path)
    alive = NodeProcess("trajectory_node", "-r", "__node:=alive", log_dir=tmp_path)
    try:
        dead, kept = wait_for_files(killed), wait_for_files(alive)
        assert dead - kept, "the killed node has no segment of its own"
        time.sleep(2.5)         # past remove_zombies' MIN_AGE: none may be spared for its youth
        killed.kill()
        left = {n for n in dead - kept if unheld(n)}     # a port both use stays
        assert not left, f"the killed node's files are still in {SHM}: {sorted(left)}"
        assert all((SHM / n).exists() for n in kept), sorted(n for n in kept
                                                             if not (SHM / n).exists())
        assert alive.running()
        observer.wait_for(lambda: "alive" in observer.node.get_node_names(), 10,
                          "the live node in the graph")
    finally:
        alive.stop()
        killed.stop()


@pytest.mark.parametrize("node, arguments", [
    ("controller_node", ("--params-file", str(CONFIG / "pid.yaml"), "-p", "lockstep:=false")),
    ("plant_node", ("-p", "lockstep:=false", "-p", "wall_clock.timer:=executor")),
    ("plant_node", ("-p", "lockstep:=false",)),
], ids=["controller", "plant, executor timer", "plant, tick thread"])
def test_a_node_stopped_on_the_wall_clock_removes_its_own_shared_memory(node, arguments,
                                                                        tmp_path):
    """Check that a wall-clock node ended by SIGINT leaves none of its files behind.

    With the collector kept out of its cycles (``wall_clock.gc: between_ticks``) and never
    given back, the participant, freed only by a collection, outlived the process: each
    clean stop left a dead segment and ports, as a SIGKILL does.
    """
    process = NodeProcess(node, *arguments, log_dir=tmp_path)
    try:
        own = wait_for_files(process)
        # Active, so the collector is claimed: a plant's cycles under way, the controller
        # (no plant here) waiting for its first state.
        time.sleep(1.0)
    finally:
        process.stop()
    assert process.process.returncode == 0, process.output()
    # Its participant's segment and lock. Not its ports': the next participant to start, in
    # any domain, may take the port number at once, and a port's segment stays while another
    # process maps it to write.
    left = sorted(n for n in own if (SHM / n).exists() and "port" not in n)
    assert not left, f"{node} stopped and left its participant in {SHM}: {left}"
