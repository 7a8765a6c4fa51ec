"""
What the estimator node's pipeline is set to: its parameters, grouped by who reads them.

The node's parameters take their defaults from here, and so do the offline commands that
replay it (`estimate --causal`, `estimate --bag`).
"""
from dataclasses import dataclass, field

from torque_calib_ros.core.contact.features import ContactSettings
from torque_calib_ros.core.estimation.momentum import (DEFAULT_ESTIMATOR_BANDWIDTH,
                                                       INVERSE_DYNAMICS)
from torque_calib_ros.core.estimation.pairing import MAX_SYNC_ERROR
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH
from torque_calib_ros.core.monitoring.fault_monitor import MonitorSettings


@dataclass
class StreamSettings:
    """Pairing and joint motion: how the inputs become samples."""

    bandwidth: float = CAUSAL_BANDWIDTH   # Hz, of the filters that differentiate joints
    max_sync_error: float = MAX_SYNC_ERROR   # s: gauges further from any joint state: unused
    stale_timeout: float = 0.1      # s: no output when the last joint state is older
    # s, unstamped (array) gauges: the residual and jump checks use only samples that
    # arrived at most this long after or before their joint state.
    fault_sync_tolerance: float = 5e-4
    # How a moving arm's loads meet the gauges in time (core/estimation/momentum.py), and
    # the bandwidth of the momentum forms' filter [Hz].
    estimator: str = INVERSE_DYNAMICS
    estimator_bandwidth: float = DEFAULT_ESTIMATOR_BANDWIDTH


@dataclass
class EstimatorOptions:
    """How the WrenchEstimator was made (fixed for a session)."""

    model: str = ''
    frame: str = 'ee'
    force_only: bool = False
    link_gravity: bool = True
    dynamics: str = 'full'
    moment_about: str = 'frame'


@dataclass
class Settings:
    """Every setting of a pipeline."""

    stream: StreamSettings = field(default_factory=StreamSettings)
    monitor: MonitorSettings = field(default_factory=MonitorSettings)
    contact: ContactSettings = field(default_factory=ContactSettings)
