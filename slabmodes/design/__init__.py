"""Design sweeps and inverse design: which beads, bridges and material put the gap and its surface state where
an application needs them.

:func:`sweep` evaluates a grid of one or two knobs (:data:`PARAMETERS`) at one k∥;
:func:`design` finds the knob values that put a surface state at a target
frequency, centre it in its gap or maximise the gap, with the sensitivity
``d f / d parameter``.  Both go through the same cached, batched evaluations
(:class:`Evaluator`), and both use the exact scaling of every frequency with
``sqrt(K_N/m_b)`` (:func:`scaling_exponent`).
"""
from ._params import (PARAMETERS, Parameter, check_names, check_value, default_values, model_of, reduced_form,
                      scaling_exponent)
from ._sweep import DEFAULT_OUTPUTS, OUTPUTS, Axis, Evaluator, PointResult, SurfaceState, Sweep, sweep
from ._inverse import DesignResult, design, locate_transitions

__all__ = ["PARAMETERS", "Parameter", "check_names", "check_value", "default_values", "model_of", "reduced_form",
           "scaling_exponent", "OUTPUTS", "DEFAULT_OUTPUTS", "Axis", "Evaluator", "PointResult", "SurfaceState",
           "Sweep", "sweep", "DesignResult", "design", "locate_transitions"]
