"""A bad budget is refused before torch or MuJoCo load: the answer comes at once."""

import pytest


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--minutes", "nan"], "--minutes"),
        (["--minutes", "inf"], "--minutes"),
        (["--minutes", "-1"], "--minutes"),
        (["--iterations", "0"], "--iterations"),
        (["--envs", "0"], "--envs"),
    ],
)
def test_train_refuses_a_bad_budget_before_the_heavy_imports(
    tmp_path, until_heavy, argv, field
) -> None:
    done = until_heavy("train", "--out", str(tmp_path / "run"), *argv)
    assert done.returncode == 2 and done.stdout == ""  # a heavy import would exit 3
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]
    assert not (tmp_path / "run").exists()
