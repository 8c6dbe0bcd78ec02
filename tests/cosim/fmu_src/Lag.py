"""Test FMU: two first-order lags tau[i] x[i]' = u[i] - x[i], y = x, exact ZOH step."""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Lag(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.tau = [1.0, 1.0]
        self.x0 = [0.0, 0.0]
        self.u = [0.0, 0.0]
        self.x = [0.0, 0.0]
        for i in range(2):
            self.register_variable(
                Real(
                    f"tau[{i + 1}]",
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.tunable,
                    getter=lambda i=i: self.tau[i],
                    setter=lambda v, i=i: self.tau.__setitem__(i, v),
                )
            )
            self.register_variable(
                Real(
                    f"x0[{i + 1}]",
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.tunable,
                    getter=lambda i=i: self.x0[i],
                    setter=lambda v, i=i: self.x0.__setitem__(i, v),
                )
            )
            self.register_variable(
                Real(
                    f"u[{i + 1}]",
                    causality=Fmi2Causality.input,
                    getter=lambda i=i: self.u[i],
                    setter=lambda v, i=i: self.u.__setitem__(i, v),
                )
            )
            self.register_variable(
                Real(
                    f"y[{i + 1}]",
                    causality=Fmi2Causality.output,
                    getter=lambda i=i: self.x[i],
                    setter=lambda v, i=i: self.x.__setitem__(i, v),
                )
            )

    def enter_initialization_mode(self):
        self.x = list(self.x0)

    def exit_initialization_mode(self):
        self.x = list(self.x0)

    def do_step(self, current_time, step_size):
        for i in range(2):
            a = math.exp(-step_size / self.tau[i])
            self.x[i] = self.u[i] + (self.x[i] - self.u[i]) * a
        return True
