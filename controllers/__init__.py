"""Model-based parts: contact trigger, instructions, OSQP limit projection, leg kinematics."""
