"""Default settings of the lift planners and the jig, importable without their dependencies.

:class:`controllers.lift_optimizer.LiftProblem`, :class:`controllers.blind_lift.BlindLiftProblem`
, :class:`learning.evaluation.Protocol` (its tread and speed), :mod:`learning.robot_settings`
(the anchors it scales) and :mod:`learning.jig` take these defaults from here, and so do the
``ctbc`` argument parsers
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

#: The success protocol's tread for Tron1 [m]: ``learning.evaluation.Protocol.tread``, the step
#: an instruction is planned for (``LiftProblem.tread``, ``BlindLiftProblem.tread``) and the
#: anchor :mod:`learning.robot_settings` scales to other robots. The design's "paper" protocol
#: (shared/design/ARCHITECTURE.md, Protocols); the paper gives no tread for its success table
#: (ctbc.tex, tab:stairs_success), only its training stairs' 50 cm to 28 cm (fig:terrain level).
PROTOCOL_TREAD = 0.30
#: The success protocol's commanded forward speed for Tron1 [m/s]: ``Protocol.speed``, the
#: speed a lift is planned for (``LiftProblem.speed``) and :mod:`learning.robot_settings`'s
#: anchor. From the same design protocol (command vx 0.5 m/s); the paper states none for it.
PROTOCOL_SPEED = 0.5
#: An optimized lift's clearance from the step's edge corner for Tron1 [m] (``LiftProblem.margin``;
#: why 4 cm: its docstring); :mod:`learning.robot_settings` scales it to other robots.
LIFT_MARGIN = 0.04

#: Half-width of a blind profile's default speed band [m/s] (:data:`DEFAULT_SPEED_RANGE`).
BLIND_SPEED_HALF_BAND = 0.05
#: Default speed range of a blind profile [m/s]: the protocol's 0.5 m/s
#: (:data:`PROTOCOL_SPEED`) +- 0.05. Training commands span more (0.3-0.7 m/s on the
#: tron1 recipe's stairs), but one profile serves only a band as wide as its landing window
#: allows (BlindLiftProblem.spread_bound).
DEFAULT_SPEED_RANGE = (
    PROTOCOL_SPEED - BLIND_SPEED_HALF_BAND,
    PROTOCOL_SPEED + BLIND_SPEED_HALF_BAND,
)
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

#: The paper's cosine instruction was "designed for about 10 cm" of wheel lift on the Tron1
#: (paper, Sec. III-D) [m]: the default peak rise of ``cosine_instruction`` (its amplitude from
#: :func:`controllers.instruction_builders.default_amplitude`), ``InstructionConfig.cosine_lift``.
PAPER_LIFT_HEIGHT = 0.10
