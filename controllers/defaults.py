"""Default settings of the lift planners and the jig, importable without their dependencies.

:class:`controllers.lift_optimizer.LiftProblem`, :class:`controllers.blind_lift.BlindLiftProblem`
and :mod:`learning.jig` take these defaults from here, and so do the ``ctbc`` argument parsers
(``ctbc profile``, ``ctbc jig``, ``ctbc bench``): each value is declared once, and a parser is
built (``--help`` answered, a bad argument refused) without loading CasADi, Pinocchio, MuJoCo
or torch. This module imports nothing.
"""

from __future__ import annotations

#: Every lift-instruction method by name (:mod:`ctbc_hybrid.lift_methods`), in the order
#: tables show them.
METHODS = ("optimized", "cosine", "projected-cosine")
#: The method tag a blind instruction carries in ``Instruction.params["method"]``
#: (:mod:`controllers.blind_lift`).
BLIND = "blind"

#: Default bound on joint acceleration [rad/s^2]; the paper's cosine (T = PAPER_PERIOD, A = 0.25)
#: needs 55.
DEFAULT_ACCELERATION_LIMIT = 150.0
#: An optimized lift's time intervals (``LiftProblem.knots``).
LIFT_KNOTS = 30

#: Default speed range of a blind profile [m/s]: the protocol's 0.5 m/s
#: (learning.evaluation.Protocol) +- 0.05. Training commands span more (0.3-0.7 m/s on the
#: tron1 recipe's stairs), but one profile serves only a band as wide as its landing window
#: allows (BlindLiftProblem.spread_bound).
DEFAULT_SPEED_RANGE = (0.45, 0.55)
#: A blind profile's scenario heights (``BlindLiftProblem.scenario_heights``).
BLIND_SCENARIO_HEIGHTS = 8
#: A blind profile's scenario speeds (``BlindLiftProblem.scenario_speeds``).
BLIND_SCENARIO_SPEEDS = 3
#: Time from the first riser contact to the lift acting [s] (``BlindLiftProblem.pre_trigger_time``).
BLIND_PRE_TRIGGER_TIME = 0.08
#: Largest downward wheel speed while it comes down [m/s]
#: (``BlindLiftProblem.descent_speed_limit``).
BLIND_DESCENT_SPEED_LIMIT = 1.5
#: Intervals of a blind profile's lift phase (``BlindLiftProblem.lift_knots``).
BLIND_LIFT_KNOTS = 14

#: Trigger threshold of the jig [N]; see :func:`learning.jig.run_jig` for why it is not the
#: paper's 30 N.
JIG_TRIGGER_THRESHOLD = 10.0
