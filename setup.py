from glob import glob
import os

from setuptools import find_packages
from setuptools import setup

package_name = 'torque_calib_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), sorted(glob('config/*.yaml'))),
        (os.path.join('share', package_name, 'config', 'example'),
            sorted(p for p in glob('config/example/*') if os.path.isfile(p))),
        (os.path.join('share', package_name, 'urdf'), sorted(glob('urdf/*.urdf'))),
        (os.path.join('share', package_name, 'launch'), sorted(glob('launch/*.launch.xml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='torque_calib_ros maintainers',
    maintainer_email='dev@torque-calib.org',
    keywords=['ROS'],
    classifiers=[
        'Intended Audience :: Developers',
        'License :: OSI Approved :: Apache Software License',
        'Programming Language :: Python',
        'Topic :: Scientific/Engineering',
    ],
    description='Crosstalk calibration of torque sensors using their actual sensing frames, '
                'and external wrench estimation.',
    license='Apache-2.0',
    tests_require=['pytest'],
    # Every executable through torque_calib_ros/__main__.py: BLAS pinned for the offline
    # commands, a missing numba one line.
    entry_points={
        'console_scripts': [
            'fit = torque_calib_ros.__main__:fit_main',
            'estimate = torque_calib_ros.__main__:estimate_main',
            'nominal = torque_calib_ros.__main__:nominal_main',
            'calibrate = torque_calib_ros.__main__:calibrate_main',
            'estimator = torque_calib_ros.__main__:estimator_main',
            'sim = torque_calib_ros.__main__:sim_main',
            'demo = torque_calib_ros.__main__:demo_main',
            'plan = torque_calib_ros.__main__:plan_main',
            'identify = torque_calib_ros.__main__:identify_main',
            'report = torque_calib_ros.__main__:report_main',
        ],
    },
)
