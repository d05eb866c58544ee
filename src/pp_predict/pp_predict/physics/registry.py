"""The physics predictors by name: factories whose keyword options replace config fields.

The polynomial predictors (000, 002, 003) get their strike-point error model from
<config>/models/physics_uncertainty.json (:mod:`pp_predict.physics.uncertainty`) when it
exists; ``uncertainty_model`` names another file, gives the model itself, or (False) none.
"""

import logging
from dataclasses import replace
from pathlib import Path
from typing import Callable, Dict, Optional, Union

from pp_common.config import ConfigNotFoundError, find_config_file
from pp_predict.base import Predictor
from pp_predict.physics.ekf import EkfPredictor, EkfPredictorConfig
from pp_predict.physics.paper000 import Paper000Config, Paper000Predictor
from pp_predict.physics.paper002 import Paper002Config, Paper002Predictor
from pp_predict.physics.paper003 import Paper003Config, Paper003Predictor
from pp_predict.physics.rebound_model import default_rebound_model_path, load_rebound_model
from pp_predict.physics.uncertainty import (default_uncertainty_model_path,
                                            load_uncertainty_model, uncertainty_for,
                                            validate_uncertainty_model)

_LOG = logging.getLogger(__name__)


def _configured(config_cls, config, options):
    cfg = config if config is not None else config_cls()
    if not isinstance(cfg, config_cls):
        raise TypeError(f'config must be a {config_cls.__name__}, got {type(cfg).__name__}')
    if options:
        try:
            cfg = replace(cfg, **options)
        except TypeError as exc:
            raise ValueError(f'unknown option for {config_cls.__name__}: {exc}') from exc
    return cfg


#: what ``uncertainty_model`` may be: None (the shipped file, if any), False (no model), a
#: path, or a model dict
UncertaintyOption = Union[None, bool, str, Path, Dict[str, object]]


def _with_uncertainty(predictor, option: UncertaintyOption):
    """``predictor`` with the strike error model that ``option`` selects (see above)."""
    if option is None:
        path = default_uncertainty_model_path()
        if not path.is_file():
            _LOG.info('%s: no strike uncertainty model at %s; strikes come without a '
                      'covariance', predictor.name, path)
            return predictor
        model = load_uncertainty_model(path)
    elif option is False:
        return predictor
    elif isinstance(option, dict):
        model = validate_uncertainty_model(option)
    elif isinstance(option, (str, Path)):
        try:
            model = load_uncertainty_model(find_config_file(option))
        except ConfigNotFoundError as exc:
            raise ValueError(f'uncertainty_model: {exc}') from exc
    else:
        raise ValueError(f'uncertainty_model must be None, False, a path or a model, got '
                         f'{type(option).__name__}')
    predictor.uncertainty = uncertainty_for(model, predictor.name)
    return predictor


def make_paper000(config: Optional[Paper000Config] = None,
                  uncertainty_model: UncertaintyOption = None,
                  **options) -> Paper000Predictor:
    """``physics/paper000``; keyword options replace fields of the config."""
    return _with_uncertainty(Paper000Predictor(_configured(Paper000Config, config, options)),
                             uncertainty_model)


def make_paper002(model_path: Optional[Union[str, Path]] = None,
                  config: Optional[Paper002Config] = None,
                  uncertainty_model: UncertaintyOption = None,
                  **options) -> Paper002Predictor:
    """``physics/paper002`` with the rebound model at ``model_path``.

    ``None`` loads <config>/models/paper002_rebound.json when it exists (config = the
    $PP_CONFIG_DIR directory, else the repository's config/); without it the physical
    rebound at nominal coefficients is used (logged). A relative ``model_path`` that does
    not exist from the working directory is taken relative to the config directory.
    """
    cfg = _configured(Paper002Config, config, options)
    if model_path is None:
        path = default_rebound_model_path()
        if not path.is_file():
            _LOG.warning('physics/paper002: no rebound model at %s; using the physical '
                         'rebound with nominal coefficients', path)
            return _with_uncertainty(Paper002Predictor(cfg), uncertainty_model)
    else:
        try:
            path = find_config_file(model_path)
        except ConfigNotFoundError as exc:
            raise ValueError(f'model_path: {exc}') from exc
    return _with_uncertainty(Paper002Predictor(cfg, load_rebound_model(path), str(path)),
                             uncertainty_model)


def make_paper003(config: Optional[Paper003Config] = None,
                  uncertainty_model: UncertaintyOption = None,
                  **options) -> Paper003Predictor:
    """``physics/paper003``; keyword options replace fields of the config."""
    return _with_uncertainty(Paper003Predictor(_configured(Paper003Config, config, options)),
                             uncertainty_model)


def make_ekf(config: Optional[EkfPredictorConfig] = None, **options) -> EkfPredictor:
    """``physics/ekf``; keyword options replace fields of the config."""
    return EkfPredictor(_configured(EkfPredictorConfig, config, options))


def make_ekf_mm(config=None, classes_path=None, **options):
    """``physics/ekf_mm``: the EKF over the spin classes of ``classes_path`` (default
    config/models/spin_classes.json); keyword options replace fields of its
    MultiModelConfig."""
    from dataclasses import replace
    from pp_predict.physics.ekf_mm import (load_spin_classes, MultiModelConfig,
                                           MultiModelEkfPredictor)
    if config is None:
        config = MultiModelConfig(tuple(load_spin_classes(classes_path)))
    return MultiModelEkfPredictor(replace(config, **options) if options else config)


#: predictor name -> factory
PHYSICS_PREDICTORS: Dict[str, Callable[..., Predictor]] = {
    'physics/paper000': make_paper000,
    'physics/paper002': make_paper002,
    'physics/paper003': make_paper003,
    'physics/ekf': make_ekf,
    'physics/ekf_mm': make_ekf_mm,
}
