"""`qpicar hardware-check`: bring-up check of the real car, no ROS graph needed (msg_notes/hardware.md).

Reads every sonar a few times and prints a table, centres the steering and sweeps it
left and right, and pulses the rear motors briefly at low speed only with --motors.
Settings come from the same parameters as the hardware node (--params-file).
"""
import argparse
import math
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
    p.add_argument("--wheel-angle-recipe", action="store_true",
                   help="print how to measure the maximum wheel angle from a full-lock circle, and exit")
    p.add_argument("--circle-diameter", type=float, metavar="D",
                   help="diameter (m) of the rear axle's full-lock circle: print the wheel angle, and exit")
    p.add_argument("--wheelbase", type=float, metavar="L",
                   help="wheelbase (m) for --circle-diameter (default: the params file's, else the car model's)")
    p.set_defaults(func=run)


WHEEL_ANGLE_RECIPE = """\
Maximum wheel angle from a full-lock circle (the simulator's actuation_max_wheel_angle, msg_notes/sim.md):
  1. Measure the wheelbase L: front axle to rear axle, m.
  2. On a flat floor with room for a 1 m circle, steer full left (a learning turn action: the servo at
     max_steering) and drive slowly (low duty: no skidding) at least two full circles.
  3. Mark the middle of each rear tyre's track at two opposite points of its circle, and measure each rear
     tyre's circle diameter across them: D_inner, D_outer (m).
  4. The rear axle's midpoint runs on D = (D_inner + D_outer) / 2. Bicycle model: its radius is L / tan(angle),
     so   wheel angle = atan(2 L / D).
  5. qpicar hardware-check --circle-diameter D --wheelbase L   prints it; repeat full right and take the mean.
     Run the simulator with actuation_max_wheel_angle:=<angle in rad> (the car profile's estimate: 30 deg)."""


def _wheel_angle(args) -> int:
    from qpicar_ros.core.car_model import CarModel, wheel_angle_from_circle

    print(WHEEL_ANGLE_RECIPE)
    if args.circle_diameter is None:
        return 0
    wheelbase = args.wheelbase
    if wheelbase is None and args.params_file:
        from qpicar_ros.hardware.check import load_params

        wheelbase = load_params(args.params_file).get("wheelbase")
    wheelbase = CarModel().wheelbase if wheelbase is None else float(wheelbase)
    try:
        angle = wheel_angle_from_circle(args.circle_diameter, wheelbase)
    except ValueError as exc:
        print(f"qpicar hardware-check: {exc}", file=sys.stderr)
        return 2
    print(f"circle diameter {args.circle_diameter:.3f} m, wheelbase {wheelbase:.3f} m: "
          f"wheel angle atan(2 L / D) = {angle:.4f} rad = {math.degrees(angle):.1f} deg")
    return 0


def run(args) -> int:
    if args.wheel_angle_recipe or args.circle_diameter is not None:
        return _wheel_angle(args)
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
