"""msic: multi-step input commands for multimode systems (Alshaya et al.).

The designer's public API; see the modules for the paper's vocabulary.
"""

from msic.baselines.torb import Torb, torb
from msic.core.design import DesignModes, StepCommand, design_modes, design_steps
from msic.core.fastest import FastestResult, fastest_tau_a
from msic.core.modal import ModalState, modal_state
from msic.core.move import Move, move_from_stage, plan_move
from msic.core.profile import Profile, steps_profile
from msic.core.robust import ei_frequencies, insensitive_range, sensitivity_curve
from msic.errors import DesignError, IllConditionedError, InfeasibleError

__all__ = [
    "DesignError", "DesignModes", "FastestResult", "IllConditionedError", "InfeasibleError",
    "ModalState", "Move", "Profile", "StepCommand", "Torb", "design_modes", "design_steps",
    "ei_frequencies", "fastest_tau_a", "insensitive_range", "modal_state", "move_from_stage",
    "plan_move", "sensitivity_curve", "steps_profile", "torb",
]
