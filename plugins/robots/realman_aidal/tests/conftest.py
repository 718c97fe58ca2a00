import pytest


@pytest.fixture(scope="session")
def aidal(sim_world):
    """The AIDAL in the living room of seed 4, at the world's origin of the run's one
    SAPIEN world."""
    from anyuser_robot_realman_aidal.robot import AidalRobot

    return AidalRobot(sim_world, category="living_room", seed=4)


@pytest.fixture(scope="session")
def aidal_table(aidal):
    """The table-wiping AIDAL in the same world, east of the living room's walls."""
    from anyuser_robot_realman_aidal.table import AidalTableRobot

    return AidalTableRobot(aidal.world, seed=1, cup_at=(8.99, 0.70), origin_xy=(8.0, 1.0))
