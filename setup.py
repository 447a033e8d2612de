"""ament_python package: `colcon build` on ROS 2 Jazzy, or `pip install .` on the pip route."""
from glob import glob

from setuptools import setup

PACKAGE = "qpicar_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE, f"{PACKAGE}.commands", f"{PACKAGE}.learning", f"{PACKAGE}.hardware", "sim_bridge"],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.rviz")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    # ROS 2 packages (rclpy, messages) come from apt on a ROS machine and from
    # requirements.txt on the pip route, so they are not listed here.
    install_requires=["setuptools", "numpy", "pymunk>=7,<8", "PyYAML"],
    extras_require={"gym": ["gymnasium>=1.0"], "hardware": ["octasonic", "spidev", "smbus2", "gpiozero"],
                    "tensorboard": ["tensorboard"]},
    zip_safe=True,
    maintainer="qpicar_ros developers",
    maintainer_email="qpicar@example.com",
    description="Q-learning and DQN for the six-sonar QPiCar robot car in ROS 2",
    license="MIT",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "sim = sim_bridge.sim_node:main",
            "discretiser = qpicar_ros.discretiser_node:main",
            "recovery = qpicar_ros.recovery_node:main",
            "agent = qpicar_ros.agent_node:main",
            "hardware = qpicar_ros.hardware_node:main",
            "recorder = qpicar_ros.recorder_node:main",
            "qpicar = qpicar_ros.cli:main",
        ],
    },
)
