"""Hertz contact law of single particles from Instron compressions (readers, hertz, figures)."""
from granforce.experiments.instron.hertz import GroupFit, HertzFit, fit_group, fit_trial, hertz_force, split_groups  # noqa: F401
from granforce.experiments.instron.readers import Trial, read_instron_csv, read_mat, read_trials  # noqa: F401
