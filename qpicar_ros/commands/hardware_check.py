"""`qpicar hardware-check`: bring-up check of the real car, no ROS graph needed (msg_notes/hardware.md).

Reads every sonar a few times and prints a table, centres the steering and sweeps it
left and right, and pulses the rear motors briefly at low speed only with --motors.
Settings come from the same parameters as the hardware node (--params-file).
"""
import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("hardware-check", help="check the car's sonars, steering and (with --motors) motors",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                              epilog="example: qpicar hardware-check --params-file config/hardware.yaml --motors")
    p.add_argument("--params-file", type=Path, help="ROS parameters YAML with a `hardware:` section")
    p.add_argument("--samples", type=int, default=5, help="readings per sonar (default 5)")
    p.add_argument("--no-sweep", action="store_true", help="leave the steering alone")
    p.add_argument("--motors", action="store_true", help="also pulse the rear motors (WHEELS OFF THE GROUND!)")
    p.add_argument("--motor-duty", type=float, default=0.3, help="PWM duty of the motor pulse, 0..0.5 (default 0.3)")
    p.add_argument("--motor-time", type=float, default=0.5, help="length of each motor pulse, s (default 0.5)")
    p.add_argument("--fake", action="store_true", help="run on fake devices (try the command without a car)")
    p.set_defaults(func=run)


def run(args) -> int:
    import yaml

    # Imported here, not at the top: `qpicar` must work where the hardware libraries (spidev) are not installed.
    try:
        from qpicar_ros.hardware.check import check, load_params
        from qpicar_ros.hardware.config import HardwareConfig, devices_for
    except ImportError as exc:
        print(f"qpicar hardware-check: {exc} (pip install 'qpicar_ros[hardware]')", file=sys.stderr)
        return 2

    try:
        values = load_params(args.params_file) if args.params_file else {}
        if args.fake:
            values["use_fake_devices"] = True
        config = HardwareConfig.from_mapping(values)
        if not 0.0 < args.motor_duty <= 0.5 or not 0.0 < args.motor_time <= 2.0:
            raise ValueError("--motor-duty must be in (0, 0.5] and --motor-time in (0, 2] s")
    except (OSError, ValueError, yaml.YAMLError) as exc:
        print(f"qpicar hardware-check: {exc}", file=sys.stderr)
        return 2
    ok = check(config, devices_for(config), samples=max(1, args.samples), sweep=not args.no_sweep,
               motors=args.motors, motor_duty=args.motor_duty, motor_time=args.motor_time)
    return 0 if ok else 1
