"""
The issue's figures over DDS, measured by harness/real_arm.py (minutes: marked slow).

A calibration fitted on simulated samples, the arm played at 500 Hz: QoS at that rate,
payload compensation, identification, zero after drift, the at-rest check, refusals.
"""
import math

import numpy as np
import pytest

from torque_calib_ros.harness import real_arm

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope='module')
def figures(tmp_path_factory):
    return real_arm.measure(str(tmp_path_factory.mktemp('real_arm')), log=lambda text: None)


def test_ee_wrench_reaches_both_subscribers_at_500_hz(figures):
    assert figures.published >= 0.8 * figures.ticks   # the run happened (inputs are best effort)
    # Both subscriptions match (a mismatch gets nothing). On a loaded 2-core machine a
    # subscriber may fall more than its depth behind for a moment and lose the oldest
    # samples: keep-last, not QoS. test_nodes_contact.py asserts every one at 100 Hz.
    for received in (figures.listener_default, figures.listener_best_effort,
                     figures.reliable, figures.best_effort, figures.filtered):
        assert received >= 0.95 * figures.published
    assert figures.frames == {'tool0'}
    assert figures.filter_error < 1e-9 and figures.filter_compared > 1000


def test_payload_compensated_error_within_1_5x_of_no_payload(figures):
    assert figures.unset_payload_rms > 5.0 / math.sqrt(3)   # force RMS (per axis): 5 N |F_err|
    assert figures.payload_rms < 1.5 * figures.baseline_rms


def test_identified_payloads_within_2_percent_and_5_mm(figures):
    assert len(figures.identified) == real_arm.IDENTIFY_CASES
    for mass, com, fit_mass, fit_com, answer in figures.identified:
        assert 'applied' in answer
        assert abs(fit_mass - mass) < 0.02 * mass
        assert np.linalg.norm(fit_com - com) < 0.005


def test_zero_after_drift_restores_the_baseline(figures):
    assert figures.drifted_rms > 10.0 * figures.drift_baseline_rms
    assert figures.zeroed_rms < 1.5 * figures.drift_baseline_rms
    assert 'payload 0.8 kg modelled' in figures.zero_answer


def test_at_rest_check_warns_about_an_unset_payload_only(figures):
    assert 'a payload not set' in figures.rest_warning
    assert figures.rest_warning_with_payload_set == ''


def test_bad_requests_are_refused_in_words(figures):
    r = figures.refusals
    assert r['zero while moving'].startswith('refused: the arm is moving')
    assert r['identify while moving'].startswith('refused: the arm is moving')
    assert r['zero with stale inputs'].startswith('refused: the inputs are stale')
    assert 'out of range' in r['payload_mass := -1.0']
    assert 'must be 3 finite numbers' in r['payload_com := [0.0, 0.0]']
    assert 'must be 3 finite numbers' in r['payload_com := [nan, 0.0, 0.0]']
    assert r['zero before any input'] == ('refused: no paired joint state and gauge sample '
                                          'received yet')
    assert r['identify before any input'] == r['zero before any input']
