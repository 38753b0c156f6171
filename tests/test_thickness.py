"""Thickness control (issue 9): the chosen slab meets the target against the semi-infinite crystal."""
import numpy as np
import pytest

from slabmodes.analysis import choose_thickness
from slabmodes.analysis.thickness import surface_state_error
from slabmodes.errors import ParameterError

K = np.array([1.9, 0.0])  # the paper's launching wavevector; the gap 138.4-145.5 kHz holds the 141 kHz state


@pytest.mark.parametrize("top,bottom,target", [("free", "free", 1e-8), ("free", "fixed", 1e-10),
                                               ("free", "free", 1e-4)])
def test_chosen_thickness_meets_target_and_thinner_does_not(model, top, bottom, target):
    choice = choose_thickness(model, K, 141e3, target, top=top, bottom=bottom)
    # The reference is the Green's-function pole: the paper's 140.956 kHz free-surface state.
    assert abs(choice.reference_hz - 140955.83) < 0.05
    err = lambda n: surface_state_error(model, K, n, choice.reference_hz, *_poles(model, top, bottom),
                                        top=top, bottom=bottom)
    assert err(choice.layers) <= target
    # Each layer divides the error by e^(1/xi) (xi ~ 0.8-1.6 layers here): two layers thinner fail.
    assert err(choice.layers - 2) > target
    assert 0.5 < choice.decay_length_layers < 3.0


def _poles(model, top, bottom):
    from slabmodes.analysis.thickness import surface_state_reference

    _, poles, gap = surface_state_reference(model, K, 141e3, top=top, bottom=bottom)
    return poles, gap


def test_check_makes_the_choice_exact(model):
    choice = choose_thickness(model, K, 141e3, 1e-9, check=True)
    assert choice.measured_rtol[choice.layers] <= 1e-9 < choice.measured_rtol[choice.layers - 1]


@pytest.mark.parametrize("kwargs,match", [
    (dict(frequency_hz=120e3), "not inside a projected bulk gap"),
    (dict(target_rtol=0.0), "target_rtol"),
    (dict(target_rtol=1e-16), "target_rtol"),
    (dict(target_rtol=float("nan")), "target_rtol"),
    (dict(calibration_layers=(12, 12)), "N1 < N2"),
    (dict(target_rtol=1e-12, max_layers=10), "max_layers"),
])
def test_bad_input_is_named(model, kwargs, match):
    args = dict(frequency_hz=141e3, target_rtol=1e-6) | kwargs
    max_layers = args.pop("max_layers", 100_000)
    cal = args.pop("calibration_layers", (12, 20))
    with pytest.raises(ParameterError, match=match):
        choose_thickness(model, K, args["frequency_hz"], args["target_rtol"], calibration_layers=cal,
                         max_layers=max_layers)


def test_cli_matches_the_library(model, capsys):
    import json

    from slabmodes import cli

    assert cli.main(["thickness", "--k", "1.9", "0", "--frequency", "141", "--rtol", "1e-8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["layers"] == choose_thickness(model, K, 141e3, 1e-8).layers
    assert abs(out["reference_khz"] - 140.95583) < 1e-4
