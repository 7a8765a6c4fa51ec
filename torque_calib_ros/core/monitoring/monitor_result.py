"""
What the fault monitor says of one sample: publish or not, the suspects, in words.

The monitor's internal state is per usable-sensor index; the result names the sensors, says
which ones the published solve uses, whether the suspects or exclusions changed at this
sample (the node logs only changes), and states the outcome in one message an operator can
act on.
"""
from dataclasses import dataclass, field
from typing import Dict, Tuple

TOO_FEW = 'too few trustworthy sensors to determine the wrench: nothing published'


@dataclass
class MonitorResult:
    publish: bool                      # the estimate may be published
    estimate: object                   # the WrenchEstimate to publish (re-solved if needed)
    suspects: Dict[str, str] = field(default_factory=dict)   # name -> reason in words
    excluded: Tuple[str, ...] = ()
    changed: bool = False              # suspects or exclusions changed at this sample
    message: str = 'all sensors agree'
    used: Tuple[str, ...] = ()         # the sensors the published solve uses (none: none)


def monitor_result(est, names, reasons, excluded, changed, message):
    """
    Return the MonitorResult of a sample.

    est: the estimate to publish, None for none; names: the usable sensors' names; reasons:
    index -> reason of the suspects; excluded: the names out of the solve; changed: the
    suspects or exclusions differ from the last sample's; message: the tests' finding, which
    the suspects and exclusions, when there are, override.
    """
    suspects = {names[k]: r for k, r in sorted(reasons.items())} if reasons else {}
    if est is not None and suspects and not excluded:
        message = 'suspect sensors still used (exclude_faulty is false)'
    elif est is not None and excluded:
        message = f'excluded: {", ".join(excluded)}; the others determine the wrench'
    used = () if est is None else tuple(n for n in names if n not in excluded)
    return MonitorResult(est is not None, est, suspects, excluded, changed, message, used)
