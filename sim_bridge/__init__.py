"""The pymunk simulator of the QPiCar and its ROS 2 node."""
