"""The generated hexa_msgs_py interfaces import and have exactly the documented fields."""

from hexa_msgs_py.msg import CanFrame
from hexa_msgs_py.srv import SolveFK, SolveIK


def test_solve_ik_fields():
    assert SolveIK.Request.get_fields_and_field_types() == {
        "pose": "geometry_msgs/Pose",
        "reference": "sequence<double>",
    }
    assert SolveIK.Response.get_fields_and_field_types() == {
        "success": "boolean",
        "message": "string",
        "positions": "double[6]",
        "condition_number": "double",
    }


def test_solve_fk_fields():
    assert SolveFK.Request.get_fields_and_field_types() == {
        "positions": "double[6]",
        "use_seed": "boolean",
        "seed": "geometry_msgs/Pose",
    }
    assert SolveFK.Response.get_fields_and_field_types() == {
        "success": "boolean",
        "message": "string",
        "pose": "geometry_msgs/Pose",
        "assembly_modes": "sequence<geometry_msgs/Pose>",
    }


def test_can_frame_fields():
    assert CanFrame.get_fields_and_field_types() == {
        "header": "std_msgs/Header",
        "id": "uint32",
        "is_rtr": "boolean",
        "is_extended": "boolean",
        "is_error": "boolean",
        "is_rx": "boolean",
        "is_fd": "boolean",
        "dlc": "uint8",
        "data": "sequence<uint8>",
    }


def test_can_frame_holds_fd_payload():
    frame = CanFrame(id=0x1ABCDEF0, is_extended=True, is_fd=True, dlc=15, data=bytes(range(64)))
    assert len(frame.data) == 64
    assert frame.is_rx is False
