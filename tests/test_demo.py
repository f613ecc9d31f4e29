from sb3_actsafe.actsafe import ActSafe
from sb3_actsafe.demo import main


def test_demo_prints_episodes_and_saves(tmp_path, capsys):
    main(["--steps", "1200", "--out", str(tmp_path)])
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("episode")]
    assert len(lines) == 6
    assert "phase warm-up" in lines[0] and "phase expansion" in lines[-1]
    assert all("violating episodes so far" in line and "return" in line and "cost" in line for line in lines)
    assert (tmp_path / "episodes.png").stat().st_size > 10_000
    model = ActSafe.load(tmp_path / "actsafe_safe_pendulum.zip")
    assert model.num_timesteps == 1200


def test_the_demo_planner_swings_up_from_the_start_where_a_15_step_horizon_stayed_down():
    """The demo's last episode at H = 15 returned -1491 from θ = 2.73, ω = -0.28: the planner never swung up, on the
    true dynamics too (benchmarks/results/demo/NOTE.md). The demo's planner does, at cost 0."""
    from benchmarks.diagnostics.demo_episodes import planner_alone
    from sb3_actsafe.demo import DEMO_CONFIG

    (episode,) = planner_alone(DEMO_CONFIG, 2.73, -0.284, range(1))
    assert episode["upright_steps"] > 100 and episode["return"] > -400 and episode["cost"] == 0
