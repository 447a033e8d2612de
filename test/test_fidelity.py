"""Car-faithful sensing and actuation (sim_bridge/fidelity.py): each effect against a hand-computed expectation."""
import json
import math

import numpy as np
import pytest

from sim_bridge.fidelity import (
    CAR,
    PROFILES,
    ActuationFidelity,
    Board,
    Drivetrain,
    FidelityProfile,
    SensingFidelity,
    fidelity_profile,
    measure_ping,
)
from sim_bridge.world import World, WorldConfig
from world_reference import CASES, REFERENCE, trajectory


def test_ideal_profile_reproduces_the_pre_fidelity_world_bit_for_bit():
    reference = json.loads(REFERENCE.read_text())
    for name, overrides in CASES.items():
        config = WorldConfig(fidelity=PROFILES["ideal"], **overrides)
        assert json.loads(json.dumps(trajectory(config, seed=3))) == reference[name], name


def test_ideal_is_the_world_default():
    assert WorldConfig().fidelity.is_ideal
    assert fidelity_profile("ideal") == FidelityProfile()
    assert not CAR.is_ideal
    with pytest.raises(ValueError, match="unknown fidelity profile"):
        fidelity_profile("toy")
