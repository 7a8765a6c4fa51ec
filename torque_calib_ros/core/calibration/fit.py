"""From samples to a Calibration: loads, per-sensor fits, identifiability, model choice."""
import numpy as np

from torque_calib_ros.core.calibration.goodness_of_fit import blame_mismatch, goodness_of_fit
from torque_calib_ros.core.calibration.identifiability import (rank_deficiency_reason,
                                                               uncertainty_reason,
                                                               unexcited_force_axis)
from torque_calib_ros.core.calibration.link_inertia import identify_link_inertia
from torque_calib_ros.core.calibration.outliers import find_outliers
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import estimate_still, force_rms
from torque_calib_ros.core.estimation.sample_checks import MODELS
from torque_calib_ros.core.model.kinematics_many import BatchLoadModel
from torque_calib_ros.core.model.robot import LoadModel
from torque_calib_ros.core.sensor_model.actual_frame import (actual_frame_covariance,
                                                             actual_frame_from_compliance,
                                                             axial_sensitivity,
                                                             compliance_from_actual_frame,
                                                             fit_actual_frame,
                                                             propagate_covariance)
from torque_calib_ros.core.sensor_model.calibration import (Calibration, DEFAULT_COM_PRIOR,
                                                            DEFAULT_MASS_PRIOR, SensorCalibration)
from torque_calib_ros.core.sensor_model.compliance import crosstalk_percent, fit_compliance

MIN_SAMPLES = 12
FULL_WRENCH_SENSORS = 6
FOLDS = 5
# The full-compliance model must beat the paper's by this fraction of held-out force error
# to be chosen by `auto`: on a tie the simpler model wins.
TIE_MARGIN = 0.05
# Cf_k can come from C_f . C_tau = 0 only when nominal axis k is near the sensing axis.
AXIAL_CONSTRAINT_MIN = 0.5
# An axial sensitivity this many standard errors from zero is real, not noise.
AXIAL_SIGNIFICANCE = 3.0


def theoretical_loads(load_model, samples):
    """(M, n, 6): L_i,m for every sample m and sensor i (eqs. 3-6 plus the links' weight)."""
    return BatchLoadModel(load_model).theoretical_loads(samples.positions, samples.load_kg,
                                                        samples.load_com)


def kinematics_and_loads(load_model, samples):
    """Return (KinematicsMany of the samples, theoretical_loads): the loads from the kinematics."""
    kin = BatchLoadModel(load_model).evaluate(samples.positions)
    return kin, kin.loads(kin.point_mass_wrench(samples.load_kg, samples.load_com,
                                                load_model.robot.gravity))


def actual_frame_of(loads, readings, fit, compliance, free_cov, axial_known):
    """
    Actual frame, its bias, covariance and residual RMS for one sensor.

    free_cov is the covariance of eqs. 13-17 applied to the free fit's C.

    Eqs. 13-17 on the full C give the physical frame (C_tau alone fixes gamma and the axis
    direction). Where the data show no axial sensitivity, the 5-parameter model is then
    refitted to the samples, which is more precise, and kept if it fits at least as well.
    """
    frame = actual_frame_from_compliance(compliance)
    projected = (frame, fit.bias, free_cov,
                 float(np.sqrt(np.mean((readings - fit.bias
                                        - loads @ compliance_from_actual_frame(frame))**2))))
    kappa_var = propagate_covariance(axial_sensitivity, compliance, fit.covariance[:6, :6])
    if axial_known and abs(axial_sensitivity(compliance)) > AXIAL_SIGNIFICANCE * np.sqrt(
            kappa_var[0, 0]):
        return projected
    noise_variance = fit.residual_rms**2 * len(readings) / max(len(readings) - fit.rank, 1)
    refit = fit_actual_frame(loads, readings, frame, fit.bias, noise_variance)
    return refit if refit[3] <= projected[3] else projected


