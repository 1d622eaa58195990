"""The learning core shared by every learning controller.

- :mod:`.network` — feed-forward networks with analytic gradients over a sample set
- :mod:`.optimizers` — the minimisers of thesis section 2.3
- :mod:`.memory` — sample memories: the hypercube of bins and a FIFO short-term memory
- :mod:`.derivatives` — θ, θ', θ'' from noisy samples by an orthonormal-polynomial fit (B.5)
- :mod:`.learner` — training in the tick, in a thread or in a process (:mod:`.lummel`,
  fed through :mod:`.frames`), publishing weights
- :mod:`.bank` — a controller's learners over memories of several granularities: add,
  pick the best, train, publish, save and restore under one key scheme
- :mod:`.storage` — saving and loading learned state in open formats (JSON + ``.npz``)
"""

from handeye_controllers.learning.bank import LearnerBank
from handeye_controllers.learning.derivatives import DerivativeEstimate, PolynomialDerivatives
from handeye_controllers.learning.learner import (
    LEARNERS,
    BackgroundLearner,
    FrozenLearner,
    InlineLearner,
    Learner,
    ProcessLearner,
)
from handeye_controllers.learning.memory import FifoMemory, HypercubeBins, SampleMemory
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.optimizers import METHODS, MinimizeResult, minimize

__all__ = [
    "LEARNERS", "METHODS", "BackgroundLearner", "DerivativeEstimate", "FifoMemory",
    "FrozenLearner", "HypercubeBins", "InlineLearner", "Learner", "LearnerBank", "MinimizeResult",
    "Network",
    "PolynomialDerivatives", "ProcessLearner", "SampleMemory", "minimize",
]
