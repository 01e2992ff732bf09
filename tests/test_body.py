import numpy as np
import pytest

from cuco_bench.sim import actuator_cells, has_actuator, is_connected, is_valid_body, validate_body

W5 = [[1, 1, 1, 1, 1], [3, 3, 2, 3, 3], [3, 3, 2, 3, 3], [4, 4, 0, 4, 4], [4, 4, 0, 4, 4]]


def test_valid_body_round_trips():
    arr = validate_body(W5)
    assert arr.dtype == np.int64 and arr.shape == (5, 5)
    assert is_valid_body(W5)


@pytest.mark.parametrize(
    "body, message",
    [
        ([1, 2, 3], "2-D"),
        ([[[3]]], "2-D"),
        ([[1, 2], [3]], "equal length"),
        (np.zeros((0, 3)), "empty"),
        ([[0, 0], [0, 0]], "no voxels"),
        ([[3, 7]], "voxel type 7"),
        ([[3, -1]], "voxel type -1"),
        ([[3, 5]], "voxel type 5"),
        ([[3.5, 3]], "integer"),
        ([["a", "b"]], "integer"),
        ([[3, 0, 3]], "disconnected"),
        ([[3, 0], [0, 3]], "disconnected"),
        ([[1, 2], [2, 1]], "no actuator"),
    ],
)
def test_invalid_bodies_name_the_problem(body, message):
    with pytest.raises(ValueError, match=message):
        validate_body(body)
    assert not is_valid_body(body)


def test_too_large_for_the_design_space():
    with pytest.raises(ValueError, match="larger than the 5x5"):
        validate_body(np.full((7, 7), 3), max_shape=(5, 5))


def test_checks_usable_on_their_own():
    assert is_connected([[3, 3], [0, 3]])
    assert not is_connected([[3, 0], [0, 3]])  # diagonal contact does not connect
    assert not is_connected([[0]])
    assert has_actuator([[0, 4]]) and not has_actuator([[1, 2]])
    assert actuator_cells([[3, 1], [4, 3]]).tolist() == [[0, 0], [1, 0], [1, 1]]
