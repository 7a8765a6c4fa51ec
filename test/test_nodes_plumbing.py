"""The small node modules without DDS: drops, stamps, parameters, URDF source, files."""
from builtin_interfaces.msg import Time
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.nodes.plumbing.drops import DropCounter
from torque_calib_ros.nodes.plumbing.package_files import bundled_file
from torque_calib_ros.nodes.plumbing.parameters import parameters_help, ParameterSpec
from torque_calib_ros.nodes.plumbing.robot_description import urdf_from_parameters
from torque_calib_ros.nodes.plumbing.stamps import stamp_seconds, time_message

pytestmark = pytest.mark.ros


def test_drops_counted_per_kind_and_warned_once_per_period():
    drops = DropCounter(period=2.0)
    assert drops.drop('wrong length', now=0.0)
    assert not drops.drop('wrong length', now=1.0)
    assert drops.drop('non-finite', now=1.0)        # another kind is not hidden
    assert drops.drop('wrong length', now=2.5)
    assert drops.counts == {'wrong length': 3, 'non-finite': 1}
    assert drops.total() == 4


def test_stamps_round_trip_and_zero_means_unset():
    assert stamp_seconds(time_message(1234.5678)) == pytest.approx(1234.5678)
    assert stamp_seconds(Time()) is None


def test_parameter_descriptors_carry_ranges_and_read_only():
    spec = ParameterSpec('rate', 500.0, 'rate [Hz].', limits=(1.0, 5000.0))
    d = spec.descriptor()
    assert d.read_only and d.floating_point_range[0].to_value == 5000.0
    count = ParameterSpec('n', 3, 'count.', read_only=False, limits=(1, 10)).descriptor()
    assert not count.read_only and count.integer_range[0].from_value == 1
    assert 'changeable at run time' in parameters_help([
        ParameterSpec('load_mass', 0.0, 'kg.', read_only=False)])


def test_urdf_from_parameters(tmp_path):
    assert urdf_from_parameters('', '') is None
    assert urdf_from_parameters('<robot/>', '') == '<robot/>'
    path = tmp_path / 'r.urdf'
    path.write_text('<robot name="r"/>')
    assert urdf_from_parameters('', str(path)) == '<robot name="r"/>'
    with pytest.raises(InputError, match='not both'):
        urdf_from_parameters('<robot/>', str(path))
    with pytest.raises(InputError, match='cannot read urdf_file'):
        urdf_from_parameters('', str(tmp_path / 'missing.urdf'))


def test_bundled_files_are_found():
    assert bundled_file('urdf', 'arm6.urdf').endswith('arm6.urdf')
    with open(bundled_file('config', 'sensors.yaml'), encoding='utf-8') as f:
        assert 'ee_frame' in f.read()
