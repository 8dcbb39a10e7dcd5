"""Network defaults a lab can live with: the experiment keeps to itself unless told."""

import pytest

from pt326_control import experiment
from pt326_control.experiment import network_options


def test_the_experiment_hears_and_is_heard_by_no_other_process_by_default():
    assert experiment._parse([]).discovery == "off"
    assert network_options("off", None) == {"discovery": "OFF"}


def test_localhost_and_subnet_are_asked_for_and_take_the_domain(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "47")
    assert network_options("localhost", None) == {"discovery": "LOCALHOST", "domain_id": 47}
    assert network_options("subnet", 12) == {"discovery": "SUBNET", "domain_id": 12}
    monkeypatch.delenv("ROS_DOMAIN_ID")
    assert network_options("localhost", None)["domain_id"] == 0


@pytest.mark.parametrize("domain", [-1, 233])
def test_a_domain_outside_ros_range_is_one_error_line(capsys, domain):
    assert experiment.main(["--discovery", "localhost", "--domain-id", str(domain)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --domain-id") and err.count("\n") == 1
