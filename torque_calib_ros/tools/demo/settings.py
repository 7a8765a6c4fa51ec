"""What the demo runs and for how long: the sessions, the estimator nodes, the table's rows."""
from torque_calib_ros.core.estimation.sample_checks import MODELS, NOMINAL

POSES_PER_LOAD = 30
LOAD_KG = 0.5
VALIDATION_POSES = 12
MOVING_POSES = 3           # pushes per speed while the arm sways (after one without contact)
MOVING_SPEEDS = (0.5, 1.0)   # rad/s, peak joint speed of the sways
TIME_LIMIT = 420.0         # s, the whole demo
STARTUP_TIMEOUT = 30.0     # s for a node process to come up
SERVICE_TIMEOUT = 60.0     # s for ~/compute (a fit takes about a second)
# Fast operator: short moves and dwells; the calibrate node's still_time and
# average_window fit inside the dwell.
MOVE_TIME = 0.4
DWELL_TIME = 0.5
STILL_TIME = 0.25
AVERAGE_WINDOW = 0.2
RAMP_TIME = 2.0
# The estimator nodes: (model, dynamics) by name; the name is also the ee_wrench topic suffix.
NODES = {'compliance': ('compliance', 'full'), 'compliance_static': ('compliance', 'static')}
# Offline rows of the table: every model with the full dynamics, the two models of the
# paper and beyond it with the static one too.
OFFLINE = [(NOMINAL, 'full')] + [(m, 'full') for m in MODELS] + [(m, 'static') for m in MODELS]
PROGRESS_EVERY = 10        # print every n-th calibration sample line
MS = 1e3
NS = 1_000_000_000
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130   # 128 + SIGINT, as a shell reports Ctrl-C


class DemoError(Exception):
    """The demo could not finish; the message is the one-line reason."""