def fit_sensor(spec, loads, readings):
    """Eq. 8 for one sensor, then eqs. 13-17 when the data determine it."""
    fit = fit_compliance(loads, readings)
    common = {'spec': spec, 'residual_rms': fit.residual_rms, 'rank': fit.rank}
    if len(readings) < MIN_SAMPLES:
        return SensorCalibration(identifiable=False, reason=f'only {len(readings)} samples '
                                 f'(need at least {MIN_SAMPLES}, in varied poses)', **common)
    compliance, note = fit.compliance.copy(), None
    k = unexcited_force_axis(fit) if fit.rank < 7 else None
    if k is not None and abs(compliance[3 + k]) > AXIAL_CONSTRAINT_MIN * np.linalg.norm(
            compliance[3:]):
        # The 5-parameter model's C_f . C_tau = 0 fixes the one force term never excited.
        compliance[k] = 0.0
        compliance[k] = -(compliance[:3] @ compliance[3:]) / compliance[3 + k]
        note = (f'force along nominal {"xyz"[k]} never excited: axial sensitivity assumed zero '
                '(tilt the mount to measure it)')
    elif fit.rank < 7:
        return SensorCalibration(identifiable=False,
                                 reason=rank_deficiency_reason(loads, fit), **common)
    # Whether the data determine the frame is judged on the free fit, before any model
    # assumption; the refit below only sharpens a frame that is already determined.
    free_cov = actual_frame_covariance(compliance, fit.covariance[:6, :6])
    free_std = np.sqrt(np.clip(np.diag(free_cov), 0.0, None))
    reason = uncertainty_reason(loads, readings, fit.residual_rms, free_std,
                                np.linalg.norm(compliance[3:]))
    if reason is not None:
        return SensorCalibration(identifiable=False, reason=reason, **common)
    frame, bias_af, frame_cov, residual_af = actual_frame_of(
        loads, readings, fit, compliance, free_cov, axial_known=note is None)
    return SensorCalibration(
        identifiable=True, reason=None, note=note, compliance=compliance, bias=fit.bias,
        crosstalk_percent=crosstalk_percent(compliance), frame=frame,
        frame_std=np.sqrt(np.clip(np.diag(frame_cov)[:5], 0.0, None)),
        axial_sensitivity=None if note else axial_sensitivity(compliance),
        bias_actual_frame=bias_af, residual_rms_actual_frame=residual_af, **common)


def _calibration(robot, load_model, loads, samples, link_gravity, model, inertia=None):
    sensors = [fit_sensor(spec, loads[:, k], samples.readings[:, k])
               for k, spec in enumerate(load_model.layout.sensors)]
    for k, s in enumerate(sensors):
        # The fault monitor's saturation check compares live readings to this range.
        s.reading_range = np.array([samples.readings[:, k].min(), samples.readings[:, k].max()])
    return Calibration(model=model, robot_fingerprint=robot.fingerprint,
                       base_frame=robot.base_frame, ee_frame=load_model.layout.ee_frame,
                       gravity=robot.gravity.copy(), link_gravity=link_gravity,
                       samples=len(samples), sensors=sensors, link_inertia=inertia,
                       locked_joints=dict(robot.locked_joints))


def held_out_force_rms(robot, load_model, loads, samples, link_gravity, inertia=None,
                       folds=FOLDS, kin=None, stage=None):
    """
    Force RMS [N] of each model on held-out calibration samples, against the known weight.

    Uses force-only estimation when too few sensors are identifiable for a full wrench.
    kin: the samples' KinematicsMany under load_model, when already evaluated. stage: told
    each fold done, as fit_calibration's.
    """
    stage = stage or (lambda *said: None)
    errors = {m: [] for m in MODELS}
    index = np.arange(len(samples))
    # Every fold's estimators share the load model: the samples' kinematics are one.
    if kin is None:
        kin = BatchLoadModel(load_model).evaluate(samples.positions)
    for k in range(folds):
        stage('held-out force error of each model, fold by fold', k, folds)
        train, test = index % folds != k, index % folds == k
        cal = _calibration(robot, load_model, loads[train], samples.subset(train), link_gravity,
                           MODELS[0], inertia)
        force_only = sum(s.identifiable for s in cal.sensors) < FULL_WRENCH_SENSORS
        held = kin.take(test, slice(None))
        for model in MODELS:
            try:
                estimator = WrenchEstimator(robot, cal, model=model, frame='base',
                                            force_only=force_only)
            except InputError:
                continue   # this fold leaves too few identifiable sensors even for a force
            est = estimate_still(estimator, held, samples.positions[test],
                                 samples.readings[test], covariance=False)
            truth = samples.load_kg[test, None] * robot.gravity   # the weight, in base axes
            errors[model].append(est.wrench[:, :3] - truth)
    stage('held-out force error of each model, fold by fold', folds, folds)
    return {m: force_rms(np.concatenate(e)) for m, e in errors.items() if e}


def choose_model(held_out):
    if len(held_out) < 2:
        return MODELS[0]
    if held_out['compliance'] < (1.0 - TIE_MARGIN) * held_out['actual_frame']:
        return 'compliance'
    return 'actual_frame'


def _load_model(robot, layout, link_gravity, samples, link_inertia, mass_prior, com_prior,
                kin=None):
    """
    Return the load model, the links' mass and CoM identified from `samples` if they can.

    kin: the samples' KinematicsMany under any load model of robot and layout, if known.
    """
    load_model = LoadModel(robot, layout, link_gravity)
    inertia = identify_link_inertia(load_model, samples, samples.noise, link_inertia,
                                    mass_prior, com_prior, kin)
    if inertia.identified_links:
        load_model = LoadModel(robot, layout, link_gravity, inertia.identified_links)
    return load_model, inertia


def _outliers(load_model, samples, layout, known=None):
    """
    -> (samples to exclude, None, (kin, loads)) or ([], the refusal, (kin, loads)).

    The refusal when too many look bad. known: the samples' (KinematicsMany, theoretical
    loads) under load_model when already evaluated.
    """
    known = kinematics_and_loads(load_model, samples) if known is None else known
    try:
        return (find_outliers(known[1], samples.readings, samples.file_rows(), layout.names),
                None, known)
    except InputError as e:
        return [], e, known


