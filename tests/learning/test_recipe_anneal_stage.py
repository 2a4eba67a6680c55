"""The tron1 recipe's last stage: the paper's annealing of k_ff to 0 (v6, EXPERIMENTS run 31)."""

from learning.recipe import load_recipe


def test_the_last_stage_anneals_k_ff_to_zero_from_the_residual_stages() -> None:
    tron1 = load_recipe("tron1")
    *residual, last = tron1.stages
    for stage in residual:  # the instruction kept until the last stage
        train = tron1.resolve(stage).train
        assert train.k_ff_schedule == "constant" and train.k_ff().final_gain == 1.0
    train = tron1.resolve(last).train
    assert last.parent == "stairs-polish" and last.init_levels
    assert train.k_ff_schedule == "linear" and train.k0 == 1.0
    schedule = train.k_ff()
    assert schedule(0) == 1.0 and schedule(train.anneal_iterations) == 0.0
    assert schedule.final_gain == 0.0  # the kept policy runs without the instruction
    assert train.anneal_iterations <= last.select.every * 2  # most candidates run at k_ff 0
    assert tron1.resolve(last).env.terrain.hardest[0] == 0.24  # past the protocol's 22 cm
    # The whole recipe within the 150M env steps.
    steps = sum(
        s.iterations * tron1.resolve(s).env.num_envs * tron1.resolve(s).train.num_steps_per_env
        for s in tron1.stages
    )
    assert steps <= 150e6
