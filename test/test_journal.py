"""The calibrate node's journal: resume, start over, and the gravity it was recorded under."""
from conftest import ARM_URDF, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.journal import CalibrationJournal
from torque_calib_ros.core.model.robot import Robot


def journal_for(tmp_path, layout, gravity):
    return CalibrationJournal('', str(tmp_path / 'cal.yaml'), Robot.from_file(ARM_URDF, gravity),
                              layout)


def test_resume_under_another_gravity_is_refused(tmp_path, layout):
    journal = journal_for(tmp_path, layout, TILTED_GRAVITY)
    journal.append(1.0, 0.5, (0.1, 0, 0.03), np.zeros(6), np.arange(8.0))
    assert len(journal_for(tmp_path, layout, TILTED_GRAVITY).rows()) == 1
    with pytest.raises(InputError, match='recorded with gravity'):
        journal_for(tmp_path, layout, (0.0, 0.0, -9.80665))


def test_start_over_keeps_the_old_journal_and_its_gravity(tmp_path, layout):
    journal = journal_for(tmp_path, layout, TILTED_GRAVITY)
    journal.append(1.0, 0.0, (0, 0, 0), np.zeros(6), np.arange(8.0))
    kept = journal.start_over()
    assert journal.rows() == [] and (tmp_path / 'cal.samples.csv').exists()
    assert open(kept).read().count('\n') == 2
    assert open(kept + '.meta.yaml').read().startswith('gravity:')
    # A fresh journal takes the new gravity.
    assert journal_for(tmp_path, layout, (0.0, 0.0, -9.80665)).rows() == []


def test_drop_last_moves_the_sample_to_the_side_file(tmp_path, layout):
    journal = journal_for(tmp_path, layout, TILTED_GRAVITY)
    for k in range(3):
        journal.append(float(k), 0.5 * k, (0, 0, 0), np.zeros(6), np.arange(8.0) + k)
    assert journal.drop_last() == (1.0, 2)
    assert journal.drop_last() == (0.5, 1)
    resumed = journal_for(tmp_path, layout, TILTED_GRAVITY)
    assert [r[0] for r in resumed.rows()] == [0.0]
    side = (tmp_path / 'cal.samples.csv.dropped.csv').read_text().splitlines()
    assert side[0].startswith('stamp,load_kg') and len(side) == 3
    assert side[1].startswith('2.0,') and side[2].startswith('1.0,')
    # Appending after a drop continues the journal.
    resumed.append(9.0, 0.0, (0, 0, 0), np.zeros(6), np.arange(8.0))
    assert [r[0] for r in journal_for(tmp_path, layout, TILTED_GRAVITY).rows()] == [0.0, 9.0]


def test_drop_last_on_an_empty_journal_says_none(tmp_path, layout):
    assert journal_for(tmp_path, layout, TILTED_GRAVITY).drop_last() is None
