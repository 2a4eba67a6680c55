"""The tron1-annealed recipe: tron1's shared stages exactly, then the paper's annealing."""

import dataclasses

from learning.recipe import load_recipe


def test_its_first_stages_are_tron1s_and_its_last_anneals_k_ff_to_zero() -> None:
    tron1, annealed = load_recipe("tron1"), load_recipe("tron1-annealed")
    shared = [s.name for s in annealed.stages[:-1]]
    assert shared == [s.name for s in tron1.stages[:-1]]
    for name in shared:  # --reuse takes them over from a tron1 run only when they train the same
        a, b = tron1.resolve(tron1.stage(name)), annealed.resolve(annealed.stage(name))
        assert dataclasses.asdict(a.env) == dataclasses.asdict(b.env)
        assert dataclasses.asdict(a.train) == dataclasses.asdict(b.train)
        assert tron1.stage(name).iterations == annealed.stage(name).iterations
    last = annealed.stages[-1]
    train = annealed.resolve(last).train
    assert last.parent == "stairs-polish"
    assert train.k_ff_schedule == "linear" and train.k0 == 1.0
    schedule = train.k_ff()
    assert schedule(0) == 1.0 and schedule(train.anneal_iterations) == 0.0
    assert schedule.final_gain == 0.0  # the kept policy runs without the instruction
    assert train.anneal_iterations <= last.select.every * 2  # most candidates run at k_ff 0
    # The same budget as tron1's: its last stage replaces stairs-high.
    assert last.iterations == tron1.stages[-1].iterations
