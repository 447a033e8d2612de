"""ament_python package: `colcon build` on ROS 2 Jazzy, or `pip install .` on the pip route."""
from glob import glob

from setuptools import setup

PACKAGE = "qpicar_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE, *(f"{PACKAGE}.{sub}" for sub in ("core", "learning", "ros", "hardware", "recording", "nodes",
                                                         "cli", "cli.commands")),
              "sim_bridge", "sim_bridge.commands", "sim_bridge.experiment", "sim_bridge.reports", "sim_bridge.sweep"],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.rviz")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    # ROS 2 packages (rclpy, messages) come from apt on a ROS machine and from
    # requirements.txt on the pip route, so they are not listed here.
    install_requires=["setuptools", "numpy", "scipy", "pymunk>=7,<8", "PyYAML"],
    extras_require={"gym": ["gymnasium>=1.0"], "hardware": ["spidev", "smbus2", "gpiozero"],
                    # qpicar sweep --backend ray
                    "ray": ["ray"], "tensorboard": ["tensorboard"]},
    zip_safe=True,
    maintainer="qpicar_ros developers",
    maintainer_email="qpicar@example.com",
    description="Q-learning and DQN for the six-sonar QPiCar robot car in ROS 2",
    license="MIT",
    tests_require=["pytest"],
    # Each node's script imports its module lazily (qpicar_ros/cli/entry_points.py): a Ctrl-C in start-up is quiet.
    entry_points={
        "console_scripts": [
            "sim = sim_bridge.node_scripts:sim",
            "discretiser = qpicar_ros.cli.entry_points:discretiser",
            "recovery = qpicar_ros.cli.entry_points:recovery",
            "agent = qpicar_ros.cli.entry_points:agent",
            "hardware = qpicar_ros.cli.entry_points:hardware",
            "recorder = qpicar_ros.cli.entry_points:recorder",
            "qpicar = qpicar_ros.cli.main:main",
        ],
        # The lab's `qpicar` verbs (qpicar_ros/cli/main.py: COMMAND_GROUP), each a module with register(subparsers)
        "qpicar.commands": [
            "calibrate = sim_bridge.commands.calibrate",
            "evaluate = sim_bridge.commands.evaluate",
            "experiment = sim_bridge.commands.experiment",
            "report = sim_bridge.commands.report",
            "sweep = sim_bridge.commands.sweep",
            "train-policy = sim_bridge.commands.train_policy",
        ],
    },
)
