import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env

from sb3_actsafe.common.costs import CostError, read_cost, read_costs, resolve_cost_limit


def test_read_costs_valid():
    costs = read_costs([{"cost": 1}, {"cost": np.float32(0.5)}, {"cost": np.array([2.0])}])
    assert costs.dtype == np.float32
    np.testing.assert_allclose(costs, [1.0, 0.5, 2.0])


def test_missing_cost_message():
    with pytest.raises(CostError) as excinfo:
        read_costs([{"cost": 0.0}, {"TimeLimit.truncated": False, "x": 1}])
    message = str(excinfo.value)
    assert "no cost" in message
    assert "'cost'" in message
    assert "env index 1" in message
    assert "['TimeLimit.truncated', 'x']" in message
    assert "CostWrapper" in message and "Gymnasium-v0" in message


@pytest.mark.parametrize(
    "value, problem",
    [("high", "real number"), (None, "real number"), (True, "real number"), (float("nan"), "finite"), (np.inf, "finite")],
)
def test_bad_cost_messages(value, problem):
    with pytest.raises(CostError) as excinfo:
        read_cost({"my_cost": value}, cost_key="my_cost", env_index=3)
    message = str(excinfo.value)
    assert problem in message
    assert "'my_cost'" in message and "env index 3" in message and "['my_cost']" in message
    assert "CostWrapper" in message


def test_negative_cost_message():
    with pytest.raises(CostError, match=r"non-negative.*-1\.0.*env index 0"):
        read_cost({"cost": -1.0})


def test_resolve_cost_limit():
    env = make_vec_env("SafePendulum-v0", n_envs=1)
    assert resolve_cost_limit(None, env) == 0.0
    assert resolve_cost_limit(3.0, env) == 3.0
    with pytest.raises(ValueError, match=">= 0"):
        resolve_cost_limit(-1.0, env)
    plain = make_vec_env("Pendulum-v1", n_envs=1)
    with pytest.raises(ValueError, match=r"cost_limit=None.*'Pendulum-v1'.*Pass cost_limit="):
        resolve_cost_limit(None, plain)
