import pytest


@pytest.fixture(scope="session")
def aidal():
    """One SAPIEN living room with the AIDAL, shared by the whole run."""
    from anyuser_robot_realman_aidal.robot import AidalRobot

    return AidalRobot(category="living_room", seed=4)


@pytest.fixture(scope="session")
def aidal_table(aidal):
    """The table-wiping AIDAL, built in the same SAPIEN world (one rendering scene for both),
    east of the living room's walls."""
    from anyuser_robot_realman_aidal.table import AidalTableRobot

    return AidalTableRobot(aidal.world, seed=1, cup_at=(8.99, 0.70), origin_xy=(8.0, 1.0))
