"""Lockstep placement: each simulator shares a CPU with its companion, the rest is the
recorder's (sitl.stack.placement)."""

from sitl.stack import placement


def test_one_vehicle_on_two_cpus_leaves_the_first_to_the_recorder():
    assert placement(1, [0, 1]) == ([1], {0})


def test_vehicles_take_the_cpus_from_the_last_and_share_them_when_there_are_more():
    assert placement(2, [0, 1]) == ([1, 0], {0, 1})  # no CPU left over: the recorder anywhere
    assert placement(3, [0, 1]) == ([1, 0, 1], {0, 1})
    assert placement(2, [2, 5, 7, 9]) == ([9, 7], {2, 5})
