"""All predictors by name: `make_predictor('physics/ekf')`, `predictor_names()`."""

from typing import Callable, Dict

from pp_predict.base import Predictor


def _registry() -> Dict[str, Callable[..., Predictor]]:
    from pp_predict.ann.predictor import ANN_PREDICTORS
    from pp_predict.physics import PHYSICS_PREDICTORS
    reg: Dict[str, Callable[..., Predictor]] = {}
    reg.update(PHYSICS_PREDICTORS)
    reg.update(ANN_PREDICTORS)
    return reg


def predictor_names():
    """Names of every predictor, sorted."""
    return sorted(_registry())


def make_predictor(name: str, **options) -> Predictor:
    """A new predictor by name; ValueError naming the known ones for an unknown name."""
    reg = _registry()
    if name not in reg:
        raise ValueError(f'unknown predictor {name!r}; known: {", ".join(sorted(reg))}')
    return reg[name](**options)
