"""Test FMU: y = slope * t + offset, updated in doStep (no direct feedthrough)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Ramp(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.slope = 1.0
        self.offset = 0.0
        self.y = 0.0
        self.register_variable(
            Real("slope", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        self.register_variable(
            Real("offset", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.offset

    def enter_initialization_mode(self):
        self.y = self.offset

    def do_step(self, current_time, step_size):
        self.y = self.slope * (current_time + step_size) + self.offset
        return True
