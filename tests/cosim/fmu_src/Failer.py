"""Test FMU: y = t + h; once t + h > t_fail, doStep logs an error and fails.

``fatal = false``: do_step returns False (pythonfmu reports fmi2Discard);
``fatal = true``: do_step raises (pythonfmu reports fmi2Fatal).
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class Failer(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t_fail = 0.5
        self.fatal = False
        self.y = 0.0
        self.register_variable(
            Real("t_fail", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        self.register_variable(
            Boolean("fatal", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time + step_size > self.t_fail + 1e-12:
            self.log(f"solver diverged at t = {current_time}", Fmi2Status.error)
            if self.fatal:
                raise RuntimeError("diverged")
            return False
        self.y = current_time + step_size
        return True
