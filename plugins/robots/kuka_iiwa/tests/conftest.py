import pytest

# The iiwa's cell stands west of the household rooms in the run's one SAPIEN world.
ORIGIN = (-6.0, 2.0)


@pytest.fixture(scope="session")
def iiwa(sim_world):
    """The iiwa beside a table in the run's shared SAPIEN world (rendering set-up is paid
    once)."""
    from anyuser_robot_kuka_iiwa.robot import IiwaRobot

    ox, oy = ORIGIN
    return IiwaRobot(sim_world, seed=3, cup_at=(ox + 0.55, oy + 0.40), clutter=0, table_size_xy=(0.75, 1.0),
                     origin_xy=ORIGIN)
