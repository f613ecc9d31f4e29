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
