"""The ANN trajectory predictors of paper 000 (dual network and the single-network baseline).

Inference (numpy only): :mod:`~pp_predict.ann.poly` (the coefficient sets),
:mod:`~pp_predict.ann.model` (the nets and their model file), :mod:`~pp_predict.ann.predictor`
(the predictors). Training (torch, offline only): :mod:`~pp_predict.ann.training_set` (inputs
and fitted targets, no torch), :mod:`~pp_predict.ann.train_config` (``TrainConfig``, the
shipped ``PRESETS``), :mod:`~pp_predict.ann.fit` (one net fitted in torch) and
:mod:`~pp_predict.ann.train` (a whole model trained and written, behind ``pp train``).
"""
