"""Simulated operators: people with a hidden goal who drive an interface through a joystick.

- `base`: the contract (`OperatorView`, `OperatorInput`, `Operator`, `OperatorConfig`, `none`).
- `configuration_rational`: `--env.operator.type=rational` (the default) and `expert`, the control.
- `rational`: the noisy-rational operator.
- `learner`: what the operator learns about an interface (recursive least squares, one map per mode or
  a map that depends on the watched position).
- `population`: each simulated participant's parameters.
- `linear`: a known linear interface, to check operators apart from any robot.
"""

from lerobot_latent.foundations.operator_contract import (
    NoOperatorConfig,
    Operator,
    OperatorConfig,
    OperatorInput,
    OperatorView,
)
from lerobot_latent.operators.configuration_rational import ExpertOperatorConfig, RationalOperatorConfig
from lerobot_latent.operators.learner import PositionalRLSInterfaceModel, RLSInterfaceModel
from lerobot_latent.operators.population import OperatorParams, PopulationRanges
from lerobot_latent.operators.rational import RationalOperator

__all__ = [
    "ExpertOperatorConfig",
    "NoOperatorConfig",
    "Operator",
    "OperatorConfig",
    "OperatorInput",
    "OperatorParams",
    "OperatorView",
    "PopulationRanges",
    "PositionalRLSInterfaceModel",
    "RLSInterfaceModel",
    "RationalOperator",
    "RationalOperatorConfig",
]