def _kept(samples, excluded):
    keep = np.ones(len(samples), dtype=bool)
    keep[[e.index for e in excluded]] = False
    return keep


def check_fit_inputs(robot, layout, samples, model):
    """Raise InputError unless the model is known, the samples enough, the locks the same."""
    if model not in MODELS + ('auto',):
        raise InputError(f'model must be auto, actual_frame or compliance, got {model!r}')
    if len(samples) < MIN_SAMPLES:
        raise InputError(f'too few samples: {len(samples)} (need at least {MIN_SAMPLES}, '
                         'in varied poses)')
    if dict(layout.locked_joints) != robot.locked_joints:
        raise InputError(f'the sensor layout locks {dict(layout.locked_joints)}, the robot '
                         f'model {robot.locked_joints}: build it with the same locked_joints')


def fit_calibration(robot, layout, samples, link_gravity=True, model='auto',
                    link_inertia='identify', mass_prior=DEFAULT_MASS_PRIOR,
                    com_prior=DEFAULT_COM_PRIOR, exclude_outliers=True, stage=None):
    """
    Run the whole calibration process of the paper (Fig. 7), generalised.

    link_inertia: 'identify' the links' mass and CoM jointly with the sensors when the
    samples can (prior widths mass_prior, relative, and com_prior [m]), else 'urdf'.
    exclude_outliers: leave out the samples no consistent model explains
    (core.calibration.outliers).
    stage: called with a line as each stage begins, and with (line, done, total) as a
    counted one advances (a long fit says how far it is).
    """
    stage = stage or (lambda *said: None)
    check_fit_inputs(robot, layout, samples, model)

    def identify(excluded=(), kin=None):
        """Identify on the samples but those excluded; kin: all samples' kinematics."""
        part = samples
        if excluded:
            # Copies of the samples and their kinematics (0.2 GB at 100 000) only when some
            # are left out.
            kept = _kept(samples, excluded)
            part = samples.subset(kept)
            kin = None if kin is None else kin.take(kept, slice(None))
        return _load_model(robot, layout, link_gravity, part, link_inertia, mass_prior,
                           com_prior, kin)

    excluded, too_many, known = [], None, None
    if exclude_outliers:
        # A first search with the URDF's inertials keeps bad samples from pulling on the
        # identified links; the search that counts runs on the identified model.
        stage(f"outliers, first search with the URDF's inertials ({len(samples)} samples)")
        first, _, urdf = _outliers(LoadModel(robot, layout, link_gravity), samples, layout)
        stage("the links' inertials with the sensors")
        load_model, inertia = identify(first, urdf[0])
        stage('outliers, on the identified model')
        # Links not identified: the load model is the URDF's, and so are its loads.
        # Identified: the URDF's kinematics (0.2 GB at 100 000 samples) go before the new
        # model's are evaluated, which place the samples' frames the same for a second
        # identification (the frames do not depend on the inertials).
        if inertia.identified_links:
            urdf = None
        excluded, too_many, known = _outliers(load_model, samples, layout, urdf)
        if {e.index for e in excluded} != {e.index for e in first}:
            load_model, inertia = identify(excluded, known[0])
            known = None
        if excluded:
            keep = _kept(samples, excluded)
            samples = samples.subset(keep)
            if known is not None:
                known = (known[0].take(keep, slice(None)), known[1][keep])
    else:
        load_model, inertia = identify()
    kin, loads = kinematics_and_loads(load_model, samples) if known is None else known
    stage("each sensor's compliance and actual frame, goodness of fit")
    cal = _calibration(robot, load_model, loads, samples, link_gravity, MODELS[0], inertia)
    cal.excluded_samples = [{'row': e.row, 'reason': e.reason} for e in excluded]
    fitness = goodness_of_fit(load_model, loads, samples, cal, inertia)
    if not any(s.identifiable for s in cal.sensors):
        if fitness.mismatch:
            raise InputError(f'no sensor could be calibrated: {fitness.text()}')
        reasons = '; '.join(f'{s.spec.name}: {s.reason}' for s in cal.sensors)
        raise InputError(f'no sensor could be calibrated ({reasons})')
    if too_many is not None:
        # So many samples off at once is more often a model that does not fit (gravity,
        # inertials, layout) than bad samples: say which, and write nothing.
        raise InputError(f'{too_many}' + (f'; {fitness.text()}' if fitness.mismatch else ''))
    blame_mismatch(cal, fitness)
    cal.goodness_of_fit = fitness.document()
    cal.held_out_force_rms = held_out_force_rms(robot, load_model, loads, samples, link_gravity,
                                                inertia, kin=kin, stage=stage)
    cal.model = choose_model(cal.held_out_force_rms) if model == 'auto' else model
    return cal
