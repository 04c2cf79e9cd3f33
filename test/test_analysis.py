# SPDX-License-Identifier: Apache-2.0
"""What the analysis reads of a recorded run besides its signals: the controller's parameters."""
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from friction_servo_ros import parameters as P
from friction_servo_ros.recording.analysis import PARAMS_COPY, load_run
from friction_servo_ros.recording.bag import BagWriter


def test_declarations_the_recorder_missed_come_from_the_run_s_parameter_file(tmp_path):
    """Check that a run whose bag holds only some of the declarations still has every value.

    The recorder can match the controller's /parameter_events after its first declarations
    (seen under load: a study's k1 came out NaN); what the events lack is the parameter file's.
    """
    folder = tmp_path / "case1"
    folder.mkdir()
    P.write_params_file(folder / PARAMS_COPY, {"controller": {"k1": 10.0}})
    bag = BagWriter(folder / "bag")
    bag.add_topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent")
    bag.add_topic("/controller_state", "sensor_msgs/msg/JointState")
    gamma = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[0.5])
    event = ParameterEvent(node="/controller", new_parameters=[Parameter(name="gamma",
                                                                         value=gamma)])
    bag.write("/parameter_events", serialize_message(event), 1)
    for k in range(3):
        state = JointState(name=["e"], position=[0.0])
        state.header.stamp.nanosec = k * 1_000_000
        bag.write("/controller_state", serialize_message(state), 2 + k)
    bag.close()
    declared = load_run(folder / "bag").controller_parameters
    assert declared["gamma"] == [0.5]                   # as the events declared it
    assert declared["k1"] == 10.0                       # from the file
    assert declared["lambda"] == P.defaults(P.CONTROLLER)["lambda"]     # and its defaults


def lost_tail_bag(folder, plant_says: str | None, every: int = 1):
    """Write a bag whose controller states end 0.1 s before the plant's.

    ``plant_says``: the plant's final ``last_command_age`` on /diagnostics (None: none).
    ``every``: one controller state in so many is in the bag, as a recorder behind keeps them.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    folder.mkdir()
    bag = BagWriter(folder / "bag")
    bag.add_topic("/controller_state", "sensor_msgs/msg/JointState")
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    bag.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
    for k in range(1001):
        for topic, until in (("/controller_state", 900), ("/joint_states", 1000)):
            if k <= until and (topic == "/joint_states" or k % every == 0):
                state = JointState(name=["e"], position=[0.0])
                state.header.stamp.nanosec = k * 1_000_000
                bag.write(topic, serialize_message(state), 1 + k)
    if every > 1:
        P.write_params_file(folder / PARAMS_COPY, {"controller": {"rate": 1000.0}})
    if plant_says is not None:
        status = DiagnosticStatus(name="/plant", message="ok",
                                  values=[KeyValue(key="last_command_age", value=plant_says)])
        bag.write("/diagnostics", serialize_message(DiagnosticArray(status=[status])), 2000)
    bag.close()
    return folder / "bag"


def test_a_bag_that_lost_the_controller_s_last_cycles_is_no_halt_when_the_plant_had_commands(
    tmp_path
):
    """Check that the plant's word decides whether the commands stopped before its end.

    A wall-clock bag's controller states ended 92 ms before the plant's: the recorder, behind,
    lost the controller's last messages when it exited (a writer's unacknowledged messages go
    with it), and the analysis called the run halted. The plant, which waits at its end for its
    last messages to be acknowledged, says how long before its end the last command came.
    """
    commanded = load_run(lost_tail_bag(tmp_path / "commanded", "0.001")).halt
    assert commanded is None, commanded
    for stopped in (load_run(lost_tail_bag(tmp_path / "stopped", "0.100")).halt,
                    load_run(lost_tail_bag(tmp_path / "unsaid", None)).halt):
        assert stopped is not None and "stopped commanding at its cycle of t = 0.900000 s" in \
            stopped[1], stopped


def test_a_stop_in_a_bag_that_lost_most_of_the_controller_s_states_names_the_loss(tmp_path):
    """Check that commands ending early in a lossy bag are a halt that names the loss.

    Under load a wall-clock recorder got 3722 commands of some 10000, and none of the last
    4.4 s, nor the plant's final diagnostics; experiment reported that "the controller stopped
    commanding", which its log denied. The bag cannot tell the two apart: still a halt, never
    a success, but with both readings.
    """
    halt = load_run(lost_tail_bag(tmp_path / "lossy", None, every=3)).halt
    assert halt is not None and "stopped commanding at its cycle of t = 0.900000 s" in halt[1]
    assert "the bag holds 301 of the 901 controller states of those 0.900 s at 1000 Hz" in \
        halt[1], halt
    complete = load_run(lost_tail_bag(tmp_path / "complete", None)).halt
    assert complete is not None and "the bag holds" not in complete[1], complete
