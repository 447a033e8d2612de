"""qpicar_ros: teach the six-sonar QPiCar to drive inside a closed arena."""
