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
