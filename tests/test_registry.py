"""The controller registry: names, options, and the variant a law has for a kind of plant."""

import pytest

import replearn
from replearn.controllers import controller_classes, make_controller
from replearn.controllers.pd import PD
from replearn.errors import ReplearnError
from replearn.plants.contact import ContactPlant
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.rigid import RigidPlant


def test_every_controller_has_a_name_a_summary_and_plants():
    for name, cls in controller_classes().items():
        assert cls.name == name and cls.summary and cls.plants
        for kind, variant in cls.variants.items():
            assert issubclass(kind, controller_classes()[variant].plants)


@pytest.mark.parametrize(
    ("plant", "expected"),
    [(RigidPlant, "neural"), (FlexiblePlant, "neural-flexible"), (ContactPlant, "neural-force")],
)
def test_neural_gives_its_variant_for_the_plant(plant, expected):
    assert make_controller("neural", plant).name == expected


def test_a_law_that_drives_the_plant_is_itself():
    assert isinstance(make_controller("pd", RigidPlant), PD)
    assert make_controller("pd", ContactPlant).name == "pd"  # over the wall adapter


def test_neural_on_a_flexible_robot_from_run():
    history = replearn.run(
        "two_link_ch10", controller="neural", flexible="1000,0.1", trials=2, duration=0.3
    )
    assert history.controller == "neural-flexible" and history.resolved.plant == "flexible"


def test_a_baseline_on_a_wall_measures_the_force():
    history = replearn.run(
        "two_link_ch8", controller="pd", wall="x>0.7", force=10, trials=1, duration=0.3
    )
    assert "mean_abs_force_error" in history.to_dict()["trials"][0]


def test_unknown_option_names_what_the_law_takes():
    with pytest.raises(ReplearnError, match="takes: .*beta"):
        make_controller("pd-feedforward", gamma=1)
