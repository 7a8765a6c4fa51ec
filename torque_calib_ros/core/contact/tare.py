"""
Zero (tare) that keeps the model: new gauge biases from readings at rest without contact.

A force/torque tare subtracts the whole reading, tool weight included, so it is wrong as
soon as the arm turns. Here each sensor's new bias is the mean of its readings against what
the model predicts at this pose with zero contact wrench (the links' and the payload's
weight stay modelled), so it holds in every pose.
"""
import numpy as np


class GaugeZero:
    """Offsets of the estimator's gauge biases from the calibration's, in gauge units."""

    def __init__(self, estimator):
        self.estimator = estimator
        self.calibration_bias = estimator.bias.copy()
        self.offsets = np.zeros_like(self.calibration_bias)
        self.names = [estimator.sensor_names[k] for k in estimator.usable]
        # The system's rows are (z - b) / gamma for the paper's model, z - b otherwise.
        self._gauge_per_row = (estimator.gamma if estimator.model == 'actual_frame'
                               else np.ones_like(self.calibration_bias))

    def measure(self, positions, readings, payload):
        """
        Return new offsets from mean positions and readings at rest, without contact.

        payload (core.contact.payload.Payload): the only external load the model expects now.
        Nothing changes until `apply` is called with them (the session's one path for a zero,
        live or replayed: core/session/pipeline.py).
        """
        system = self.estimator.linear_system(positions, readings, payload)
        return self.offsets + system.y * self._gauge_per_row

    def apply(self, offsets):
        """Bias the estimator's gauges by `offsets` from the calibration's, in gauge units."""
        self.offsets = np.array(offsets, dtype=float)
        self.estimator.rezero(self.calibration_bias + self.offsets)

    def text(self):
        return ', '.join(f'{n} {o:+.4g}' for n, o in zip(self.names, self.offsets))
